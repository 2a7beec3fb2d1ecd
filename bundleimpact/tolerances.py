"""The package's numerical tolerances, each defined once with one meaning.

Modules import these names; a literal tolerance elsewhere in the package is a
defect (tests/test_tolerances.py searches for them). Relative tolerances are
dimensionless; absolute ones carry their unit in the docstring.
"""

from __future__ import annotations

NORM_TOL = 1e-9
"""Largest deviation from 1 of a quaternion's or a unit complex number's norm accepted in q."""

SURFACE_TOL = 1e-8
"""Largest |h(q)| (in the guard's own unit, [m] or [rad]) at which q counts as on the guard's surface."""

GRADIENT_TOL = 1e-12
"""Smallest |dh(q)| of a guard: below it the surface is singular at q (no normal)."""

SYMMETRY_TOL = 1e-8
"""Normalised invariance residual (|dM[xi_Q]| / |M|, |dV xi_Q| / (m g L)) above which a group is no symmetry."""

CLOSURE_TOL = 1e-9
"""Bracket residual of an orthonormalised basis above which its span is not a Lie subalgebra."""

RANK_TOL = 1e-9
"""Singular value, relative to the largest entry, below which rows (of a basis, a contact Jacobian) are dependent."""

DEFINITE_TOL = 1e-12
"""Smallest pivot^2 of a Cholesky factorisation, relative to the largest diagonal entry: below it the matrix is
singular (a locked inertia whose group direction moves no mass)."""

VERDICT_TOL = 1e-8
"""Relative residual below which a verdict of `bundleimpact.classify` (vertical, horizontal, ...) holds."""

ARM_TOL = 1e-9
"""An armed guard counts a state this far inside (h >= -ARM_TOL, the guard's unit) as on its admissible side."""

INERTIA_TOL = 1e-4
"""Size, relative to the robot's largest principal moment of inertia, below which a link's inertia defect (a negative
principal moment, a triangle-inequality excess, the inertia of a massless link) is negligible (CAD rounding, 1 mg
dummy links)."""

MASS_SCALE = 1e60
"""Widest range, [1 / MASS_SCALE, MASS_SCALE], of the largest entry of M(q0) in SI units that `bundleimpact.load`
accepts: its square and the kinetic energy v^T M v stay inside float64's 1e+-308 with room for any velocity, where a
1e300 kg link overflows every norm (and a 1e-300 one underflows to zero) and each relative test becomes noise."""

MEMORY_SAFETY = 1.5
"""Factor on the estimated memory of pinocchio's Data before it is compared with the available memory (other Data
objects, allocator overhead)."""

FINGERPRINT_TOL = 1e-12
"""Relative difference (to max(1, |a|, |b|)) below which a stored model quantity (mass, inertia, placement) is
unchanged: a rebuild of the same URDF that rounds differently is not a changed robot."""


PIVOT_RATIO = 0.1
"""Smallest ratio of a pivot to the largest entry left in a reduced echelon basis: bounds its coefficients."""

SPARSE_TOL = 1e-6
"""Coefficient (against a basis element's unit pivot) below which an entry is dropped if the element still passes."""

INTEGRATOR_TOL = 1e-10
"""Default relative and absolute tolerance of the hybrid integrator (`SimulationOptions.rtol`, ``atol``)."""

GAIT_TOL = 1e-11
"""Default integrator tolerance of walkers and gait searches: Newton differences return maps at steps of 1e-6."""

CONTINUATION_TOL = 1e-9
"""Integrator tolerance of the coarse gait continuation that builds a default guess (refined afterwards)."""

INTEGRATOR_TOL_MIN = 1e-14
"""Smallest accepted integrator rtol/atol: below it the error control asks for more than float64 resolves."""

INTEGRATOR_TOL_MAX = 1e-3
"""Largest accepted integrator rtol/atol: above it Dormand-Prince's error estimate no longer bounds the error."""

EVENT_TOL = 1e-12
"""Default time tolerance [s] of event location: an event is placed within 2 EVENT_TOL after the crossing (at
rtol <= 1e-10, the default and the gait tolerances; a looser rtol's default is `EVENT_TOL_SCALE` rtol)."""

EVENT_TOL_SCALE = 1e-2
"""The default event tolerance [s] per unit rtol, over one second (Drake's witness isolation: 0.01 accuracy times a
characteristic time of 1 s): max(EVENT_TOL, EVENT_TOL_SCALE rtol), at most `EVENT_TOL_DEFAULT_MAX`. Locating a
crossing of the numerical solution far below what its accuracy resolves costs re-integrated steps for nothing."""

