"""Operability studies on Dask: `mtaps operability SPEC.toml --out DIR`.

A spec file names a base scenario and a grid of sea states (Hs x Tp, optionally x heading),
the seeds of each sea state, the controllers to compare and the criteria a cell must meet.
Every (controller, Hs, Tp, heading, seed) is one run: the base scenario with the sea state's
[ship] fields, the controller's [controller] table, [time].stop = duration_s and
[evaluation].window_s set (sweep.apply_point), run on a Dask cluster by the sweep's engine
(sweep.run_point, sweep.map_on_dask). On the worker each run's timeseries is reduced to its
statistics (metrics.json's swing metrics, MPM of every angle, tension extremes, slack,
band-edge and outside-band fractions: operability/stats.py) and deleted; the client writes each
run's record as it arrives, DIR/runs/<key>.json, keyed by a hash of the run's scenario and
statistics settings, so an interrupted study resumes where it stopped (a finished run is
not run again; a failed one is). Each record also names the other inputs that decide its
result (run_inputs: the sha256 of every FMU the run loads, the content of the files its
scenario names, a digest of the simulation code and library versions): a finished record
whose inputs are not today's (FMUs rebuilt, code changed) is run again, and the study says
how many and why. The cells' statistics across seeds (mean, P90, max, ...) meet the
criteria; the tables and one operability diagram per controller are written to DIR.

Before anything runs, `check_runs` parses a run of every grid value, every controller and
the largest seed as the worker will (scenario/reader.py), so a value the base scenario or an
FMU refuses is one problem at load naming the spec's key (exit 2), not a failed run per cell.
The LocalCluster's scratch space is a temporary folder of the study's, removed after it.

The spec file's format: orchestrator/operability/spec.py.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import itertools
import json
import math
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.files import FileRefusedError, read_regular_file
from orchestrator.operability.plots import find_cell, heading_of
from orchestrator.operability.spec import (
    PARAM_COLUMNS,
    REGULAR_SHIP_KEYS,
    SPECTRA,
    TAGLINE_METRICS,
    OperabilityError,
    Run,
    Settings,
    Spec,
    load_spec,
)
from orchestrator.scenario.reader import MAX_PARAMS_FILE_BYTES, ScenarioError, parse_scenario
from orchestrator.signals import ANGLES
from orchestrator.sweep import apply_point
from orchestrator.system import CONTROLLER_FMUS, SHIP_FMU

# ---- the runs --------------------------------------------------------------------------------


def plan(spec: Spec) -> list[Run]:
    """Every run of the study: controllers x headings x Hs x Tp x seeds."""
    return [
        Run(c, hs, tp, h, s)
        for c, h, hs, tp, s in itertools.product(
            spec.controllers, spec.heading_deg, spec.hs_m, spec.tp_s, spec.seeds
        )
    ]


def regular_phases_deg(seed: int) -> tuple[float, float]:
    """The regular stand-in's roll and pitch phases for a seed (numpy's PCG64: the same on
    every machine)."""
    import numpy as np

    roll, pitch = np.random.default_rng(seed).uniform(0.0, 360.0, 2)
    return float(roll), float(pitch)


def scenario_for(spec: Spec, run: Run) -> dict:
    """The scenario table of one run: the base with the run's sea, controller, duration and
    evaluation window (sweep.apply_point)."""
    raw = copy.deepcopy(spec.base_raw)
    ship = raw.setdefault("ship", {})
    point: dict[str, Any] = {"time.stop": spec.duration_s, "evaluation.window_s": spec.window_s}
    if spec.sea in SPECTRA:
        for key in REGULAR_SHIP_KEYS:
            ship.pop(key, None)
        point.update({"ship.spectrum": spec.sea, "ship.hs_m": run.hs_m, "ship.tp_s": run.tp_s,
                      "ship.seed": run.seed})  # fmt: skip
        if run.heading_deg is not None:
            point["ship.heading_deg"] = run.heading_deg
        point.update({f"ship.{k}": v for k, v in spec.sea_fields.items()})
    else:
        f = spec.sea_fields
        roll_phase, pitch_phase = regular_phases_deg(run.seed)
        point.update(
            {
                "ship.roll_amplitude_deg": f["roll_deg_per_m"] * run.hs_m,
                "ship.roll_period": run.tp_s,
                "ship.roll_phase_deg": roll_phase,
                "ship.pitch_amplitude_deg": f["pitch_deg_per_m"] * run.hs_m,
                "ship.pitch_period": f["pitch_period_ratio"] * run.tp_s,
                "ship.pitch_phase_deg": pitch_phase,
            }
        )
    c = run.controller
    base_ctrl = raw.get("controller", {})
    if not isinstance(base_ctrl, dict) or base_ctrl.get("mode", "tension_law") != c.mode:
        raw["controller"] = {}  # the base's parameters belong to another controller
    point["controller.mode"] = c.mode
    if c.params_file is not None:
        point["controller.params_file"] = c.params_file
    point.update({f"controller.params.{k}": v for k, v in c.params.items()})
    raw = apply_point(raw, point)
    raw["name"] = run_name(spec, run)
    return raw


def run_name(spec: Spec, run: Run) -> str:
    """The run's scenario name (its results folder): a plain name for any values ('+' of an
    exponent dropped)."""
    heading = "" if run.heading_deg is None else f"-h{run.heading_deg:g}"
    name = f"{spec.name}-{run.controller.name}-hs{run.hs_m:g}-tp{run.tp_s:g}{heading}-s{run.seed}"
    return name.replace("+", "")[:100]


# ---- the runs checked before any runs --------------------------------------------------------

#: a run's scenario key -> the spec key that set it (the rest are the base scenario's)
SPEC_KEYS = (
    ("[time].stop", "duration_s"),
    ("[time]:", "duration_s"),
    ("[evaluation].window_s", "[evaluation].window_s"),
    ("[ship].hs_m", "[grid].hs_m"),
    ("[ship].tp_s", "[grid].tp_s"),
    ("[ship].heading_deg", "heading_deg"),
    ("[ship].seed", "[seeds]"),
    ("[ship].gamma", "[sea].gamma"),
    ("[ship].raos", "[sea].raos"),
    ("[ship].n_components", "[sea].n_components"),
    ("[ship].spectrum", "[sea].spectrum"),
    ("[ship].roll_amplitude_deg", "[sea].roll_deg_per_m"),
    ("[ship].pitch_amplitude_deg", "[sea].pitch_deg_per_m"),
    ("[ship].roll_period", "[grid].tp_s"),
    ("[ship].pitch_period", "[sea].pitch_period_ratio"),
    ("[controller", "controllers"),
    ("name", "name"),
)


def load_study(path: Path | str, fmu_dir: Path | str) -> Spec:
    """load_spec, then check_runs: every problem of the file and of its runs' scenarios."""
    spec = load_spec(path)
    check_runs(spec, fmu_dir)
    return spec


