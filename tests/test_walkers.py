"""Textbook walkers as exact limits, and any walker from its URDF.

- The point-mass rimless wheel (hub inertia 0, McGeer's and Drake's) against its closed form.
- Garcia, Chatterjee, Ruina and Coleman's simplest walking model (J. Biomech. Eng. 120, 1998) against
  their equations of motion, their heel-strike map and their published fixed point at slope 0.009.
- A user's walker URDF, with its own joint and frame names, walks by the same code as the shipped ones.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_close

import bundleimpact as bi
from bundleimpact.gait import walker as walker_module
from bundleimpact.gait._pinned import PinnedFlow
from bundleimpact.gait.cycles import default_guess, rimless_wheel_parameters
from bundleimpact.gait.walker import Walker, WalkerSpec

GAMMA = 0.009
THETA, THETA_DOT = 0.200310900544287, -0.199832473004977
"""Garcia et al. 1998, the stable (short-period) gait at gamma = 0.009: stance angle from the slope normal
just after heel strike, and its rate in their time t sqrt(g / l)."""


@pytest.fixture(scope="module")
def wheel():
    return bi.load("rimless_wheel")


@pytest.fixture(scope="module")
def simplest():
    return bi.load("simplest_walker")


def garcia_shape(theta: float, theta_dot: float, gamma: float, omega: float) -> np.ndarray:
    r"""Garcia's post-strike state (theta, theta_dot; phi = 2 theta, phi_dot = (1 - cos 2 theta) theta_dot) as our
    shape (q_left, q_right, v_left, v_right), left in stance.

    Conventions (see `bundleimpact._models.simplest_walker`): our leg angles are absolute from the downward
    vertical, positive with the foot towards +x (downhill), so the stance leg's angle from the slope normal is
    theta = q_st + gamma, the inter-leg angle phi = q_st - q_sw, and rates scale by omega = sqrt(g / l).
    """
    q_st = theta - gamma
    phi_dot = (1.0 - math.cos(2 * theta)) * theta_dot
    return np.array([q_st, q_st - 2 * theta, omega * theta_dot, omega * (theta_dot - phi_dot)])


# ------------------------------------------------------------------ the point-mass rimless wheel
def test_the_shipped_wheel_is_the_point_mass_wheel(wheel):
    params = rimless_wheel_parameters(wheel)
    assert params["hub_inertia"] == 0.0 and params["mass"] == 1.0
    assert np.linalg.eigvalsh(wheel.mass_matrix(wheel.q0))[0] == 0.0  # 3 coordinates, 2 degrees of freedom
    spec = bi.gait.walker_spec(wheel)
    assert spec.stance == "minimal" and spec.spoke_joint == "pitch" and len(spec.feet) == 8


@pytest.mark.parametrize("degrees", [4.5, 5.0, 8.0])
def test_point_mass_wheel_period_matches_its_closed_form(wheel, degrees):
    slope = math.radians(degrees)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(wheel))
    cycle = bi.gait.find_limit_cycle(wheel, slope=slope)
    assert abs(cycle.period - closed.period) <= 1e-10 * closed.period
    assert abs(cycle.fixed_point[1]) == pytest.approx(closed.omega_plus, rel=1e-10)
    assert cycle.energy_loss == pytest.approx(closed.energy_loss, rel=1e-9)
    assert abs(cycle.multipliers[0]) == pytest.approx(math.cos(math.pi / 4) ** 2, abs=1e-9)  # c^2, exact DP


def test_point_mass_wheel_at_rtol_1e12_does_not_hit_a_step_cap(wheel):
    """The hub-inertia wheel needed so many steps at 1e-12 that it hit the cap; the pinned pendulum does not."""
    slope = math.radians(5.0)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(wheel))
    cycle = bi.gait.find_limit_cycle(wheel, slope=slope, rtol=1e-12, atol=1e-12)
    assert cycle.run.status == "finished"
    assert abs(cycle.period - closed.period) <= 1e-11 * closed.period


def test_point_mass_wheel_strike_keeps_the_angular_momentum_about_the_new_foot(wheel):
    """Plastic strike of a point mass: omega+ = cos(2 alpha) omega-, the new foot at rest, nothing penetrates."""
    slope = math.radians(5.0)
    walker = Walker(wheel, slope)
    q, v = walker.lift(default_guess(wheel, slope))
    run = walker.step(q, v, "spoke0")
    strike = run.impacts[-1]
    assert strike.v_plus[2] == pytest.approx(math.cos(math.pi / 4) * strike.v_minus[2], rel=1e-12)
    data = wheel.model.createData()
    pin.computeJointJacobians(wheel.model, data, strike.q)
    new = walker.contacts[walker.strike_foot(strike)]
    assert_close(new.jacobian(data) @ strike.v_plus, np.zeros(2), atol=1e-12, what="new foot at rest")
    for qq in run.q[:-1]:
        assert np.linalg.norm(walker.foot(qq, "spoke0")) < 1e-9  # the stance spoke stays pinned
        for other in walker.spec.feet[1:]:
            assert walker.normal @ walker.foot(qq, other) > -1e-9  # no spoke below the slope


def test_wheel_with_a_hub_keeps_its_closed_form_through_the_contact_route():
    """load(..., hub_inertia=) still builds the rotating-hub wheel; its M is regular, so pinocchio's own
    constrained and impulse dynamics run it, and the closed form with I > 0 holds."""
    hub = bi.load("rimless_wheel", hub_inertia=1e-2)
    assert bi.gait.walker_spec(hub).stance == "contact"
    slope = math.radians(6.0)
    closed = bi.gait.rimless_wheel_steady_state(slope=slope, **rimless_wheel_parameters(hub))
    cycle = bi.gait.find_limit_cycle(hub, slope=slope)
    assert cycle.period == pytest.approx(closed.period, rel=1e-9)
    # the same wheel on the null-space route agrees with pinocchio's
    spec = bi.gait.walker_spec(hub)
    minimal = WalkerSpec(spec.feet, spoke_joint=spec.spoke_joint, clearance=0.0, stance="minimal")
    x = cycle.fixed_point
    p_contact, _ = Walker(hub, slope).return_map(x)
    p_minimal, _ = Walker(hub, slope, minimal).return_map(x)
    assert_close(p_minimal, p_contact, atol=1e-9, what="null-space vs pinocchio's KKT")


# ------------------------------------------------------------------ the simplest walker
def test_simplest_walker_flow_is_garcias_in_the_exact_limit():
    """At random states, the pinned-stance accelerations equal Garcia's equations (g = l = 1)
    theta'' = sin(theta - gamma), phi'' = theta'' + sin(phi) (theta'^2 - cos(theta - gamma))."""
    robot = bi.load("simplest_walker", gravity=[0.0, 0.0, -1.0])
    walker = Walker(robot, GAMMA)
    assert walker.spec.infinitesimal == ("left_hip", "right_hip")
    flow = PinnedFlow(robot, walker.split)
    rng = np.random.default_rng(9)
    for _ in range(20):
        theta, phi, theta_dot, phi_dot = rng.uniform(-0.5, 0.5, 4)
        q_st, q_sw = theta - GAMMA, theta - GAMMA - phi
        q, v = walker.lift(np.array([q_st, q_sw, theta_dot, theta_dot - phi_dot]))
        flow.set_contacts([walker.contacts["left_foot"]], q)
        a = flow.acceleration(0.0, q, v)
        theta_dd = math.sin(theta - GAMMA)
        phi_dd = theta_dd + math.sin(phi) * (theta_dot**2 - math.cos(theta - GAMMA))
        assert a[2] == pytest.approx(theta_dd, abs=1e-12)
        assert a[2] - a[3] == pytest.approx(phi_dd, abs=1e-12)


def test_simplest_walker_strike_is_garcias_map(simplest):
    """Heel strike (Garcia's eq. 5): theta+ = -theta-, phi+ = -2 theta-, theta'+ = cos(2 theta) theta'-,
    phi'+ = cos(2 theta) (1 - cos(2 theta)) theta'-; the leg swap relabels the legs."""
    omega = math.sqrt(9.81)
    walker = Walker(simplest, GAMMA)
    q, v = walker.lift(garcia_shape(THETA, THETA_DOT, GAMMA, omega))
    strike = walker.step(q, v, "left_foot").impacts[-1]
    th_minus = strike.q[2] + GAMMA  # the old stance (left) leg's theta just before (joint index 2)
    th_dot_minus = strike.v_minus[2] / omega
    y = walker.reduce(strike.q, strike.v_plus, "right_foot")  # after, swapped: the new stance leg first
    c = math.cos(2 * th_minus)
    assert y[0] + GAMMA == pytest.approx(-th_minus, abs=1e-9)  # theta+ = -theta-
    assert y[0] - y[1] == pytest.approx(-2 * th_minus, abs=1e-9)  # phi+ = -2 theta-
    assert y[2] / omega == pytest.approx(c * th_dot_minus, abs=1e-11)
    assert (y[2] - y[3]) / omega == pytest.approx(c * (1 - c) * th_dot_minus, abs=1e-11)


def test_simplest_walker_finds_garcias_fixed_point(simplest):
    """From a guess 1e-2 off, Newton lands on the published fixed point (Garcia et al. 1998) to 1e-8."""
    omega = math.sqrt(9.81)
    guess = garcia_shape(THETA + 0.01, THETA_DOT - 0.01, GAMMA, omega)
    cycle = bi.gait.find_limit_cycle(simplest, slope=GAMMA, guess=guess)
    assert cycle.iterations > 1 and cycle.residual < 1e-10
    x = cycle.fixed_point
    assert abs(x[0] + GAMMA - THETA) < 1e-8
    assert abs(x[2] / omega - THETA_DOT) < 1e-8
    assert_close(x, garcia_shape(THETA, THETA_DOT, GAMMA, omega), atol=1e-8, what="whole post-strike state")
    assert cycle.stable and abs(cycle.multipliers[0]) < 1.0
    # energy balance: the hip (all the mass in the limit) drops one step down the slope
    assert cycle.energy_loss == pytest.approx(9.81 * cycle.step_length * math.sin(GAMMA), rel=1e-8)


def test_finite_foot_masses_tend_to_the_limit_linearly():
    """The limit is the limit: with finite feet (ratio beta, solved as regular bodies) the fixed point moves
    by O(beta) -- the two gaps scale by the ratio of the betas -- towards the infinitesimal one."""
    omega = math.sqrt(9.81)
    guess = garcia_shape(THETA, THETA_DOT, GAMMA, omega)
    gaps = []
    for beta in (1e-3, 1e-4):
        robot = bi.load("simplest_walker", foot_mass=beta)
        spec = bi.gait.walker_spec(robot)
        assert spec.infinitesimal == () and spec.stance == "contact"  # a finite mass: pinocchio's route
        x = bi.gait.find_limit_cycle(robot, slope=GAMMA, guess=guess).fixed_point
        gaps.append(float(np.linalg.norm(x - guess)))
    assert gaps[0] / gaps[1] == pytest.approx(10.0, rel=0.05)
    assert gaps[1] < 1e-3


# ------------------------------------------------------------------ any walker
USER_URDF = """<?xml version="1.0"?>
<robot name="my_biped">
  <link name="ground"/>
  <link name="rail"/>
  <joint name="slide_x" type="prismatic"><parent link="ground"/><child link="rail"/><axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="0" velocity="10"/></joint>
  <joint name="slide_z" type="prismatic"><parent link="rail"/><child link="pelvis"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="0" velocity="10"/></joint>
  <link name="pelvis"><inertial><mass value="10"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial></link>
  {legs}
</robot>
"""
USER_LEG = """<link name="leg_{s}"><inertial><origin xyz="0 0 -0.5"/><mass value="5"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="swing_{s}" type="revolute"><parent link="pelvis"/><child link="leg_{s}"/><axis xyz="0 -1 0"/>
    <limit lower="-3" upper="3" effort="0" velocity="10"/></joint>
  <link name="{s}_toe"/>
  <joint name="ankle_{s}" type="fixed"><parent link="leg_{s}"/><child link="{s}_toe"/><origin xyz="0 0 -1"/></joint>
"""


def write_user_walker(tmp_path, masses=(5, 5), foot="toe"):
    text = USER_URDF.format(legs="".join(USER_LEG.format(s=s).replace('mass value="5"', f'mass value="{m}"')
                                         .replace("_toe", f"_{foot}") for s, m in zip("AB", masses, strict=True)))
    path = tmp_path / "my_biped.urdf"
    path.write_text(text)
    return path


def test_a_users_walker_urdf_finds_its_gait(tmp_path):
    """A compass gait written by a user (other joint and frame names, -y axes instead of a yawed joint
    frame, zero inertia tensors) is inferred and finds the same gait as the shipped compass gait."""
    robot = bi.load(write_user_walker(tmp_path))
    spec = bi.gait.walker_spec(robot)
    assert spec == WalkerSpec(("A_toe", "B_toe"), swap=(("swing_A", "swing_B"),), base=("slide_x", "slide_z"))
    slope = math.radians(3.0)
    compass = bi.load("compass_gait")
    reference = bi.gait.find_limit_cycle(compass, slope=slope)
    cycle = bi.gait.find_limit_cycle(robot, slope=slope, guess=default_guess(compass, slope) * 1.02)
    assert cycle.iterations > 1 and cycle.residual < 1e-10
    assert cycle.period == pytest.approx(reference.period, abs=1e-9)
    assert cycle.step_length == pytest.approx(reference.step_length, abs=1e-9)
    assert_close(cycle.fixed_point, reference.fixed_point, atol=1e-9, what="the same gait")
    assert cycle.stable == reference.stable


def test_walker_spec_says_what_is_missing(tmp_path):
    with pytest.raises(bi.InvalidInputError, match="do not mirror each other"):
        bi.gait.walker_spec(bi.load(write_user_walker(tmp_path, masses=(5, 4))))
    with pytest.raises(bi.InvalidInputError, match="no feet found"):
        bi.gait.walker_spec(bi.load(write_user_walker(tmp_path, foot="end")))
    with pytest.raises(bi.InvalidInputError, match="not a sagittal walker: joints 1 and 2"):
        bi.gait.walker_spec(bi.load("pendulum_cart"))


def test_shipped_walkers_are_inferred_like_any_other():
    """No name-keyed registry: each shipped walker's spec comes from its model."""
    assert not hasattr(walker_module, "WALKERS")
    compass, five = bi.load("compass_gait"), bi.load("five_link_biped")
    assert bi.gait.walker_spec(compass) == WalkerSpec(("left_foot", "right_foot"), swap=(("left_hip", "right_hip"),))
    assert bi.gait.walker_spec(five) == WalkerSpec(
        ("left_foot", "right_foot"), swap=(("left_hip", "right_hip"), ("left_knee", "right_knee")))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"feet": ("a",), "swap": (("h", "k"),)}, "two or more"),
    ({"feet": ("a", "b")}, "exactly one relabelling"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "spoke_joint": "p"}, "exactly one relabelling"),
    ({"feet": ("a", "b", "c"), "swap": (("h", "k"),)}, "a biped has two feet"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "clearance": -1.0}, "clearance must be >= 0"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "stance": "kkt"}, "valid stance names: contact, minimal"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "infinitesimal": ("h",)}, "need stance='minimal'"),
    ({"feet": ("a", "a"), "swap": (("h", "k"),)}, "each name once"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "knees": ("k",), "stance": "minimal"}, "one knee per foot"),
    ({"feet": ("a", "b"), "swap": (("h", "k"),), "knees": ("k", "j")}, "knee locks need stance='minimal'"),
])
def test_walker_spec_fields_are_checked(kwargs, message):
    with pytest.raises(bi.BundleImpactError, match=message):  # an UnknownNameError for the stance
        WalkerSpec(**kwargs)


