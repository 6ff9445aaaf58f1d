"""`mtaps bound`: the best average reduction ANY controller can reach inside the tension bands.

What is bounded. The paper's ship motions are regular: roll and pitch are sines whose periods
have a common multiple T (13/6 s -> 78 s, 14/6 s -> 42 s, rig 6/10 s -> 30 s, 8/12 s -> 24 s).
On the linearisation of our plant (exudyn_model/linear.py, about the static equilibrium with
every tagline at its pretension F_s) every controller, however clever, produces tagline commands
u(t); after the transients the swing it leaves is the plant's response to the ship plus u. For an
LTI plant under a T-periodic disturbance and a convex objective, the optimum over a long horizon
can be taken T-periodic (the average of the T-shifted copies of an optimal command is periodic,
feasible, since the bands are convex, and no worse, since the objective is convex). So the
bound is one periodic optimisation over one common period (an irregular sea has none: its
bound is the finite-horizon clairvoyant one, clairvoyant.py, which shares with this one the
scenario handling (bound_scenario.py), the uncontrolled reference (bound_reference.py) and the
report's pieces (bound_report.py)):

- unknowns: the four tension commands as periodic samples `control_dt` apart (default 0.2 s,
  10 per rig pendulum period), linearly interpolated (so a sample inside the band keeps the
  whole command inside it: the bands are plain variable bounds); plus, per angle, a max and a
  min auxiliary;
- the steady-state response of every angle and every measured (lagged) tension is linear in the
  samples: the Fourier coefficients of one interpolation hat times frequency_response(plant,
  k omega0) at every harmonic k of the grid, by inverse FFT, and shifted per sample (a
  circulant map); the ship's response through the disturbance columns at the roll and pitch
  harmonics (the linear plant has no intermodulation); in the state-space form the commands'
  part is the plant's periodic state response instead (x at the last sample = x at the first);
- constraints: every command inside [F_s - delta, F_s + delta] (bounds); the winch's rate
  limit on the actual tension, |T(t + 10 ms) - T(t)| <= winch.rate_limit * 10 ms (the Exudyn
  winch limits each co-simulation step's change); the actual tension is a first-order lag of
  the command, a positive unit-gain filter, so it stays inside the band by itself (checked);
- objective: the average over the case's angles (theta1, psi1, and theta2, psi2 with a slender
  beam) of (max - min) / 2 of the angle divided by the uncontrolled half peak-to-peak: the
  tables' reduction ratio, so minimising it maximises the average reduction. A linear
  programme, solved by scipy.optimize.linprog (HiGHS).

Sampling. The angles' max and min are constrained at every point of a grid `grid_dt` apart
(default 25 ms), and so are the winch's rates where the optimum needs them. On the real plant
the LP is in state-space form (periodic_sparse.py): the plant's state at every command sample is
an unknown too, the dynamics between samples short equality rows, each grid point's angle a row
of about 25 nonzeros, so every grid point goes in at once and HiGHS's interior point runs once
(twice if the optimum breaks the rate limit: the rate rows go in and it solves again). Rig cond.
1, 0.2 s samples: 3 900 unknowns, 12 900 rows, HiGHS 1.1 s where the dense form's 16
cutting-plane rounds took 139 s (88 % of it in HiGHS; both at load 2). The dense form remains
for a plant without a usable state space (a free mode: A singular; feedthrough from the
commands) and as the cross-check (`LPSettings.form = "dense"`): its rows hold each angle's
periodic response to every command sample (the Fourier coefficients of one interpolation hat
times the frequency response, by inverse FFT, shifted per sample), too dense to take every grid
point, so it starts from a coarse subset of the grid, evaluates the solution on the whole grid,
adds the local maxima of every violated constraint (and their neighbours), until nothing on the
grid is violated by more than `tol` (1e-3) of its scale (the angle's reference amplitude: 0.1
point of reduction; the rate limit). The two forms differ by that slack and by the dense form's
harmonics above the grid's Nyquist frequency, which it drops: on the shipped cases the
state-space bound (25 ms grid) is 0.002-0.043 points above the dense one (50 ms)
(tests/control/test_bound_lp.py compares them on a hand plant). The optimum is then re-evaluated
on a grid 4x finer with 4x the harmonics: `amplitude_rel_error` (how far the grid's half
peak-to-peak falls short of the near-continuous one, relative), `reduction_error` (the same in
points of reduction) and `band_violation_N` are reported. The command basis was checked on a
hand-checkable plant (tests/control/test_bound_lp.py): samples 0.05 s and 0.1 s apart held, and
0.2 s apart interpolated, give the same bound within 0.1 point.

Uncontrolled reference (the denominator). By default the same metric the tables use: the
Exudyn run of the scenario's "without" case (taglines detached, same plant and ship, the
scenario's [time] and [evaluation] window, 120 s / last 60 s for the paper's scenarios). The
linear model's own uncontrolled response (linearised with the taglines slack, F_s = 0) is
reported beside it, and the reduction against it too (`reduction_linear`): the first is the
figure comparable with `mtaps tables`, the second is free of the linearisation's error in the
uncontrolled amplitude. The pretension-only response (every command at F_s) is reported for
comparison; with zero band width the bound is exactly that.

What it leaves out: the co-simulation's one-step delay (a periodic command can be issued a step
early, so it costs a periodic optimum nothing), and whatever the linear model leaves out
(gripper slip, the Exudyn plant's roll x pitch intermodulation and other nonlinear terms,
exudyn_model/linear.py). A controller must also find the optimum causally from measurements;
the bound assumes the whole periodic command is known, so no controller does better on the
linear plant.

Positioning (`max_offset_deg`, CLI --max-offset-deg). The optimum above keeps whatever mean
offset suits it (rig cond. 1: theta1 +2.68 deg, the pretensions' pull); a positioning controller
must also hold the mean of theta1 and psi1 near the crane-frame vertical, which costs damping
authority. With max_offset_deg = X the mean over the period of theta1 and of psi1 (absolute:
the operating point y0 plus the commands' DC response; the ship adds no mean) is held in
[-X, +X]: 4 more rows, linear in the commands. The fair reference for a positioning controller.

Reported per angle: uncontrolled amplitude (Exudyn, linear), pretension-only amplitude, bound
amplitude (deg), reduction, the optimum's mean offset (operating point + the periodic mean) and
peak |angle|; per tagline the fraction of the period the command spends at a band edge.

The pieces: periodic_ship.py (the sea's harmonics), periodic_response.py (the responses on the
grid), periodic_sparse.py (the state-space form), periodic_lp.py (settings, the form, the dense
cutting planes, the finer check); this module the scenario's bound, its summary and Markdown.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.control.bound_progress import Heartbeat
from orchestrator.control.bound_reference import (
    check_reference,
    exudyn_uncontrolled,
    exudyn_uncontrolled_stats,
)
from orchestrator.control.bound_report import (
    BoundReport,
    average,
    md_number,
    md_positioning,
    md_taglines,
    offset_summary,
    tagline_summary,
)
from orchestrator.control.bound_scenario import (
    ANGLE_INDEX,
    BoundError,
    apply_overrides,
    case_angles,
    load_for_bound,
    scenario_bands,
)
from orchestrator.control.periodic_lp import (
    DEFAULT_LP_SETTINGS,
    LPPlant,
    LPSettings,
    PeriodicOptimum,
    solve_periodic,
)
from orchestrator.control.periodic_response import linear_uncontrolled
from orchestrator.control.periodic_ship import common_period, ship_harmonics
from orchestrator.control.periodic_sparse import StateSpace

#: the names the periodic bound's users take from here (the pieces live in the modules above)
__all__ = [
    "ANGLE_INDEX",
    "BoundError",
    "BoundResult",
    "LPPlant",
    "LPSettings",
    "PeriodicOptimum",
    "apply_overrides",
    "case_angles",
    "common_period",
    "compute_bound",
    "exudyn_uncontrolled",
    "exudyn_uncontrolled_stats",
    "format_md",
    "load_for_bound",
    "scenario_bands",
    "ship_harmonics",
    "solve_periodic",
]

#: the reductions averaged over the case's angles
AVERAGED = ("reduction", "reduction_linear", "pretension_reduction")


class BoundResult(BoundReport):
    """The periodic bound of one scenario; `optimum` is its PeriodicOptimum."""


def _angle_summary(
    opt: PeriodicOptimum,
    angles: Sequence[str],
    exu_ref: Mapping[str, float] | None,
    lin_ref: Mapping[str, float],
    ref: Mapping[str, float],
) -> dict[str, dict[str, float]]:
    """Per angle: the uncontrolled references, the pretension-only and the bound amplitudes
    (deg), their reductions, the optimum's mean and peak."""
    deg = math.degrees
    per_angle = {}
    for a in angles:
        y, y_pre = opt.angles[a], opt.pretension_angles[a]
        amp, amp_pre = 0.5 * float(np.ptp(y)), 0.5 * float(np.ptp(y_pre))
        entry = {
            "uncontrolled_exudyn_deg": deg(exu_ref[a]) if exu_ref else math.nan,
            "uncontrolled_linear_deg": deg(lin_ref[a]),
            "pretension_deg": deg(amp_pre),
            "pretension_reduction": 1.0 - amp_pre / ref[a],
            "pretension_mean_deg": deg(float(np.mean(y_pre))),
            "pretension_max_abs_deg": deg(float(np.max(np.abs(y_pre)))),
            "bound_deg": deg(amp),
            "reduction": 1.0 - amp / ref[a],
            "reduction_linear": 1.0 - amp / lin_ref[a],
            "mean_deg": deg(float(np.mean(y))),
            "max_abs_deg": deg(float(np.max(np.abs(y)))),
        }
        per_angle[a] = entry
    return per_angle