def check_runs(spec: Spec, fmu_dir: Path | str) -> None:
    """Parse a run of each grid value and each controller (the largest seed, the other axes
    at their first value) as the worker will; OperabilityError naming the spec's key of each
    problem found (the base scenario's own problems name the base)."""
    found: dict[str, str] = {}  # each problem once, in the first run that has it
    for run in representative_runs(spec):
        try:
            parse_scenario(scenario_for(spec, run), spec.base, fmu_dir)
        except ScenarioError as exc:
            for p in exc.problems:
                found.setdefault(p, _spec_problem(spec, run, p))
    if found:
        raise OperabilityError(spec.path, list(found.values()))


def representative_runs(spec: Spec) -> list[Run]:
    """One run per controller, Hs, Tp and heading (the others at their first value) with the
    largest seed: a value that breaks a run breaks one of these (the checks are per value:
    the sea state's, the controller's, the duration's)."""
    c0, hs0, tp0, h0 = spec.controllers[0], spec.hs_m[0], spec.tp_s[0], spec.heading_deg[0]
    seed = max(spec.seeds)
    runs = [Run(c, hs0, tp0, h0, seed) for c in spec.controllers]
    runs += [Run(c0, hs, tp0, h0, seed) for hs in spec.hs_m[1:]]
    runs += [Run(c0, hs0, tp, h0, seed) for tp in spec.tp_s[1:]]
    runs += [Run(c0, hs0, tp0, h, seed) for h in spec.heading_deg[1:]]
    return runs


