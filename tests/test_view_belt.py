"""A moving plane's playback is striped, so a belt sliding along itself is seen to move."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

import bundleimpact as bi

umsgpack = pytest.importorskip("umsgpack")


def _paths(page) -> list[str]:  # noqa: ANN001
    blobs = json.loads(re.search(r"for \(const b64 of (\[.*?\])\)", page.read_text()).group(1))
    return [c.get("path", "") for c in (umsgpack.unpackb(base64.b64decode(b)) for b in blobs) if isinstance(c, dict)]


def test_a_belt_is_striped_and_a_fixed_plane_is_not(tmp_path):
    ball = bi.load("bouncing_ball")
    belt = bi.MovingPlane(ball, "ball_bottom", lambda t: (np.array([0.7 * t, 0.0, -0.2]), np.array([0.7, 0.0, 0.0])))
    run = bi.simulate(ball, [0.0], [0.0], t_final=0.1, guards=[bi.Reset(belt, impact=belt.impact(0.5))])
    paths = _paths(bi.view.save_html(run, tmp_path / "belt.html", fps=20, guards=[belt]))
    stripes = {p.rsplit("/", 1)[1] for p in paths if "/planes/moving_0/stripe_" in p}
    assert stripes == {f"stripe_{a}{j}" for a in "uw" for j in range(11)}
    floor = bi.FrameGuard(ball, "ball_bottom", [0.0, 0.0, 1.0], -0.2)
    fixed = _paths(bi.view.save_html(bi.simulate(ball, [0.0], [0.0], t_final=0.1, guards=[floor]),
                                     tmp_path / "floor.html", fps=20, guards=[floor]))
    assert any("/planes/plane_0" in p for p in fixed) and not any("stripe" in p for p in fixed)
