"""Registers `mtaps operability` (orchestrator/operability/study.py) with the `mtaps` parser."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_OK, UsageError

#: LocalCluster worker processes at most (each a Python with the plant: ~150 MB)
MAX_WORKERS = 256


def _cmd_operability(args: argparse.Namespace) -> int:
    from orchestrator.operability.spec import OperabilityError
    from orchestrator.operability.study import StudyOptions, format_grid, load_study, run_study

    if not 1 <= args.workers <= MAX_WORKERS:
        raise UsageError(f"--workers must be in [1, {MAX_WORKERS}], got {args.workers}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    try:
        spec = load_study(args.spec, args.fmus)
    except OperabilityError as exc:
        raise UsageError(f"invalid operability spec:\n  {exc}".replace("\n", "\n  ")) from None
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create it: {exc.strerror or exc}") from None
    options = StudyOptions(
        args.workers,
        args.scheduler,
        show_progress=sys.stderr.isatty(),
        rerun=args.rerun,
        keep_timeseries=args.keep_timeseries,
        log=lambda line: print(line, file=sys.stderr, flush=True),
    )
    result = run_study(spec, out, Path(args.fmus), options)
    for r in result.failed:
        params = ", ".join(f"{k}={r[k]}" for k in ("controller", "hs_m", "tp_s", "heading_deg",
                                                   "seed"))  # fmt: skip
        print(f"run {r['key']} ({params}) failed: {r['error']}", file=sys.stderr)
    for n, c in enumerate(spec.criteria, 1):
        print(f"criterion {n}: {c.label}")
    for c in spec.controllers:
        print(format_grid(spec, result.cells, c.name))
    passed = sum(c["verdict"] == "pass" for c in result.cells)
    print(
        f"{len(result.runs) - len(result.failed)} of {len(result.runs)} runs completed "
        f"({result.executed} run now, {result.skipped} finished before); {passed} of "
        f"{len(result.cells)} cells pass"
    )
    for name, path in result.files.items():
        print(f"{name}: {path.resolve()}")
    return EXIT_CHECK_FAILED if result.failed else EXIT_OK


DESCRIPTION = """\
Run every sea state of SPEC.toml's grid (Hs x Tp, optionally x heading) for each seed and
each controller listed: each run is the spec's base scenario with the sea state's [ship]
fields, the controller's [controller] table and the spec's duration, on a Dask cluster (a
LocalCluster of --workers processes, or --scheduler ADDR).

Per run (over the evaluation window): the swing metrics of metrics.json; the most probable
maximum of every angle, MPM = |mean| + sigma sqrt(2 ln N), N the zero up-crossings
(DNV-RP-H103 / DNV-RP-C205; mpm_deg.*, mpm_inertial_deg.*, mpm_peaks_deg.* from a Rayleigh
fit of the cycle peaks; NaN under mpm_min_crossings); tension_min_N / tension_max_N;
slack_fraction (time with any tagline <= slack_ratio x its pretension); band_edge_fraction
(time with any command within band_tolerance x delta of F_s +- delta); outside_band_fraction.
Per cell the statistics across seeds (mean, p90, max, min, std, gumbel_mode) meet the
criteria; a cell with a failed run fails; tagline criteria do not apply to "off".

Writes to DIR: runs.parquet (runs.csv without pyarrow: one row per run), summary.csv (per
cell and controller: each criterion's value and verdict), cell_stats.csv (every metric's
statistics per cell), criteria.json, operability_<controller>.png (Hs rows x Tp columns,
green pass / red fail, criterion 1's value in each cell), and runs/<key>.json, one per run
as it arrives: the same command again skips the finished runs (resume after an
interruption, or new criteria on old runs); failed runs are run again. A record names the
inputs its run was made with: the sha256 of each FMU it loaded, of the raos.csv its
scenario names and of the simulation code (exudyn_model, orchestrator) with the Python,
mtaps, Exudyn, NumPy, FMPy and pandas versions. A finished run whose inputs are not
today's (rebuilt FMUs, changed code) is run again, and one line says how many and why.

Exit 0 when every run completed (whatever the verdicts), 1 when a run failed (each is
reported with its parameters; the others complete), 2 for a bad spec (every problem at once,
with the file and the key: the spec's own, and those of a run of each grid value and each
controller parsed against the base scenario before anything runs; limits: 100 values per
axis, none twice, 1000 seeds, 20 controllers, 50 000 runs) or an --out it cannot create.

Spec file (scenarios/operability/*.toml):
  name = "rig_operability"
  base = "../paper/table5_condition_1_with.toml"   # relative to the spec
  duration_s = 300.0
  controllers = ["off", "tension_law",
                 {mode = "positioning", params_file = "../designs/x/controller_params.toml"}]
  [evaluation]
  window_s = 240.0            # the last 240 s are judged (default: the whole run)
  [grid]
  hs_m = [1.0, 2.0, 3.0]
  tp_s = [6.0, 8.0, 10.0]
  heading_deg = [90.0, 180.0] # optional (or one value as [sea].heading_deg)
  [seeds]
  count = 3                   # seeds 1..3 (first = 1), or list = [11, 12]
  [sea]
  spectrum = "jonswap"        # or "pierson_moskowitz"; gamma, raos, n_components
  # spectrum = "regular" is the stand-in: roll_deg_per_m, pitch_deg_per_m, pitch_period_ratio
  [[criteria]]
  metric = "mpm_inertial_deg.theta2"
  statistic = "mean"
  max = 3.0
  [statistics]                # optional
  slack_ratio = 0.1
  band_tolerance = 0.01
  mpm_min_crossings = 10
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "operability",
        help="an operability study: Hs x Tp (x heading) x seeds x controllers on Dask, "
        "pass/fail per cell",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=DESCRIPTION,
    )
    p.add_argument("spec", help="operability spec TOML, e.g. scenarios/operability/rig.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="where the results go")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="LocalCluster worker processes (ignored with --scheduler; default 2)",
    )
    p.add_argument(
        "--scheduler", metavar="ADDR", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786"
    )
    p.add_argument("--rerun", action="store_true", help="run every run again, finished or not")
    p.add_argument(
        "--keep-timeseries",
        action="store_true",
        help="keep each run's timeseries.csv under DIR/work (default: deleted after its "
        "statistics are taken; 20 min at 10 ms is about 100 MB per run)",
    )
    p.add_argument(
        "--fmus", default="build/fmus", metavar="DIR", help="the built FMUs (default build/fmus)"
    )
    p.set_defaults(func=_cmd_operability, extra="sim")