def _spec_problem(spec: Spec, run: Run, problem: str) -> str:
    """A run's scenario problem as the spec's: named by the spec key that set the value."""
    label = ", ".join(f"{k} {v}" for k, v in run.params().items() if k != "mode")
    for prefix, key in SPEC_KEYS:
        if problem.startswith(prefix):
            if key == "controllers":
                n = spec.controllers.index(run.controller) + 1
                key = f"controllers #{n} ({run.controller.name})"
            elif key == "heading_deg":
                key = "[grid].heading_deg" if len(spec.heading_deg) > 1 else "heading_deg"
            return f"{key}: in the run ({label}): {problem}"
    return f"base: {spec.base}: {problem}"


def run_key(spec: Spec, run: Run, raw: dict | None = None) -> str:
    """A hash of what decides the run's record: its scenario (without the name), the content
    of its params_file and the statistics' settings; its record's name. The other inputs (the
    FMUs, the files the scenario names, the code) are run_inputs, kept in the record and
    compared on resume."""
    raw = dict(scenario_for(spec, run) if raw is None else raw)
    raw.pop("name", None)
    content = {
        "scenario": raw,
        "base_dir": str(spec.base.parent.resolve()),
        "params_file": _params_text(run.controller.params_file),
        "settings": asdict(spec.settings),
    }
    text = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _params_text(path: str | None) -> str | None:
    """The params_file's text for a run's key (None if unreadable: check_runs or the run
    says why)."""
    if not path:
        return None
    try:
        return read_regular_file(Path(path), MAX_PARAMS_FILE_BYTES).decode("utf-8", "replace")
    except FileRefusedError:
        return None


