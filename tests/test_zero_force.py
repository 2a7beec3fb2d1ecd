"""A contact held at zero force (to rounding) lifts off where its force crosses zero, not where rounding gives -0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from points import BLOCK_MASS, load_block

import bundleimpact as bi
from bundleimpact.tolerances import FORCE_ZERO_TOL

RELEASE = 0.3
"""The time [s] after which the control pulls the block up harder than its weight."""


@pytest.fixture(scope="module")
def block(tmp_path_factory: pytest.TempPathFactory) -> bi.Robot:
    return load_block(tmp_path_factory.mktemp("block"))


@pytest.mark.parametrize("method", ["RK45", "DOP853"])
def test_a_block_carried_at_its_weight_lifts_off_where_the_pull_exceeds_it(block, method):
    """A control holds the block's weight exactly (its foot's normal force 0, or -0.0, to rounding), then pulls
    k m g (t - 0.3) more: one lift-off, at t = 0.3 + FORCE_ZERO_TOL max(1, m g) / (k m g) (to 1e-9 s), none
    before; up to it the foot stays on the ground."""
    g = float(np.linalg.norm(block.model.gravity.linear))
    weight, k = BLOCK_MASS * g, 2.0

    def carry(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = np.zeros(6)
        tau[2] = weight * (1.0 + k * max(0.0, t - RELEASE))  # the base's z force (the block is upright)
        return tau

    foot = bi.Contact(block, "foot", "point")
    run = bi.simulate(block, pin.neutral(block.model), np.zeros(6), t_final=0.5, control=carry, contacts=[foot],
                      options=bi.SimulationOptions(method=method))
    assert run.status == "finished", run.message
    lifts = [e for e in run.events if e.kind == bi.EventKind.LIFT_OFF]
    assert len(lifts) == 1 and lifts[0].released == ("foot",)
    expected = RELEASE + FORCE_ZERO_TOL * max(1.0, weight) / (k * weight)
    assert abs(lifts[0].time - expected) < 1e-9
    before = run.t <= RELEASE
    assert np.abs(run.q[before, 2]).max() < 1e-12  # on the ground until then
    assert run.q[-1, 2] > 0.0  # and then up