# ------------------------------------------------------------------ McGeer's kneed walker
KNEED_SLOPE = 0.0504
KNEED_GUESS = np.array([0.1877, 0.0, -0.2884, 0.0, -1.1014, 0.0, -0.0399, 0.0])
"""Near Hsu Chen's (2007) initial state for these parameters, in our shape order (left hip, left knee, right hip,
right knee, then their rates): a starting guess only."""


@pytest.fixture(scope="module")
def kneed():
    return bi.load("kneed_walker")


@pytest.fixture(scope="module")
def kneed_cycle(kneed):
    return bi.gait.find_limit_cycle(kneed, slope=KNEED_SLOPE, guess=KNEED_GUESS)


def test_kneed_walker_spec_is_inferred(kneed):
    spec = bi.gait.walker_spec(kneed)
    assert spec.knees == ("left_knee", "right_knee") and spec.stance == "minimal"
    assert spec.swap == (("left_hip", "right_hip"), ("left_knee", "right_knee"))


def test_kneed_walker_walks_with_a_knee_strike_in_every_step(kneed, kneed_cycle):
    cycle = kneed_cycle
    assert cycle.residual < 1e-10 and cycle.stable
    x = cycle.fixed_point
    assert x[1] == pytest.approx(0.0, abs=1e-12) and x[3] == pytest.approx(0.0, abs=1e-12)  # both legs straight
    assert x[2] == pytest.approx(-x[0] - 2 * KNEED_SLOPE, abs=1e-9)  # both feet on the slope
    run = cycle.run
    kinds = [e.name for e in run.impacts]
    assert len(kinds) == 2 and kinds[0] == "right_knee >= 0" and "right_foot" in kinds[1]
    knee, heel = run.impacts
    assert 0.0 < knee.time < heel.time
    walker = Walker(kneed, KNEED_SLOPE)
    for qq in run.q:
        assert np.linalg.norm(walker.foot(qq, "left_foot")) < 1e-9  # stance foot pinned
        assert abs(qq[3]) < 1e-9  # stance knee latched
    after_knee = run.t >= knee.time
    assert np.abs(run.q[after_knee][:, 5]).max() < 1e-9  # swing knee latched after its strike
    assert np.all(run.q[~after_knee][:, 5] >= -1e-9)  # and never past its stop before
    # energy: the two strikes lose what one step releases, M g L sin(slope), M = 1.6 kg
    M = kneed.mass_matrix
    loss = sum(0.5 * e.v_minus @ M(e.q) @ e.v_minus - 0.5 * e.v_plus @ M(e.q) @ e.v_plus for e in run.impacts)
    assert loss == pytest.approx(1.6 * 9.81 * cycle.step_length * math.sin(KNEED_SLOPE), rel=1e-8)