EVENT_TOL_DEFAULT_MAX = 1e-9
"""The largest default event tolerance [s] (rtol >= 1e-7): simultaneous events are grouped within 1e-9 s."""

EVENT_TOL_MAX = 1e-6
"""Largest accepted event time tolerance [s] (the located state is projected onto its guard by this much times h')."""

GRAZING_TOL = 1e-9
"""Default |dh v| / (|dh| |v|) below which an impact is grazing (tangent to the guard, not bounced)."""

STEP_UNDERFLOW_TOL = 1e-14
"""Step size, relative to max(1, |t|) [s], below which the integrator gives up (step size underflow)."""

PENETRATION_STEP = 1e-9
"""Step [s] down to which a step pushing the state into its just-fired guard is shortened before the run
calls it a resting contact."""

SINK_TOL = 1e-12
"""Depth (the guard's unit, [m] for a foot) below min(0, h) where it was released at which a released foot that never
rose above its surface counts as falling back: its guard is armed and the step retried, so the return is located as
a new strike (well above the rounding of h, ~1e-16 m on robots of metres; well below SURFACE_TOL)."""

TIME_TOL = 1e-12
"""Slack [s], times max(1, |t|), within which a time counts as t_final or as inside [t0, t_final]."""

ZENO_RATIO_TOL = 1e-3
"""Spread of successive impact-interval ratios, relative to the ratio, below which they shrink geometrically."""

ZENO_TIME_TOL = 1e-3
"""Time left to the accumulation point, relative to max(1, t) [s], below which geometric impacts are Zeno."""

DENSE_ROOT_TOL = 1e-8
"""Time tolerance, relative to the step size, of a guard's crossing on a step's dense output: the first guess of
event location, refined by Newton's method on re-integrated steps (to EVENT_TOL)."""

EXTENSION_TOL = 1e-3
"""Largest error of a located event's short extension step (`bundleimpact.hybrid.simulate`: Heun's step from a
re-integrated step's end to the event, instead of a re-integration from the step's start), as a fraction of
the run's tolerance atol + rtol |v|, measured by the difference of its Euler and Heun velocities (an upper bound
of Heun's error on steps this short)."""

EXTENSION_STEP = 1e-3
"""Longest such extension, as a fraction of the step it locates the event in (a longer one is re-integrated)."""

CONTACT_TOL = 1e-12
"""Contact residual ([m], [rad]) and relative contact velocity above which the state is projected back."""

SPATIAL_DRIFT_TOL = 1e-14
"""Bound [m/s^2] on |omega x v| of a flat contact's frame below which pinocchio's 6D constraint is the classical one
to rounding: it holds the sole's spatial acceleration (the rate of its body twist), which differs from the classical
acceleration `Contact.drift` holds by omega x v of the linear rows (`bundleimpact.hybrid._flow`), checked as
|(v, omega)|^2 / 2 >= |omega| |v| of the frame's velocity; above it the flow solves with the classical drift. (On the
stance manifold both vanish; |omega| |v| of a 1 s talos drop's stages reaches 4e-17.)"""

DRIFT_TOL = 1e-2
"""The contact drift a run's steps leave alone, as a fraction of its absolute tolerance (at least CONTACT_TOL:
`bundleimpact.hybrid._flow.drift_tol`); loose tolerances are not paid for with a projection at every step. (A tenth
of atol costs accuracy: the rimless wheel's period at 1e-10 then misses by 1.2e-10, four times its error here.)"""

RUNAWAY_FORCE_TOL = 100.0
"""Normal forces above this many times the robot's weight, where the steps underflow with contacts sliding and no
tangential impact applies, are running away: Painlevé's case, the run stops "slipping" naming them
(`bundleimpact.hybrid.simulate`); below it the underflow is reported as one."""

FORCE_ZERO_TOL = 1e-12
"""A normal force within FORCE_ZERO_TOL x max(1, the largest force row [N]) of zero is zero as the lift-off watch
sees it: a foot held at zero force (a controller's bound, to rounding) lifts off where its force clearly crosses
zero, not where rounding first gives -0.0; the located lift-off then has f_n = -FORCE_ZERO_TOL x that scale."""

COMPLEMENTARITY_TOL = 1e-9
"""Slack of the contact complementarity conditions, relative to max(1, the largest force, impulse [N, N s],
velocity or acceleration of the problem): a normal force (impulse) above -COMPLEMENTARITY_TOL x scale counts as
>= 0, and so does a separation acceleration (post-impact normal velocity); also the slack of the friction cone."""