#: the packages whose code decides a run's result (the plant, the master, the scenario
#: reader, the metrics and these statistics): any change to their sources reruns a study
SIMULATION_PACKAGES = ("exudyn_model", "orchestrator")
#: the distributions whose versions decide it (with the Python version)
SIMULATION_LIBRARIES = ("mtaps", "exudyn", "numpy", "fmpy", "pandas")
#: a file a scenario names is read for its digest up to this size (larger: refused by the
#: reader, so the run fails and is rerun anyway); raos.csv's limit is 4 MiB
MAX_NAMED_FILE_BYTES = 8 * 2**20


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the simulation packages' sources (every .py file, by its path in the
    package) and of the Python and SIMULATION_LIBRARIES versions that run them."""
    import importlib
    import importlib.metadata
    import platform

    h = hashlib.sha256()
    for name in SIMULATION_PACKAGES:
        root = Path(importlib.import_module(name).__file__).parent
        for f in sorted(root.rglob("*.py")):
            h.update(f"{name}/{f.relative_to(root).as_posix()}\0".encode())
            h.update(hashlib.sha256(f.read_bytes()).digest())
    versions = {"python": platform.python_version()}
    for lib in SIMULATION_LIBRARIES:
        try:
            versions[lib] = importlib.metadata.version(lib)
        except importlib.metadata.PackageNotFoundError:
            versions[lib] = None
    h.update(json.dumps(versions, sort_keys=True).encode())
    return h.hexdigest()


def run_inputs(spec: Spec, raw: dict, fmu_dir: Path | str, cache: dict | None = None) -> dict:
    """What decides a run's result besides its key (run_key): the sha256 of each FMU it loads
    (the scenario's own [ship].fmu / [controller].fmu, else the built one in fmu_dir), of the
    files its scenario names (raos.csv; the params_file is in the key) and code_digest().
    With the scenario table these determine the scenario the reader resolves (its defaults
    are the FMUs' and the code's). An unreadable file gives None (the run says why).
    `cache`: path -> sha256, shared by the runs of one study."""
    cache = {} if cache is None else cache
    anchor = Path(spec.base).parent
    ship, ctrl = raw.get("ship", {}), raw.get("controller", {})
    mode = ctrl.get("mode", "tension_law") if isinstance(ctrl, dict) else None
    fmus = {
        "ship": _named(ship, "fmu", anchor) or Path(fmu_dir) / SHIP_FMU,
        "controller": _named(ctrl, "fmu", anchor)
        or Path(fmu_dir) / CONTROLLER_FMUS.get(mode, CONTROLLER_FMUS["tension_law"]),
    }
    raos = _named(ship, "raos", anchor)
    return {
        "fmus": {role: _file_sha256(path, cache) for role, path in fmus.items()},
        "files": {"raos": None if raos is None else _file_sha256(raos, cache)},
        "code": code_digest(),
    }


def _named(table: Any, key: str, anchor: Path) -> Path | None:
    """The file a scenario table names under `key`, relative to the scenario (None: none)."""
    name = table.get(key) if isinstance(table, dict) else None
    return anchor / name if isinstance(name, str) and name else None


def _file_sha256(path: Path, cache: dict) -> str | None:
    if path not in cache:
        try:
            cache[path] = hashlib.sha256(read_regular_file(path, MAX_NAMED_FILE_BYTES)).hexdigest()
        except FileRefusedError:
            cache[path] = None
    return cache[path]


def changed_inputs(recorded: Any, today: dict) -> list[str]:
    """Which of a record's inputs are not today's, as the study names them ([] if none)."""
    if not isinstance(recorded, dict):
        return ["no inputs recorded"]
    out = []
    fmus = recorded.get("fmus") if isinstance(recorded.get("fmus"), dict) else {}
    for role, sha in today["fmus"].items():
        if fmus.get(role) != sha:
            out.append(f"{role} FMU")
    if recorded.get("files") != today["files"]:
        out.append("scenario files")
    if recorded.get("code") != today["code"]:
        out.append("code")
    return out


def stale_line(stale: dict[str, int], rerun: int, finished: int) -> str:
    """The one line a study prints when finished records were made with other inputs (the
    reasons in alphabetical order: the records' order is their keys', which vary by path)."""
    why = ", ".join(f"{reason}: {stale[reason]}" for reason in sorted(stale))
    return (
        f"operability: {rerun} of {finished} finished runs run again: their records were made"
        f" with other inputs ({why})"
    )


def run_statistics(sc: Any, res: Any, settings: Settings, keep: bool = False) -> dict:
    """Worker side (sweep.run_point's `post`): the run's statistics from its timeseries."""
    import numpy as np
    import pandas as pd

    from orchestrator.metrics import inertial_angles, window_mask
    from orchestrator.operability import stats as st
    from orchestrator.signals import TAGLINES, tension_cmd, tension_meas
    from orchestrator.system import controller_params, plant_params

    frame = pd.read_csv(Path(res.out_dir) / "timeseries.csv")
    t = frame["time"].to_numpy()
    w = window_mask(t, sc.window_s)
    out: dict[str, float] = dict(flatten(res.metrics))
    col = {c: frame[c].to_numpy() for c in frame.columns}
    zero = np.zeros_like(t)
    p = plant_params(sc)
    roll, pitch = col.get("ship.roll", zero), col.get("ship.pitch", zero)
    inertial = {}
    for body in ("1", "2"):
        th, ps = col[f"crane.theta{body}"], col[f"crane.psi{body}"]
        if body == "1" or np.any(th != 0) or np.any(ps != 0):
            th, ps = inertial_angles(th, ps, roll, pitch, p.geometry.slew)
        inertial[f"theta{body}"], inertial[f"psi{body}"] = th, ps
    n_min = settings.mpm_min_crossings
    for a in ANGLES:
        x = col[f"crane.{a}"][w]
        out[f"mpm_deg.{a}"] = math.degrees(st.mpm(x, n_min))
        out[f"mpm_peaks_deg.{a}"] = math.degrees(st.mpm_peaks(x, n_min))
        out[f"mpm_inertial_deg.{a}"] = math.degrees(st.mpm(inertial[a][w], n_min))
        out[f"upcrossings.{a}"] = float(st.zero_upcrossings(x))
    if sc.taglines:
        cp = controller_params(p, sc.controller_params)
        fs = [cp[f"F_s_{j}"] for j in TAGLINES]
        delta = [cp[f"delta_{j}"] for j in TAGLINES]
        tension = np.stack([col[f"crane.{tension_meas(j)}"][w] for j in TAGLINES])
        command = np.stack([col[f"controller.{tension_cmd(j)}"][w] for j in TAGLINES])
        out["tension_min_N"] = float(tension.min())
        out["tension_max_N"] = float(tension.max())
        out["slack_fraction"] = st.slack_fraction(tension, fs, settings.slack_ratio)
        tol = settings.band_tolerance
        out["band_edge_fraction"] = st.band_edge_fraction(command, fs, delta, tol)
        out["outside_band_fraction"] = st.outside_band_fraction(tension, fs, delta, tol)
    else:
        out.update(dict.fromkeys(TAGLINE_METRICS, math.nan))
    if not keep:
        shutil.rmtree(res.out_dir, ignore_errors=True)
    return out


def flatten(metrics: dict | None, prefix: str = "") -> list[tuple[str, float]]:
    """The numeric leaves of metrics.json as (dotted name, value); list items 1-based."""
    out: list[tuple[str, float]] = []
    for k, v in (metrics or {}).items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += flatten(v, f"{name}.")
        elif isinstance(v, list):
            out += [(f"{name}.{i}", float(x)) for i, x in enumerate(v, 1)]
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append((name, float(v)))
    return out


@dataclass
class StudyResult:
    """What run_study did: every run's record, the cells, and what ran this time."""

    runs: list[dict[str, Any]]
    cells: list[dict[str, Any]]
    executed: int
    skipped: int
    files: dict[str, Path]
    #: finished records run again because their inputs were not today's: count per reason
    #: (a record with several changed inputs counts under each); `rerun_stale` records in all
    stale: dict[str, int] = field(default_factory=dict)
    rerun_stale: int = 0

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.runs if r["error"]]


@dataclass(frozen=True)
class StudyOptions:
    """How run_study runs: a LocalCluster of `workers` processes or an existing Dask
    `scheduler`, with a progress bar or not; `rerun` runs the finished runs again,
    `keep_timeseries` keeps each run's folder (OUT/work/); `runs` replaces plan(spec) (tests,
    benchmarks); `log` gets the line saying how many finished records are run again because
    their inputs changed, before they run."""

    workers: int = 2
    scheduler: str | None = None
    show_progress: bool = True
    rerun: bool = False
    keep_timeseries: bool = False
    runs: Sequence[Run] | None = None
    log: Callable[[str], None] | None = None


def run_study(
    spec: Spec, out_dir: Path | str, fmu_dir: Path | str, options: StudyOptions = StudyOptions()
) -> StudyResult:
    """Run every run of `spec` not yet finished in out_dir with today's inputs (all with
    `options.rerun`), then write the tables and the diagrams."""
    out = Path(out_dir)
    records_dir = out / "runs"
    records_dir.mkdir(parents=True, exist_ok=True)
    keyed = _keyed(spec, list(plan(spec) if options.runs is None else options.runs), fmu_dir)
    pending, stale, finished = [], {}, 0
    for item in keyed:
        record = None if options.rerun else _finished(records_dir / f"{item[2]}.json")
        changed = [] if record is None else changed_inputs(record.get("inputs"), item[3])
        finished += record is not None
        for reason in changed:
            stale[reason] = stale.get(reason, 0) + 1
        if record is None or changed:
            pending.append(item)
    rerun_stale = len(pending) - (len(keyed) - finished)
    if rerun_stale and options.log is not None:
        options.log(stale_line(stale, rerun_stale, finished))
    _execute(spec, pending, len(keyed), out, fmu_dir, options)
    rows = _rows(keyed, records_dir)
    cells = summarise(spec, rows)
    files = write_tables(spec, rows, cells, out)
    from orchestrator.operability.plots import plot_operability

    for c in spec.controllers:
        files[f"diagram_{c.name}"] = plot_operability(spec, cells, c.name, out)
    skipped = len(keyed) - len(pending)
    return StudyResult(rows, cells, len(pending), skipped, files, stale, rerun_stale)


def _keyed(spec: Spec, todo: list[Run], fmu_dir: Path | str) -> list[tuple[Run, dict, str, dict]]:
    """Each run with its scenario (TOML), its record's key and its other inputs."""
    keyed = []
    cache: dict = {}
    for run in todo:
        raw = scenario_for(spec, run)
        keyed.append((run, raw, run_key(spec, run, raw), run_inputs(spec, raw, fmu_dir, cache)))
    return keyed


def _execute(
    spec: Spec,
    pending: list[tuple[Run, dict, str, dict]],
    total: int,
    out: Path,
    fmu_dir: Path | str,
    options: StudyOptions,
) -> None:
    """Run the pending runs on Dask (the bar counts all `total`), each record written to
    OUT/runs/ as it arrives (a worker that died: its error); then OUT/work/ goes unless the
    timeseries are kept."""
    from tqdm import tqdm

    from orchestrator.sweep import map_on_dask, run_point

    records_dir, work = out / "runs", out / "work"
    post = functools.partial(run_statistics, settings=spec.settings, keep=options.keep_timeseries)
    args = [
        (i, raw, str(spec.base), str(Path(fmu_dir).resolve()), str((work / key).resolve()), post)
        for i, (_, raw, key, _) in enumerate(pending)
    ]
    bar = tqdm(total=total, initial=total - len(pending), desc=spec.name, unit="run",
               disable=not options.show_progress)  # fmt: skip

    def write(i: int, result: dict) -> None:
        run, _, key, inputs = pending[i]
        record = {"key": key, **run.params(), "error": result.get("error") or "", "inputs": inputs}
        record["metrics"] = result.get("extra") or {}
        _write_json(records_dir / f"{key}.json", record)

    def died(i: int, exc: BaseException) -> dict:
        return {"index": i, "error": f"worker: {type(exc).__name__}: {exc}"}

    if args:
        with _scratch_space():
            map_on_dask(run_point, args, options.workers, options.scheduler,
                        progress=lambda: bar.update(1), on_result=write,
                        on_error=died)  # fmt: skip
    bar.close()
    if not options.keep_timeseries:
        shutil.rmtree(work, ignore_errors=True)


@contextlib.contextmanager
def _scratch_space() -> Iterator[Path]:
    """Dask's `temporary-directory` (a LocalCluster's dask-scratch-space) in a temporary
    folder of ours, removed on the way out: Dask removes its workers' folders but leaves the
    dask-scratch-space folder itself in the system's temp folder."""
    import dask

    folder = tempfile.mkdtemp(prefix="mtaps-operability-")
    try:
        with dask.config.set({"temporary-directory": folder}):
            yield Path(folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _rows(keyed: list[tuple[Run, dict, str, dict]], records_dir: Path) -> list[dict[str, Any]]:
    """Every run's row: its parameters, its error ("" if none) and its statistics, read back
    from its record."""
    rows = []
    for run, _, key, _ in keyed:
        record = json.loads((records_dir / f"{key}.json").read_text())
        rows.append({"key": key, **run.params(), "error": record["error"], **record["metrics"]})
    return rows


def _finished(path: Path) -> dict | None:
    """The record at `path` if it is a finished run's (None: missing, unreadable, failed)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("error") == "" else None


def _write_json(path: Path, content: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(content, allow_nan=True, sort_keys=True))
    tmp.replace(path)


# ---- cells -----------------------------------------------------------------------------------


def summarise(spec: Spec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller and sea state: runs, failures, each criterion's value and verdict, and
    the cell's verdict ("pass", "fail"; a cell with a failed run or no completed run fails).
    A criterion on a tagline metric does not apply to a controller without taglines ("off")."""
    from orchestrator.operability.stats import cell_statistics

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        cell = (r["controller"], r["hs_m"], r["tp_s"], heading_of(r["heading_deg"]))
        groups.setdefault(cell, []).append(r)
    modes = {c.name: c.mode for c in spec.controllers}
    cells = []
    for (ctrl, hs, tp, heading), members in groups.items():
        ok = [r for r in members if not r["error"]]
        cell: dict[str, Any] = {
            "controller": ctrl,
            "mode": modes[ctrl],
            "hs_m": hs,
            "tp_s": tp,
            "heading_deg": math.nan if heading is None else heading,
            "runs": len(members),
            "failed_runs": len(members) - len(ok),
        }
        verdict = bool(ok) and len(ok) == len(members)
        reasons = [] if verdict else [f"{len(members) - len(ok)} of {len(members)} runs failed"]
        for n, c in enumerate(spec.criteria, 1):
            applies = not (c.metric in TAGLINE_METRICS and modes[ctrl] == "off")
            value = cell_statistics([r.get(c.metric, math.nan) for r in ok])[c.statistic]
            cell[f"criterion_{n}"] = value
            if not applies:
                cell[f"criterion_{n}_pass"] = "n/a"
                continue
            passed = c.passes(value)
            cell[f"criterion_{n}_pass"] = "pass" if passed else "fail"
            if not passed:
                verdict = False
                reasons.append(f"#{n} {c.label}: {value:.4g}")
        cell["verdict"] = "pass" if verdict else "fail"
        cell["reasons"] = "; ".join(reasons)
        cells.append(cell)
    return cells


def cell_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Long format: per cell and per-run metric the statistics across seeds."""
    from orchestrator.operability.stats import cell_statistics

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if not r["error"]:
            key = (r["controller"], r["hs_m"], r["tp_s"], heading_of(r["heading_deg"]))
            groups.setdefault(key, []).append(r)
    names = sorted({k for r in rows for k in r if k not in (*PARAM_COLUMNS, "key", "error")})
    out = []
    for (ctrl, hs, tp, heading), members in groups.items():
        for m in names:
            stats = cell_statistics([r.get(m, math.nan) for r in members])
            out.append({"controller": ctrl, "hs_m": hs, "tp_s": tp,
                        "heading_deg": math.nan if heading is None else heading,
                        "metric": m, **stats})  # fmt: skip
    return out


def table_format() -> str:
    """ "parquet" when pyarrow is installed, else "csv"."""
    import importlib.util

    return "parquet" if importlib.util.find_spec("pyarrow") is not None else "csv"


def write_tables(
    spec: Spec, rows: list[dict[str, Any]], cells: list[dict[str, Any]], out: Path
) -> dict[str, Path]:
    """runs.parquet (or runs.csv without pyarrow), summary.csv, cell_stats.csv, criteria.json."""
    import pandas as pd

    fmt = table_format()
    runs_path = out / f"runs.{fmt}"
    frame = pd.DataFrame(rows)
    if fmt == "parquet":
        frame.to_parquet(runs_path, index=False)
    else:
        frame.to_csv(runs_path, index=False)
    pd.DataFrame(cells).to_csv(out / "summary.csv", index=False)
    pd.DataFrame(cell_table(rows)).to_csv(out / "cell_stats.csv", index=False)
    legend = {
        "spec": str(spec.path),
        "criteria": {f"criterion_{n}": c.label for n, c in enumerate(spec.criteria, 1)},
        "settings": asdict(spec.settings),
        "sea": spec.sea,
        "duration_s": spec.duration_s,
        "window_s": spec.window_s,
    }
    (out / "criteria.json").write_text(json.dumps(legend, indent=2))
    return {
        "runs": runs_path,
        "summary": out / "summary.csv",
        "cell_stats": out / "cell_stats.csv",
        "criteria": out / "criteria.json",
    }


def format_grid(spec: Spec, cells: list[dict[str, Any]], controller: str) -> str:
    """The operability table as text: Hs rows x Tp columns, PASS/FAIL and criterion 1."""
    lines = []
    for heading in spec.heading_deg:
        title = controller if heading is None else f"{controller}, heading {heading:g} deg"
        lines.append(title)
        lines.append("Hs\\Tp " + "".join(f"{tp:>14g}" for tp in spec.tp_s))
        for hs in spec.hs_m:
            row = f"{hs:<6g}"
            for tp in spec.tp_s:
                c = find_cell(cells, controller, hs, tp, heading)
                if c is None:
                    row += f"{'-':>14}"
                    continue
                value = c.get("criterion_1", math.nan) if spec.criteria else math.nan
                text = c["verdict"].upper() + ("" if value != value else f" {value:.3g}")
                row += f"{text:>14}"
            lines.append(row)
    return "\n".join(lines)