def test_knee_strike_is_an_interior_impact_of_the_slope_translation(kneed, kneed_cycle):
    """classify: the knee guard is vertical (interior) for the slope group, not exterior, and a latch alone keeps
    the connection. In the gait the stance foot is held through the knee strike, so the slope momentum jumps by
    exactly that foot's tangential impulse, as at a heel strike."""
    walker = Walker(kneed, KNEED_SLOPE)
    bundle = walker.slope_bundle()
    guard = bi.JointGuard(kneed, "right_knee", 0.0)
    report = bi.classify(bundle, guard, impact=bi.ElasticImpact(guard, restitution=0.0))
    assert report.vertical and report.interior and not report.exterior and not report.horizontal
    assert report.connection == "preserved"
    q, v = walker.lift(kneed_cycle.fixed_point)
    knee = walker.step(q, v, "left_foot", bundle=bundle).impacts[0]
    assert knee.name == "right_knee >= 0"
    assert abs(knee.v_plus[5]) < 1e-12  # latched
    assert knee.momentum_jump[0] == pytest.approx(walker.tangent[[0, 2]] @ knee.impulse[1:3], abs=1e-10)


def test_kneed_walker_walks_on_in_world_coordinates(kneed, kneed_cycle):
    """walk: the feet alternate, every step has its knee strike before its heel strike, the knee released at
    a heel strike flexes in the next step, and the dense output is continuous across the joins."""
    walker = Walker(kneed, KNEED_SLOPE)
    run = walker.walk(kneed_cycle.fixed_point, steps=3)
    assert run.status == "finished"
    names = [e.name for e in run.impacts]
    assert names[0::2] == ["right_knee >= 0", "left_knee >= 0", "right_knee >= 0"]
    assert [walker.strike_foot(e) for e in run.impacts[1::2]] == ["right_foot", "left_foot", "right_foot"]
    assert np.all(np.diff(run.t) >= 0.0)
    second = (run.t > run.impacts[1].time) & (run.t < run.impacts[2].time)
    assert run.q[second][:, 3].max() > 0.1  # the left knee, stance in step one, swings flexed in step two
    assert run.impacts[-1].time == pytest.approx(3 * kneed_cycle.period, rel=1e-6)  # on the cycle
    q_mid, _ = run.sample([0.5 * (run.impacts[1].time + run.impacts[2].time)])
    assert np.isfinite(q_mid).all()