SLIP_SPEED_TOL = 1e-6
"""Slip speed [m/s] of a sliding contact below which its slip direction is the one held (the onset's, or the last
step's), not v_t / |v_t| (which rounding and the projections' residues dominate there); a sliding contact that has
not yet slipped this fast stops where its slip falls below -SLIP_SPEED_TOL, one that has where it reaches 0; a
contact left by a strike with a slower slip sticks."""

PROJECT_TOL = 1e-12
"""|h(q)| (the guard's unit) to which `Guard.project` puts a located event onto its surface."""

PERIOD_TOL = 1e-6
"""Step periods [s] closer than this count as one (`GaitSweep.distinct_periods`)."""

BASIN_CONVERGED_TOL = 1e-6
"""Step |P(x) - x| on the Poincare section (shape units, [rad] and [rad/s]) below which a basin cell has converged."""

LOOP_TOL = 1e-9
"""Largest |r(T) - r(0)| (tangent coordinates of the shape, [rad] or [m]) at which a shape path counts as a closed
loop (`bundleimpact.holonomy`)."""
IK_TOL = 1e-10
"""Foot position residual [m] at which the trot reference's inverse kinematics (`bundleimpact.legged.trot`) stops."""
VARIATIONAL_TOL = 1e-12
"""Relative and absolute tolerance of DOP853 on a step's state and its variational equations (exact DP)."""

PROXIMAL_TOL = 1e-12
"""Proximal regularisation and accuracy of pinocchio's constrained and impulse dynamics in the sensitivities
(a sagittal foot pinned by CONTACT_3D has a zero y row; the proximal term keeps the KKT system regular)."""

SECTION_TOL = 1e-9
"""Least norm of the post-strike section's differential dg below which the section counts as singular."""

LOCATE_TOL = 1e-10
"""Parameter tolerance (the parameter's unit; [rad] for the slope) of Brent's method locating a period doubling."""

PARAMETER_STEP = 1e-6
"""Relative central-difference step of dP/dp for a model parameter of a continuation (the slope's is exact)."""

COLLAPSE_TOL = 1e-6
"""A period-2 point whose two steps differ by less than this (|P(x) - x| on the section) lies on the period-1
family (every fixed point of P is one of P^2): the period-2 continuation refuses it."""

INFINITESIMAL_TOL = 1e-12
"""Eigenvalues of the pinned-stance kinetic energy A_h below this times its largest count as zero (the motions
that move only infinitesimal bodies, `bundleimpact.gait._pinned`)."""

INFINITESIMAL_MASS_TOL = 1e-9
"""`bi.gait.walker_spec` takes a body of mass in (0, INFINITESIMAL_MASS_TOL x total mass] as infinitesimal (its exact
limit changes the gait by the order of this ratio, below what a finite mass would resolve)."""

SPOKE_TOL = 1e-9
"""`bi.gait.walker_spec` takes feet for a wheel's spokes when their radii agree to SPOKE_TOL relative and their
angles are 2 pi / N apart to SPOKE_TOL [rad]."""

KNEE_LOCK_TOL = 1e-5
"""A knee this close [rad] to its stop (or past it) at the start of a step starts locked (`bi.gait.Walker`); above
Newton's finite-difference steps, so a perturbed locked knee is projected back onto its stop."""

ORBIT_TOL = 1e-10
"""|P(x) - x| (section coordinates: [s], q's and v's units) at which Newton on a return map stops:
`bundleimpact.find_periodic_orbit`, `bi.gait.find_limit_cycle` and each point of `bi.gait.continue_gait`."""

SWEEP_NEWTON_TOL = 1e-8
"""|P(x) - x| at which `bi.gait.slope_sweep`'s continuation from slope to slope stops (a guess for the next)."""

SETTLE_TOL = 1e-7
"""A slope sweep's transient has settled once consecutive strides' states agree to this (`bi.gait.slope_sweep`)."""

COMPLEX_TOL = 1e-9
"""A Floquet multiplier whose |imaginary part| is below this counts as real (the Neimark-Sacker test of every
continued family, gaits and periodic orbits: `bundleimpact._fixed_point`)."""

QUADRATURE_TOL = 1e-13
"""Absolute and relative tolerance of the quadrature of the rimless wheel's closed-form period."""

ORBIT_STEP = 1e-5
"""Default central-difference step (section coordinates) of the return map's Jacobian in
`bundleimpact.find_periodic_orbit`: truncation error ~ step^2 |P'''|, noise ~ (event and integration error,
~1e-12) / step; on the vibrating-table ball 1e-5 gives the multipliers to 1e-9 (1e-6: 7e-7, 1e-4: 2e-7)."""