def _lp_summary(opt: PeriodicOptimum, linearize_s: float) -> dict[str, Any]:
    """The LP's size, rounds, times and its check on the finer grid."""
    return {
        "status": opt.status,
        "command_samples_per_tagline": opt.samples,
        "control_dt_s": opt.period / opt.samples,
        "variables": opt.n_variables,
        "rows": opt.n_rows,
        "rounds": opt.rounds,
        "form": opt.form,
        "nonzeros": opt.nonzeros,
        "solve_s": opt.solve_s,
        "linearize_s": linearize_s,
        "objective": opt.objective,
        **opt.check,
    }


def _load_for_bound(
    scenario: Any, overrides: Mapping[str, Any], fmu_dir: str | Path
) -> tuple[Any, dict[str, float], float]:
    """load_for_bound, refused for an irregular sea (the clairvoyant bound's)."""
    sc, bands, band_scale = load_for_bound(scenario, overrides, fmu_dir)
    if sc.sea is not None:
        raise BoundError(
            f"{sc.path}: [ship] spectrum: the periodic bound is for a regular (periodic) sea; "
            "an irregular sea has the clairvoyant bound (orchestrator/control/clairvoyant.py, "
            "which `mtaps bound` runs for it)"
        )
    return sc, bands, band_scale


def lp_plant(plant: Any, rate_limit: float | None) -> LPPlant:
    """The LP's view of a linear plant (exudyn_model.linear.LinearPlant) and the winch's rate
    limit: its frequency response, operating point and bands, and its state space where the
    state-space form can take it (no feedthrough from the commands)."""
    from exudyn_model.linear import frequency_response

    ss = None
    if not np.any(plant.D_u):
        ss = StateSpace(plant.A, plant.B, plant.E, plant.C)
    return LPPlant(
        lambda w: frequency_response(plant, w),
        plant.y0,
        plant.u0,
        plant.F_s,
        plant.delta,
        rate_limit=rate_limit,
        state_space=ss,
    )