def test_simulate_refuses_a_singular_mass_matrix_in_one_line_and_takes_the_hub_wheel():
    """The point-mass wheel's M is singular (no pitch inertia in flight): `simulate` says so instead of a
    non-finite state, and names the two ways out; with a hub inertia it simulates."""
    wheel = bi.load("rimless_wheel")
    assert wheel.singular_mass
    with pytest.raises(bi.InvalidInputError, match=r"singular by design .* bi.gait.Walker.* hub_inertia=1e-4") as err:
        bi.simulate(wheel, wheel.q0, np.zeros(wheel.model.nv), t_final=0.1)
    assert "\n" not in str(err.value)
    hub = bi.load("rimless_wheel", hub_inertia=1e-4)
    assert not hub.singular_mass
    assert bi.simulate(hub, hub.q0, np.zeros(hub.model.nv), t_final=0.05).status == "finished"


def test_a_walker_that_falls_is_said_to_fall_and_no_gait_is_found():
    """The compass gait on tiny slopes: continued from its tabulated gait to 1e-9 rad, Newton's first iterate
    falls backwards (its center of mass reaches the slope through the stance foot before any foot strikes); and
    halving the slope from 4.4e-3 down to 6.8e-5 rad, each gait from the last, the step to 3.4e-5 rad falls too.
    Both are "no gait found" in one line naming the fall; the second used to integrate the fallen walker's pinned
    dynamics through the ground for the whole t_max (minutes), the first to say its strike came from below."""
    robot = bi.load("compass_gait")
    with pytest.raises(bi.errors.BundleImpactError, match=r"no gait found on the .* slope from the guess: the walker "
                                                          r"falls: its center of mass reaches the slope"):
        bi.gait.find_limit_cycle(robot, slope=1e-9)
    slope, x = math.radians(0.5), default_guess(robot, math.radians(0.5))
    while slope > 1e-4:
        slope /= 2.0
        x = bi.gait.find_limit_cycle(robot, slope=slope, guess=x).fixed_point
    with pytest.raises(bi.errors.BundleImpactError, match="the walker falls"):
        bi.gait.find_limit_cycle(robot, slope=slope / 2.0, guess=x)