SAGITTAL_TOL = 1e-12
"""Largest |y row| of a planar contact's world-aligned Jacobian for pinocchio's 3D contact to stand in for it in
the exact Jacobian of a periodic orbit (the robot stays in the x-z plane)."""

REST_MOMENTUM_TOL = 1e-9
"""Momentum of the infinitesimal bodies along their free directions, relative to |M_l| |v|, below which a
post-strike shape counts as having them at rest there (a planted infinitesimal foot: one more section row,
`bundleimpact.gait.sensitivity.section_basis`)."""

BALANCE_QP_REG = 1e-8
"""Diagonal added to the Hessian of `bi.legged.BalanceQP`'s quadratic program (accelerations [1/s^2] and forces
[N]) so it is strictly convex where the tasks leave directions free (quadprog needs it); small against the
weakest task weight (1e-4 on the forces)."""

BALANCE_UNLOAD_TOL = 1e-4
"""Force bound [N] below which `bi.legged.BalanceQP` fixes an unloading foot's force to (0, 0, bound) instead of
bounding it inside its cone (a cone squeezed to a point is a degenerate feasible set for quadprog)."""

LIFT_STEP = 1e-7
"""Central-difference step (section coordinates) of the derivative of a chart's lift x -> (t, q, v) on the section
(`bundleimpact.orbit_continuation`): geometry only, no simulation, so truncation ~ step^2 and rounding ~ 1e-16 / step
give it to ~1e-9, enough for the corrector's Newton matrix (the orbits themselves are exact to ORBIT_TOL)."""

FORCE_EVENT_TOL = 1e-6
"""Largest normal force, relative to the robot's weight, at a lift-off that the exact Jacobian takes for a crossing of
f_n = 0 (`bundleimpact._orbit_jacobian`); a contact released at once with a pulling force is refused by name."""

MOTION_CHECK_TOL = 1e-6
"""Agreement, relative to 1 + the derivative's size + the differentiated quantity's size / time scale, that a
`bundleimpact.hybrid.rigid_motion.RigidMotion`'s velocity and acceleration must have with central differences of
its pose and velocity (extrapolated central differences of step 1e-4 time scales: their own error is ~1e-13
relative)."""

ROTATION_TOL = 1e-9
"""Largest entry of R^T R - I of a rotation matrix a moving body's pose may return (and det R > 0)."""

RELEASE_TOL = 1e-8
"""Largest distance between the unit gradients (t, q, v) of the normal forces of contacts released at one lift-off for
the exact Jacobian to take them as one crossing of one surface (`bundleimpact._orbit_jacobian`); further apart, a
perturbation releases them in turn and the return map has no derivative there."""

SIMULTANEOUS_TOL = 1e-9
"""Time [s], times max(1, |t|), within which the exact Jacobian (`bundleimpact._orbit_jacobian`) takes two events of a
return for one instant (the simulator logs a shared release, or strikes on two guards, as events at one time or
within its event tolerance, at most 1e-6 s times a step's fraction): such a cluster is differentiated only where the
order of its events does not matter, else refused by name."""

ORDER_TOL = 1e-7
"""Largest difference, relative to the largest entry, between the saltation products of contacts released at one
instant taken in different orders (and between a normal force's gradients with and without the other contacts
held) for the exact Jacobian to take the order as immaterial (`bundleimpact._orbit_jacobian`): decoupled contacts
agree to rounding (1e-12 measured on tests/test_orbit_releases.py's twins), coupled ones differ at O(1)."""

JACOBIAN_CHECK_TOL = 1e-6
"""Agreement, relative to 1 + the Jacobian's size + the map's output size, that a user's ``symmetry_jacobian``
(`bundleimpact.orbits.find_periodic_orbit`) or control ``jacobian`` (`bundleimpact._control_jacobian`) must have with
extrapolated central differences of the map (step JACOBIAN_CHECK_STEP, their own error ~1e-12 relative) at
set-up."""

LEAVING_TOL = 1e-9
"""Most negative rate dh/dt, relative to 1 + max|dh| max|v|, that `bundleimpact.orbits.find_periodic_orbit` accepts
from a guess as leaving its section's guard (a held or plastic contact leaves it at dh/dt = 0 up to rounding)."""


ENERGY_GAIN_TOL = 1e-9
"""Relative gain of kinetic energy T(v+) - T(v-) over T(v-) at a strike on fixed surfaces above which it is no
rounding (`bundleimpact.hybrid.simulate`'s `ImpactEnergyWarning`)."""