def compute_bound(
    scenario: Any,
    overrides: Mapping[str, Any] | None = None,
    *,
    reference: str = "exudyn",
    settings: LPSettings = DEFAULT_LP_SETTINGS,
    fmu_dir: str | Path = "build/fmus",
) -> BoundResult:
    """The bound for a Scenario (or a scenario file) with what-ifs `overrides` (see
    apply_overrides). reference: "exudyn" (the tables' uncontrolled run, default) or "linear"
    (the linear model with the taglines slack): the denominator of the reductions the LP
    maximises; both are reported.

    Phases: the scenario and its what-ifs; the plant, its bands and linearisation; the
    uncontrolled references; the periodic LP; the summary (bound.json)."""
    from exudyn_model.linear import linearize
    from orchestrator.system import plant_params

    check_reference(reference)
    overrides = dict(overrides or {})
    sc, bands, band_scale = _load_for_bound(scenario, overrides, fmu_dir)
    p = plant_params(sc)
    ship = ship_harmonics(sc.ship)
    F_s, delta = scenario_bands(p, sc, bands, band_scale)
    angles = case_angles(sc.payload)
    t0 = time.perf_counter()
    plant = linearize(p, F_s, delta)
    linearize_s = time.perf_counter() - t0
    lin_ref = linear_uncontrolled(p, ship)
    exu_ref = None
    if reference == "exudyn":
        with Heartbeat("the uncontrolled Exudyn run", who="bound"):
            exu_ref = exudyn_uncontrolled(sc)
    ref = exu_ref if exu_ref is not None else lin_ref
    opt = solve_periodic(lp_plant(plant, p.winch.rate_limit), ship, angles, ref, settings=settings)
    per_angle = _angle_summary(opt, angles, exu_ref, lin_ref, ref)
    summary = {
        "scenario": sc.name,
        "scenario_file": str(sc.path),
        "overrides": {k: v for k, v in overrides.items()},
        "reference": reference,
        "period_s": opt.period,
        "ship": dict(sc.ship),
        "angles": per_angle,
        "average": average(per_angle, AVERAGED),
        "taglines": tagline_summary(opt.command, opt.tension, F_s, delta),
        "offset_constraint": offset_summary(
            settings.max_offset_deg,
            math.degrees(float(np.mean(opt.angles["theta1"]))),
            math.degrees(float(np.mean(opt.angles["psi1"]))),
        ),
        "lp": _lp_summary(opt, linearize_s),
    }
    return BoundResult(sc.name, overrides, reference, summary, opt)


