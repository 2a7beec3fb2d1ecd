"""A ball on a vibrating table: its period-1 bouncing orbit found by Newton, against the closed forms.

The table moves as s(t) = A sin(w t), the ball (restitution e on the velocity relative to the table,
Gamma = A w^2 / g) flies freely between impacts. Derivation of the closed forms: a period-1 orbit bounces
once every T = 2 pi n / w at the same phase phi, so the flight returns to its height in time T,
u+ = g T / 2 and u- = -g T / 2 (absolute velocities). Newton's law u+ - s' = -e (u- - s'),
s' = A w cos(phi), gives g T (1 - e) / 2 = (1 + e) A w cos(phi), i.e.

    cos(phi) = n pi (1 - e) / (Gamma (1 + e)),  so the orbit exists iff Gamma >= n pi (1 - e) / (1 + e).

Multipliers: the impact map (phi_k, u_k) -> (phi_k+1, u_k+1) is implicit through the flight time tau,
F = A sin(phi) + u tau - g tau^2 / 2 - A sin(phi + w tau) = 0, with F_phi = 0, F_u = T and
F_tau = -(g T / 2 + A w cos phi) = -D at the orbit; phi' = phi + w tau, u' = (1 + e) A w cos(phi') - e (u - g tau).
With D = g T / (1 + e) (from the phase relation) the Jacobian is

    [[1, w T / D], [-(1 + e) A w sin(phi), -e + e g T / D - (1 + e) A w^2 T sin(phi) / D]],

of determinant e^2 and trace 1 + e^2 - (1 + e)^2 Gamma sin(phi). A multiplier reaches +1 where sin(phi) = 0
(the saddle-node at the threshold) and -1 where 1 + trace + e^2 = 0: period doubling at
Gamma sin(phi) = 2 (1 + e^2) / (1 + e)^2, i.e. Gamma_pd^2 = (n pi (1 - e) / (1 + e))^2 + (2 (1 + e^2) / (1 + e)^2)^2.

bi.continue_periodic_orbit follows the period-1 family over Gamma (bi.find_periodic_orbit's Newton on the section
at the table, multipliers from the exact Jacobian) and locates the doubling (Brent on det(I + DP)); continued down
(pseudo-arclength), it turns at the saddle-node Gamma = n pi (1 - e) / (1 + e) onto the unstable orbit of phase -phi.
--plot draws the bifurcation diagram (impact phases after a transient; the continued branches, unstable dashed).

    python examples/vibrating_table.py out/vibrating_table.json --plot out/vibrating_table.png
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import bundleimpact as bi

G, W = 9.81, 2 * math.pi


def system(ball: bi.Robot, e: float):  # noqa: ANN201 - Gamma -> the bounce on the table of that Gamma
    def resets(gamma: float) -> list[bi.Reset]:
        table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
        return [bi.Reset(table, impact=table.impact(e))]
    return resets


def family(ball: bi.Robot, e: float, n: int, start: float, stop: float) -> bi.OrbitFamily:
    """The period-1 branch over Gamma in [start, stop], from a guess 4 ms and 5 cm/s off the orbit at start."""
    A, T = start * G / W**2, 2 * math.pi * n / W
    t0 = math.acos(n * math.pi * (1 - e) / (1 + e) / start) / W + 0.004
    guess = (t0, [A * math.sin(W * t0) + 0.05], [G * T / 2 - 0.05])
    return bi.continue_periodic_orbit(ball, system(ball, e), guess, start=start, stop=stop, period=T, steps=12)


def phases(ball: bi.Robot, gamma: float, e: float, bounces: int, keep: int) -> list[float]:
    """Impact phases w t in (-pi, pi] of the last ``keep`` of ``bounces`` bounces, thrown up from the table at t = 0."""
    table = bi.VibratingTable(ball, "ball_bottom", amplitude=gamma * G / W**2, frequency=W)
    run = bi.simulate(ball, [0.051], [G * math.pi / W], t_final=10.0 * bounces, max_impacts=bounces,
                      guards=[bi.Reset(table, impact=table.impact(e))])
    return [math.remainder(ev.time * W, 2 * math.pi) for ev in run.impacts[-keep:]]


def main(output: Path, e: float, n: int, plot: Path | None) -> dict:
    ball = bi.load("bouncing_ball")
    threshold = n * math.pi * (1 - e) / (1 + e)
    doubling = math.hypot(threshold, 2 * (1 + e * e) / (1 + e) ** 2)
    rows = {}
    print(f"ball on a table, e = {e}, n = {n}: threshold {threshold:.12f}, doubling {doubling:.12f}")
    branch = family(ball, e, n, threshold + 0.02, doubling + 0.3)
    for gamma, o in zip(branch.parameters, branch.orbits, strict=True):
        phi = math.acos(threshold / gamma)
        trace = 1 + e * e - (1 + e) ** 2 * gamma * math.sin(phi)
        closed = np.sort_complex(np.roots([1.0, -trace, e * e]))
        error = float(np.abs(np.sort_complex(o.multipliers) - closed).max())
        rows[f"{gamma:.6f}"] = {"phase": o.t * W % (2 * math.pi), "phase_closed_form": phi,
                                "threshold_from_orbit": gamma * math.cos(o.t * W), "multiplier_error": error,
                                "multipliers": [str(m) for m in o.multipliers], "stable": o.stable}
        print(f"  Gamma {gamma:.6f}: phase {o.t * W % (2 * math.pi):.12f} (closed form {phi:.12f}), Gamma cos(phase) "
              f"{gamma * math.cos(o.t * W):.12f}, |multipliers| {np.abs(o.multipliers)}, error {error:.1e}")
    found = next(b.parameter for b in branch.bifurcations if b.kind == "period-doubling")
    print(f"  period doubling at Gamma = {found:.12f} (closed form {doubling:.12f}, {found - doubling:+.1e})")
    turned = family(ball, e, n, threshold + 0.25, threshold - 0.1)  # down to the fold, back up on the unstable half
    fold = turned.bifurcations[0].parameter
    print(f"  fold at Gamma = {fold:.12f} (closed form {threshold:.12f}, {fold - threshold:+.1e}); {turned.message}")
    result = {"threshold": threshold, "doubling_closed_form": doubling, "doubling_found": found, "fold_found": fold,
              "orbits": rows}
    if plot is not None:
        from matplotlib.figure import Figure  # no pyplot: no display needed
        fig = Figure(figsize=(7, 4.5))
        ax = fig.subplots()
        for gamma in np.linspace(1.1, 1.9, 41):
            ys = phases(ball, gamma, e, 120, 40)
            ax.plot([gamma] * len(ys), ys, ".", color="k", ms=2)
        for fam, color, label in ((branch, "C0", "period-1 branch (continued)"),
                                  (turned, "C2", "round the fold (pseudo-arclength)")):
            phase = np.array([math.remainder(o.t * W, 2 * math.pi) for o in fam.orbits])
            ax.plot(fam.parameters, phase, "--", color=color, lw=1.2)  # unstable dashed, stable solid over it
            ax.plot(np.where(fam.stable, fam.parameters, np.nan), phase, "-", color=color, lw=1.2, label=label)
        ax.axvline(doubling, color="C3", lw=0.8, label="closed-form doubling")
        ax.set(xlabel="Gamma = A w^2 / g", ylabel="impact phase [rad]", title=f"ball on a vibrating table, e = {e}")
        ax.legend(fontsize=8)
        plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(plot, dpi=110)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    print(f"wrote {output}" + ("" if plot is None else f" and {plot}"))
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, nargs="?", default=Path("out/vibrating_table.json"))
    parser.add_argument("--e", type=float, default=0.5, help="restitution on the relative velocity")
    parser.add_argument("--n", type=int, default=1, help="table periods per bounce")
    parser.add_argument("--plot", type=Path, default=None, help="write the bifurcation diagram here (PNG)")
    main(*vars(parser.parse_args()).values())
