"""The clairvoyant bound: the best any controller could do knowing the whole future ship motion.

What is bounded. In an irregular sea the motion never repeats, so the periodic bound
(bound.py) has no period to work on. Over a finite horizon, though, every controller, causal or
not, produces some tagline commands u(t); on the linear plant (exudyn_model/linear.py, the
same linearisation the periodic bound uses: the static equilibrium under the pretensions F_s,
winch lag included) the swing it leaves in the evaluation window is the response to the ship
record plus u, from the state the run starts in. So the minimum of the run's statistic over
every command inside the bands, with the *realised* ship record known in advance, is a
ceiling for every causal controller: a causal controller's commands are one point of the
feasible set, seen from the same start. It is a linear programme:

- horizon: the evaluation window (the scenario's [evaluation] window_s, at the end of its
  [time] stop) and a warm-up before it (default: all of the run before the window, so the LP
  starts where and when the run starts);
- ship record: the scenario's ShipMotion FMU itself, stepped by the orchestrator's master at
  the run's step with the run's parameters (seed included) and events: the realisation `mtaps
  run` sees, sample for sample (tests/control/test_clairvoyant_cb.py compares it with a run's
  timeseries.csv). Between samples the crane extrapolates each step's roll and pitch to second
  order from their rates and accelerations; the ship's drive on the linear plant is integrated
  exactly over that polynomial, step by step;
- unknowns: the four commands as samples `control_dt` apart (default 0.2 s, as the periodic
  bound), linearly interpolated (so a sample inside the band keeps the whole command in it:
  plain bounds); the plant's state at every sample, in real modal coordinates, the dynamics as
  sparse equality rows exact for the interpolated command (matrix exponentials); per angle a
  max and a min;
- constraints: every angle between its min and max on a grid `grid_dt` apart inside the
  window (50 ms by default); the winch's rate limit as the Exudyn winch applies it per
  co-simulation step h, |command - tension| (1 - exp(-h / tau)) <= rate_limit h, at every
  sample (between samples command - tension is monotone for an interpolated command, so the
  samples bound it; the limit then never clips and the linear lag is exact), added only if
  the optimum without it breaks it; tensions stay in their band by themselves (a unit-gain lag
  of an in-band command from an in-band start);
- objective: the run's statistic, the average over the case's angles of half peak-to-peak
  over the window divided by the uncontrolled half peak-to-peak (its minimum is the largest
  average reduction). Solved by scipy.optimize.linprog (HiGHS's interior point, no presolve,
  no crossover: horizon_lp.SOLVER_ATTEMPTS says why) on scipy.sparse rows.

The optimum's command is then simulated on the run's own grid (every step h of the window,
exactly the samples metrics.json uses) and the statistics there are reported beside the LP's:
half peak-to-peak, rms about 0, mean and peak per angle, through orchestrator.metrics. The LP
sees the angles only on its grid, so its value is a relaxation (a ceiling on the reduction for
commands interpolated at control_dt); the run-grid value is what that command achieves;
`reduction_error` is the difference. The rms of the optimum is reported, not bounded (an
rms-optimal command is a quadratic programme; this one minimises half peak-to-peak).

The start. `start = "run"` (default): the state the run starts in (the scenario's initial
angles, at rest in the crane frame, every tension at F_s; the pretension equilibrium is
elsewhere, so there is a start-up transient to remove in the warm-up); "rest": at rest at the
pretension equilibrium; "free": the LP chooses the state at the start of the warm-up (no
controller can do better over the window from any history: the loosest ceiling). A warm-up
shorter than the run's lead-in starts the LP later, at that state; its effect is measured in
docs/design.md ("The clairvoyant bound").

Positioning (max_offset_deg): the means of theta1 and psi1 over the window (absolute, crane
frame, on the run's grid) are held within +-max_offset_deg, as for the periodic bound (running
sums over the samples: one row holding a whole mean would be dense).

What it leaves out: the linear model's omissions (heave: exudyn_model/linear.py has no heave
input, so the record's heave is reported, not applied; gripper slip; roll x pitch
intermodulation), the co-simulation's one-step delay and zero-order hold of the commands
(a clairvoyant controller issues the command a step early, at no cost), and every limit a
real controller has besides the bands (measurement, prediction, computation).

The pieces: horizon.py (settings, time grid, plant, optimum), horizon_record.py (the ship
record), horizon_maps.py (exact discretisation, modal form), horizon_rows.py (the rows),
horizon_lp.py (the solve), clairvoyant_report.py (the Markdown); this module the case and the
summary.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.control.bound_reference import check_reference, exudyn_uncontrolled_stats
from orchestrator.control.bound_report import (
    BoundReport,
    average,
    band_violation,
    offset_summary,
    tagline_summary,
)
from orchestrator.control.bound_scenario import (
    ANGLE_INDEX,
    case_angles,
    load_for_bound,
    scenario_bands,
)
from orchestrator.control.horizon import (
    DEFAULT_HORIZON_SETTINGS,
    Horizon,
    HorizonOptimum,
    HorizonPlant,
    HorizonSettings,
    make_horizon,
)
from orchestrator.control.horizon_lp import solve_horizon
from orchestrator.control.horizon_maps import ship_response
from orchestrator.control.horizon_record import ShipRecord, ship_record

#: the reductions averaged over the case's angles
AVERAGED = (
    "reduction",
    "reduction_linear",
    "pretension_reduction",
    "run_grid_reduction",
    "rms_reduction",
)


def start_state(plant: Any, sc: Any) -> np.ndarray:
    """The state deviation (linear.py's x) the run starts in: the scenario's initial angles,
    at rest in the crane frame, every tension at the plant's u0. In the ASPD the body hangs
    along (theta2, psi2), the smallest rotation from its -z axis (exudyn_model/crane.py)."""
    from exudyn_model.kinematics import swing_vector

    init = {a: float(sc.initial.get(f"{a}_0", 0.0)) for a in ANGLE_INDEX}
    names = plant.x_names
    nq = (len(names) - 4) // 2
    q = np.zeros(nq)
    for i, name in enumerate(names[:nq]):
        if name in init:
            q[i] = init[name]
    if "phi_x" in names:
        a = swing_vector(init["theta2"], init["psi2"])
        down = np.array([0.0, 0.0, -1.0])
        axis = np.cross(down, a)
        s = float(np.linalg.norm(axis))
        if s > 1e-15:
            i = names.index("phi_x")
            q[i : i + 3] = axis / s * math.atan2(s, float(down @ a))
    x = np.zeros(len(names))
    x[:nq] = q - np.asarray(plant.q0, float)
    return x


def _window_stats(y: np.ndarray, k: slice) -> dict[str, dict[str, float]]:
    """The run's statistics (orchestrator.metrics: half p-p, mean, peak, rms; deg) of every
    angle (y's columns in Y_NAMES order) over the window k."""
    from orchestrator.metrics import angle_stats_deg

    return {a: angle_stats_deg(y[k, o]) for a, o in ANGLE_INDEX.items()}


def linear_uncontrolled_stats(p: Any, sc: Any, record: ShipRecord, hz: Horizon) -> dict:
    """The linear model's uncontrolled run (taglines slack: linearised at F_s = 0) from the
    run's start under the same record: the window's statistics per angle (deg)."""
    from exudyn_model.linear import linearize

    plant = linearize(p, np.zeros(4), np.zeros(4))
    x = ship_response(plant.A, plant.E, record.drive, hz.h, start_state(plant, sc))
    y = x @ plant.C.T + plant.y0
    return _window_stats(y, slice(hz.k_window, hz.k_end + 1))


class ClairvoyantResult(BoundReport):
    """The clairvoyant bound of one scenario; `optimum` is its HorizonOptimum."""


def _record_summary(record: ShipRecord, hz: Horizon) -> dict[str, float]:
    """The ship record over the window: rms and peak roll and pitch (deg), rms heave (m,
    reported: the linear model has no heave input)."""
    k = slice(hz.k_window, hz.k_end + 1)
    roll, pitch = np.degrees(record.drive[k, 0]), np.degrees(record.drive[k, 1])
    return {
        "roll_rms_deg": float(np.sqrt(np.mean(roll**2))),
        "roll_max_abs_deg": float(np.max(np.abs(roll))),
        "pitch_rms_deg": float(np.sqrt(np.mean(pitch**2))),
        "pitch_max_abs_deg": float(np.max(np.abs(pitch))),
        "heave_rms_m_left_out": float(np.sqrt(np.mean(record.heave[k] ** 2))),
    }


def _angle_entries(
    opt: HorizonOptimum,
    angles: Sequence[str],
    refs: Mapping[str, Mapping[str, dict[str, float]] | None],
    reference: str,
) -> dict[str, dict[str, float]]:
    """Per angle: the uncontrolled references (half p-p and rms, deg), the pretension-only
    and the bound amplitudes, the reductions, and the optimum's statistics on the run's grid."""
    from orchestrator.metrics import angle_stats_deg

    exu, lin = refs["exudyn"], refs["linear"]
    ref = exu if reference == "exudyn" else lin
    w = opt.window
    out = {}
    for a in angles:
        run = angle_stats_deg(opt.angles[a][w])
        pre = angle_stats_deg(opt.pretension_angles[a][w])
        bound = math.degrees(opt.grid_amplitude[a])
        amp, rms = ref[a]["amplitude"], ref[a]["rms"]
        out[a] = {
            "uncontrolled_exudyn_deg": exu[a]["amplitude"] if exu else math.nan,
            "uncontrolled_exudyn_rms_deg": exu[a]["rms"] if exu else math.nan,
            "uncontrolled_linear_deg": lin[a]["amplitude"],
            "uncontrolled_linear_rms_deg": lin[a]["rms"],
            "pretension_deg": pre["amplitude"],
            "pretension_rms_deg": pre["rms"],
            "pretension_reduction": 1.0 - pre["amplitude"] / amp,
            "bound_deg": bound,
            "reduction": 1.0 - bound / amp,
            "reduction_linear": 1.0 - bound / lin[a]["amplitude"],
            "run_grid_deg": run["amplitude"],
            "run_grid_reduction": 1.0 - run["amplitude"] / amp,
            "rms_deg": run["rms"],
            "rms_reduction": 1.0 - run["rms"] / rms,
            "mean_deg": run["mean"],
            "max_abs_deg": run["max_abs"],
        }
    return out


def _check(opt: HorizonOptimum, plant: HorizonPlant, h: float) -> dict[str, float]:
    """The optimum on the run's grid against the LP: tensions against the bands (N), the
    largest tension change per run step against the winch's rate limit (N)."""
    ten = opt.tension
    return {
        "band_violation_N": band_violation(ten, plant.F_s - plant.delta, plant.F_s + plant.delta),
        "tension_step_max_N": float(np.max(np.abs(np.diff(ten, axis=1)))),
        "tension_step_limit_N": math.inf if plant.rate_limit is None else plant.rate_limit * h,
    }


@dataclass
class _Case:
    """A scenario made ready for the LP: its horizon, ship record, plant and references."""

    sc: Any
    hz: Horizon
    record: ShipRecord
    record_s: float
    plant: Any  # exudyn_model.linear.LinearPlant
    lp_plant: HorizonPlant
    angles: tuple[str, ...]
    refs: dict[str, Any]  # "exudyn" (None for the linear reference), "linear": window stats


def _case(
    scenario: Any,
    overrides: Mapping[str, Any],
    reference: str,
    settings: HorizonSettings,
    fmu_dir: Any,
) -> _Case:
    """The scenario with its what-ifs (bound.load_for_bound: either sea), its horizon, the
    ship record, the plant's bands and linearisation, the uncontrolled references."""
    from exudyn_model.linear import linearize
    from orchestrator.system import plant_params

    check_reference(reference)
    sc, bands, band_scale = load_for_bound(scenario, overrides, fmu_dir)
    hz = make_horizon(sc, settings)
    t0 = time.perf_counter()
    record = ship_record(sc)
    record_s = time.perf_counter() - t0
    p = plant_params(sc)
    F_s, delta = scenario_bands(p, sc, bands, band_scale)
    plant = linearize(p, F_s, delta)
    lp_plant = HorizonPlant(
        plant.A, plant.B, plant.E, plant.C, plant.y0, plant.u0, F_s, delta,
        p.winch.time_constant, p.winch.rate_limit,
    )  # fmt: skip
    refs = {
        "linear": linear_uncontrolled_stats(p, sc, record, hz),
        "exudyn": exudyn_uncontrolled_stats(sc) if reference == "exudyn" else None,
    }
    return _Case(sc, hz, record, record_s, plant, lp_plant, case_angles(sc.payload), refs)


def _summary(
    case: _Case,
    opt: HorizonOptimum,
    overrides: Mapping[str, Any],
    reference: str,
    settings: HorizonSettings,
) -> dict[str, Any]:
    """What bound.json holds."""
    sc, hz, lp_plant = case.sc, case.hz, case.lp_plant
    per_angle = _angle_entries(opt, case.angles, case.refs, reference)
    averages = average(per_angle, AVERAGED)
    return {
        "kind": "clairvoyant",
        "scenario": sc.name,
        "scenario_file": str(sc.path),
        "overrides": dict(overrides),
        "reference": reference,
        "ship": dict(sc.ship),
        "sea": sc.sea,
        "record": {**_record_summary(case.record, hz), "record_s": case.record_s},
        "horizon": {
            "start": settings.start,
            "t_start_s": hz.k_start * hz.h,
            "warmup_s": hz.warmup_s,
            "window_s": (hz.k_end - hz.k_window) * hz.h,
            "stop_s": hz.k_end * hz.h,
        },
        "angles": per_angle,
        "average": averages,
        "taglines": tagline_summary(
            opt.command[:, opt.window], opt.tension[:, opt.window], lp_plant.F_s, lp_plant.delta
        ),
        "offset_constraint": offset_summary(
            settings.max_offset_deg, per_angle["theta1"]["mean_deg"], per_angle["psi1"]["mean_deg"]
        ),
        "lp": {
            "status": opt.status,
            "objective": opt.objective,
            **opt.sizes,
            "reduction_error": averages["reduction"] - averages["run_grid_reduction"],
            **_check(opt, lp_plant, hz.h),
        },
    }


def compute_clairvoyant(
    scenario: Any,
    overrides: Mapping[str, Any] | None = None,
    *,
    reference: str = "exudyn",
    settings: HorizonSettings = DEFAULT_HORIZON_SETTINGS,
    fmu_dir: Any = "build/fmus",
) -> ClairvoyantResult:
    """The clairvoyant bound for a Scenario (or a scenario file) with what-ifs `overrides`
    (bound.apply_overrides), an irregular or a regular sea. reference: "exudyn" (the
    tables' uncontrolled run: taglines detached, the same ship record, default) or "linear"
    (the linear model's, taglines slack): the denominator of the reductions; both are
    reported.

    Phases: the case (scenario, horizon, record, plant, references); the LP; the summary."""
    overrides = dict(overrides or {})
    case = _case(scenario, overrides, reference, settings, fmu_dir)
    ref_deg = case.refs[reference]
    opt = solve_horizon(
        case.lp_plant,
        case.record,
        case.hz,
        case.angles,
        {a: math.radians(ref_deg[a]["amplitude"]) for a in case.angles},
        start_state(case.plant, case.sc),
        settings,
    )
    summary = _summary(case, opt, overrides, reference, settings)
    return ClairvoyantResult(case.sc.name, overrides, reference, summary, opt)