def _md_rows(lp: Mapping[str, Any]) -> str:
    """The LP's rows and how they were solved, in words."""
    if lp.get("form", "dense") == "dense":
        return f"{lp['rows']} rows after {lp['rounds']} cutting-plane rounds"
    solves = f"{lp['rounds']} HiGHS solve{'s' if lp['rounds'] > 1 else ''}"
    return f"{lp['rows']} sparse rows ({lp['nonzeros']} nonzeros, state-space form), {solves}"


def format_md(result: BoundResult) -> str:
    """The bound as Markdown: per angle and on average, per tagline, the LP's size."""
    s = result.summary
    f = md_number
    what = ", ".join(f"{k}={v}" for k, v in s["overrides"].items()) or "none"
    lines = [
        f"### Bound: {s['scenario']} (period {s['period_s']:g} s; what-ifs: {what})",
        "",
        f"Half peak-to-peak / deg; reductions against the {s['reference']} uncontrolled run "
        "(and against the linear model's own); mean and peak of the optimum in the crane frame.",
        "",
        "| angle | uncontrolled (Exudyn) | uncontrolled (linear) | pretension only | bound | "
        "reduction % | reduction % (linear ref.) | mean | peak abs |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for a, e in s["angles"].items():
        lines.append(
            f"| {a} | {f(e['uncontrolled_exudyn_deg'])} | {f(e['uncontrolled_linear_deg'])} | "
            f"{f(e['pretension_deg'])} | {f(e['bound_deg'])} | {f(100 * e['reduction'], 1)} | "
            f"{f(100 * e['reduction_linear'], 1)} | {f(e['mean_deg'])} | {f(e['max_abs_deg'])} |"
        )
    av = s["average"]
    lines += [
        f"| **average** | | | {f(100 * av['pretension_reduction'], 1)} % | | "
        f"**{f(100 * av['reduction'], 1)}** | {f(100 * av['reduction_linear'], 1)} | | |",
        "",
    ]
    lines += md_taglines(s["taglines"])
    lp = s["lp"]
    lines += md_positioning(s.get("offset_constraint", {}), "")
    lines += [
        "",
        f"LP ({lp['status']}): {lp['variables']} variables ({lp['command_samples_per_tagline']} "
        f"command samples per tagline, {lp['control_dt_s'] * 1000:.0f} ms apart, linearly "
        f"interpolated), {_md_rows(lp)}, {lp['solve_s']:.1f} s (linearisation "
        f"{lp['linearize_s']:.1f} s); on a 4x finer grid the amplitudes are within "
        f"{100 * lp['amplitude_rel_error']:.2f} % ({100 * lp['reduction_error']:.2f} points of "
        f"reduction) and the tensions within "
        f"{lp['band_violation_N']:.3g} N of the bands; peak winch rate "
        f"{lp['rate_max_N_s']:.3g} N/s.",
    ]
    return "\n".join(lines)
