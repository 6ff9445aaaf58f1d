"""The operability spec file (`mtaps operability SPEC.toml`): read and checked into a Spec,
every problem at once with the file and the key (OperabilityError; exit 2). The runs, the
study and the cells are orchestrator/operability/study.py's.

    name = "rig_operability"
    base = "../paper/table5_condition_1_with.toml"   # relative to the spec file
    duration_s = 600.0
    controllers = ["off", "tension_law",
                   {mode = "positioning", params_file = "../designs/x/controller_params.toml"}]
    [evaluation]
    window_s = 540.0            # the last 540 s of each run (default: the whole run)
    [grid]
    hs_m = [0.5, 1.0, 1.5]
    tp_s = [6.0, 8.0, 10.0]
    heading_deg = [90.0]        # optional: or one value as [sea].heading_deg
    [seeds]
    count = 5                   # seeds 1..5; or list = [11, 12, 13]
    [sea]
    spectrum = "jonswap"        # the irregular sea's [ship] fields: gamma, raos, n_components
    gamma = 3.3
    [[criteria]]
    metric = "mpm_inertial_deg.theta2"   # any per-run metric (RUN_METRICS)
    statistic = "mean"                   # across seeds: mean, p90, max, min, std, gumbel_mode
    max = 3.0
    [statistics]                         # optional: the definitions' settings
    slack_ratio = 0.1                    # slack: tension <= 0.1 x pretension
    band_tolerance = 0.01                # at a band edge: within 1 % of delta
    mpm_min_crossings = 10

Limits, checked at load (our specs, scenarios/operability/, are 3 KB with 3 values per axis,
3 seeds, 3 controllers: 81 runs): the file and the base scenario at most MAX_FILE_BYTES, at
most MAX_AXIS_VALUES values per grid axis (none twice), MAX_SEEDS seeds, MAX_CONTROLLERS
controllers and MAX_RUNS runs in all. The values each run gives its scenario (the [sea]
fields, Hs, Tp, heading, seed, duration, window, the controllers) are checked against the base
scenario by `orchestrator.operability.study.check_runs` before anything runs.

`[sea] spectrum = "regular"` is the regular-sea stand-in (for a ShipMotion without the
irregular mode): roll amplitude = roll_deg_per_m x Hs, roll period = Tp, pitch amplitude =
pitch_deg_per_m x Hs, pitch period = pitch_period_ratio x Tp, and the seed draws the roll
and pitch phases; the heading is recorded but does not change the motion.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.files import FileRefusedError, NotTomlError, read_toml_file
from orchestrator.operability.stats import MIN_CROSSINGS, STATISTICS
from orchestrator.problems import Fields, did_you_mean, is_finite, is_integer
from orchestrator.scenario.checks import METRICS, REGULAR_KEYS, name_problem
from orchestrator.signals import ANGLES
from orchestrator.system import MODES

SPECTRA = ("jonswap", "pierson_moskowitz")
REGULAR = "regular"
#: what [sea] may hold per kind of sea (beside spectrum)
SEA_KEYS = {
    "jonswap": {"gamma", "raos", "n_components", "heading_deg"},
    "pierson_moskowitz": {"raos", "n_components", "heading_deg"},
    REGULAR: {"roll_deg_per_m", "pitch_deg_per_m", "pitch_period_ratio"},
}
#: a base scenario's regular-sea [ship] fields, dropped when the run states a spectrum
REGULAR_SHIP_KEYS = REGULAR_KEYS
CONTROLLER_MODES = MODES
#: per-run statistics that need the taglines (NaN and not applicable without them)
TAGLINE_METRICS = (
    "tension_min_N",
    "tension_max_N",
    "slack_fraction",
    "band_edge_fraction",
    "outside_band_fraction",
)
#: every per-run metric a criterion can name
RUN_METRICS = sorted(
    {
        *METRICS,
        *(f"{k}.{a}" for k in ("mpm_deg", "mpm_peaks_deg", "mpm_inertial_deg") for a in ANGLES),
        *(f"upcrossings.{a}" for a in ANGLES),
        *TAGLINE_METRICS,
    }
)
TOP_KEYS = {
    "name",
    "description",
    "base",
    "duration_s",
    "evaluation",
    "grid",
    "seeds",
    "sea",
    "controllers",
    "criteria",
    "statistics",
}
PARAM_COLUMNS = ("controller", "mode", "hs_m", "tp_s", "heading_deg", "seed")

#: the largest spec file and base scenario read (ours: 3 KB and under 2 KB)
MAX_FILE_BYTES = 2**20
#: values per grid axis (hs_m, tp_s, heading_deg), seeds, controllers, and runs in all: a
#: study of 20 Hs x 20 Tp x 4 headings x 10 seeds x 3 controllers is 48 000 runs (days on a
#: cluster), set-up 0.3 ms a run; the 1e6-cell grids and 1e9 seeds a typo makes are refused
MAX_AXIS_VALUES = 100
MAX_SEEDS = 1000
MAX_CONTROLLERS = 20
MAX_RUNS = 50_000
#: problems listed (the rest counted) and the longest line shown
MAX_LISTED = 30
MAX_LINE = 500


class OperabilityError(ValueError):
    """An invalid spec file; `problems` lists every issue, each naming its key."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = Path(path)
        self.problems = _bounded(problems)
        super().__init__("\n".join(f"{path}: {p}" for p in self.problems))


def _bounded(problems: list[str]) -> list[str]:
    """At most MAX_LISTED problems, each one line of at most MAX_LINE characters."""
    out = []
    for p in problems[:MAX_LISTED]:
        line = " ".join(p.split())
        out.append(line if len(line) <= MAX_LINE else line[:MAX_LINE] + "...")
    if len(problems) > MAX_LISTED:
        out.append(f"... and {len(problems) - MAX_LISTED} more problems")
    return out


@dataclass(frozen=True)
class Controller:
    """One controller of the study: a scenario mode and, optionally, its own parameters."""

    name: str
    mode: str
    params_file: str | None = None  # absolute
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Criterion:
    metric: str
    statistic: str
    max: float | None = None
    min: float | None = None

    @property
    def label(self) -> str:
        bounds = [f">= {self.min:g}"] if self.min is not None else []
        bounds += [f"<= {self.max:g}"] if self.max is not None else []
        return f"{self.statistic}({self.metric}) {' and '.join(bounds)}"

    def passes(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)


@dataclass(frozen=True)
class Settings:
    """The per-run statistics' definitions (operability/stats.py)."""

    slack_ratio: float = 0.1
    band_tolerance: float = 0.01
    mpm_min_crossings: int = MIN_CROSSINGS


@dataclass(frozen=True)
class Spec:
    path: Path
    name: str
    base: Path
    base_raw: dict
    duration_s: float
    window_s: float
    hs_m: tuple[float, ...]
    tp_s: tuple[float, ...]
    heading_deg: tuple[float | None, ...]
    seeds: tuple[int, ...]
    controllers: tuple[Controller, ...]
    criteria: tuple[Criterion, ...]
    sea: str
    sea_fields: dict[str, Any]
    settings: Settings = Settings()
    description: str = ""


@dataclass(frozen=True)
class Run:
    """One run of the study: a controller in one realisation (seed) of one sea state."""

    controller: Controller
    hs_m: float
    tp_s: float
    heading_deg: float | None
    seed: int

    def params(self) -> dict[str, Any]:
        return {
            "controller": self.controller.name,
            "mode": self.controller.mode,
            "hs_m": self.hs_m,
            "tp_s": self.tp_s,
            "heading_deg": math.nan if self.heading_deg is None else self.heading_deg,
            "seed": self.seed,
        }

    def cell(self) -> tuple:
        return (self.controller.name, self.hs_m, self.tp_s, self.heading_deg)


# ---- the spec file ---------------------------------------------------------------------------


def load_spec(path: Path | str) -> Spec:
    """Read and check a spec file; raises OperabilityError listing every problem."""
    path = Path(path)
    raw = _read_toml(path)
    problems: list[str] = []
    root = Fields(raw, problems, allowed=TOP_KEYS)
    name = root.string("name", path.stem)
    _name_problem(name, "name" not in raw, problems)
    base, base_raw = _base(raw, path, problems)
    duration, window = _duration_and_window(root, problems)
    grid, hs, tp = _grid(root, problems)
    sea_table = root.table("sea", prefix="[sea].", required=True)
    sea = sea_table.choice("spectrum", [*SPECTRA, REGULAR], "jonswap")
    sea_table.keys({"spectrum", *SEA_KEYS.get(sea, set())})
    sea_fields = _sea_fields(sea, sea_table, path)
    headings = _headings(grid, sea_table, sea, sea_fields, problems)
    seeds = _seeds(root, problems)
    controllers = _controllers(raw.get("controllers"), path, problems)
    criteria = _criteria(raw.get("criteria"), problems)
    settings = _settings(root)
    _size_problem(len(hs) * len(tp) * len(headings) * len(seeds) * len(controllers), problems)
    if problems:
        raise OperabilityError(path, problems)
    return Spec(
        path=path,
        name=name,
        description=str(raw.get("description", "")),
        base=base,
        base_raw=base_raw,
        duration_s=float(duration),
        window_s=float(window),
        hs_m=hs,
        tp_s=tp,
        heading_deg=headings,
        seeds=seeds,
        controllers=controllers,
        criteria=criteria,
        sea=sea,
        sea_fields=sea_fields,
        settings=settings,
    )


def _read_toml(path: Path) -> dict:
    """The spec file's TOML (OperabilityError if it is missing, not a regular file of at
    most MAX_FILE_BYTES, or not TOML)."""
    try:
        return read_toml_file(path, MAX_FILE_BYTES)
    except FileRefusedError as exc:
        raise OperabilityError(path, [str(exc)]) from None
    except NotTomlError as exc:
        raise OperabilityError(path, [f"not valid TOML: {exc}"]) from None


def _base(raw: dict, path: Path, problems: list[str]) -> tuple[Path, dict]:
    """The base scenario's path (relative to the spec file) and its TOML ({} if unreadable)."""
    base_raw: dict = {}
    base = path.parent / str(raw.get("base", ""))
    if "base" not in raw or not isinstance(raw.get("base"), str) or not raw["base"]:
        problems.append("base: required (the scenario file every run starts from)")
        return base, base_raw
    try:
        base_raw = read_toml_file(base, MAX_FILE_BYTES)
    except FileRefusedError as exc:
        problems.append(
            f"base: scenario {base} not found" if exc.missing else f"base: {base}: {exc}"
        )
    except NotTomlError as exc:
        problems.append(f"base: {base} is not valid TOML: {exc}")
    return base, base_raw


def _name_problem(name: Any, from_stem: bool, problems: list[str]) -> None:
    """The study's name starts every run's name, its results folder: one plain name."""
    if isinstance(name, str):
        why = name_problem(name, from_stem)
        if why:
            problems.append(why.replace("a results folder", "the runs' results folders"))


def _file_problem(file: Path) -> str | None:
    """Why `file` (a params_file or raos.csv the spec names) is not a regular file, or None
    (its content is checked with the runs: study.check_runs)."""
    try:
        mode = os.stat(file).st_mode
    except OSError:
        return f"{file} not found"
    if stat.S_ISDIR(mode):
        return f"{file} is a folder, not a file"
    if not stat.S_ISREG(mode):
        return f"{file}: not a regular file (a FIFO, socket or device is not read)"
    return None


def _size_problem(runs: int, problems: list[str]) -> None:
    if runs > MAX_RUNS:
        problems.append(
            f"[grid] x [seeds] x controllers: {runs} runs, more than the {MAX_RUNS} a study "
            "may hold (split it into several specs)"
        )


def _axis(grid: Fields, key: str, problems: list[str]) -> tuple[float, ...]:
    """One grid axis: at most MAX_AXIS_VALUES values, none twice."""
    value = grid.get(key)
    if isinstance(value, list) and len(value) > MAX_AXIS_VALUES:
        problems.append(
            f"[grid].{key}: {len(value)} values, more than the {MAX_AXIS_VALUES} an axis may hold"
        )
        return ()
    values = grid.items(key, float)
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        problems.append(f"[grid].{key}: {twice[0]:g} is listed twice (each value once)")
    return values


def _duration_and_window(root: Fields, problems: list[str]) -> tuple[Any, Any]:
    """duration_s and [evaluation].window_s (default: the whole run), the window no longer
    than the run."""
    duration = root.number("duration_s", positive=True)
    ev = root.table("evaluation", prefix="[evaluation].", allowed={"window_s"})
    window = ev.number("window_s", duration or 0.0, positive=True)
    if duration and window and window > duration:
        problems.append(f"[evaluation].window_s: {window:g} s is longer than duration_s")
    return duration, window


def _grid(root: Fields, problems: list[str]) -> tuple[Fields, tuple, tuple]:
    """The [grid] table and its sea states: Hs (>= 0) and Tp (> 0)."""
    grid = root.table("grid", prefix="[grid].", allowed={"hs_m", "tp_s", "heading_deg"},
                      required=True)  # fmt: skip
    hs = _axis(grid, "hs_m", problems)
    tp = _axis(grid, "tp_s", problems)
    for key, values, ok in (("hs_m", hs, lambda v: v >= 0), ("tp_s", tp, lambda v: v > 0)):
        bad = [v for v in values if not ok(v)]
        if bad:
            bound = ">= 0" if key == "hs_m" else "> 0"
            problems.append(f"[grid].{key}: every value must be {bound}, got {bad[0]:g}")
    return grid, hs, tp


def _headings(
    grid: Fields, sea_table: Fields, sea: str, sea_fields: dict[str, Any], problems: list[str]
) -> tuple[float | None, ...]:
    """The headings: a list in [grid] or one value as [sea].heading_deg (taken out of
    `sea_fields`); required for an irregular sea."""
    headings: tuple[float | None, ...] = (None,)
    if "heading_deg" in grid:
        headings = _axis(grid, "heading_deg", problems)
        if "heading_deg" in sea_table:
            problems.append("[sea].heading_deg: also in [grid]: give it in one place")
    elif "heading_deg" in sea_fields:
        headings = (float(sea_fields.pop("heading_deg")),)
    elif sea in SPECTRA:
        problems.append(
            "[grid].heading_deg: required for an irregular sea (a list in [grid], or one "
            "value as [sea].heading_deg; DNV: 180 head seas, 90 beam seas)"
        )
    sea_fields.pop("heading_deg", None)
    return headings


def _settings(root: Fields) -> Settings:
    """[statistics]: the per-run statistics' settings."""
    st = root.table("statistics", prefix="[statistics].",
                    allowed={"slack_ratio", "band_tolerance", "mpm_min_crossings"})  # fmt: skip
    return Settings(
        slack_ratio=st.number("slack_ratio", 0.1, minimum=0.0),
        band_tolerance=st.number("band_tolerance", 0.01, minimum=0.0),
        mpm_min_crossings=st.integer("mpm_min_crossings", MIN_CROSSINGS, minimum=2),
    )


def _sea_fields(sea: str, table: Fields, spec: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if sea == REGULAR:
        out["roll_deg_per_m"] = table.number("roll_deg_per_m", minimum=0.0)
        out["pitch_deg_per_m"] = table.number("pitch_deg_per_m", 0.0, minimum=0.0)
        out["pitch_period_ratio"] = table.number("pitch_period_ratio", 1.0, positive=True)
        return out
    if "gamma" in table:
        out["gamma"] = table.number("gamma", positive=True)
    if "n_components" in table:
        out["n_components"] = table.integer("n_components", 0, minimum=1)
    if "heading_deg" in table:
        out["heading_deg"] = table.number("heading_deg", 0.0)
    if "raos" in table:
        name = table.string("raos", "")
        file = spec.parent / name
        why = _file_problem(file) if name else None
        if why:
            table.add("raos", why)
        out["raos"] = str(file.resolve())
    return out


def _seeds(root: Fields, problems: list[str]) -> tuple[int, ...]:
    seeds = root.table("seeds", prefix="[seeds].", allowed={"count", "first", "list"},
                       required=True)  # fmt: skip
    if "list" in seeds and "count" in seeds:
        problems.append("[seeds]: give count (and first) or list, not both")
    if "list" in seeds:
        values = seeds.get("list")
        if isinstance(values, list) and len(values) > MAX_SEEDS:
            problems.append(f"[seeds].list: {len(values)} seeds, more than the {MAX_SEEDS} allowed")
            return ()
        if (
            not isinstance(values, list)
            or not values
            or not all(is_integer(v) and v >= 0 for v in values)
        ):
            problems.append("[seeds].list: must be a non-empty list of integers >= 0")
            return ()
        if len(set(values)) != len(values):
            problems.append("[seeds].list: a seed is listed twice")
        return tuple(values)
    count = seeds.integer("count", minimum=1)
    first = seeds.integer("first", 1, minimum=0)
    if count and count > MAX_SEEDS:
        problems.append(f"[seeds].count: {count} seeds, more than the {MAX_SEEDS} allowed")
        return ()
    return tuple(range(first, first + count)) if count else ()


def _controllers(items: Any, spec: Path, problems: list[str]) -> tuple[Controller, ...]:
    """`controllers`: a list of modes, or of tables {mode, name, params_file, params}."""
    if not isinstance(items, list) or not items:
        problems.append(
            "controllers: required, a non-empty list of modes (" + ", ".join(CONTROLLER_MODES)
            + ") or tables {mode, name, params_file, params}"
        )  # fmt: skip
        return ()
    if len(items) > MAX_CONTROLLERS:
        problems.append(
            f"controllers: {len(items)} controllers, more than the {MAX_CONTROLLERS} allowed"
        )
        return ()
    out: list[Controller] = []
    for n, item in enumerate(items):
        where = f"controllers #{n + 1}"
        table = {"mode": item} if isinstance(item, str) else item
        f = Fields(table, problems, f"{where}: ", name=where,
                   allowed={"mode", "name", "params_file", "params"})  # fmt: skip
        mode = f.choice("mode", CONTROLLER_MODES)
        if mode is None:
            continue
        name = f.string("name", mode)
        if name != mode and isinstance(name, str) and name_problem(name, False):
            f.add("name", f"{name!r} cannot be part of a results folder's name: use 1-100 "
                  "letters, digits, '.', '_' or '-', starting with a letter or digit")  # fmt: skip
        params_file = None
        if "params_file" in f:
            file = spec.parent / str(f.string("params_file", ""))
            why = _file_problem(file)
            if why:
                f.add("params_file", why)
            params_file = str(file.resolve())
        params = f.table("params", prefix=f"{where}: params.").data
        for k, v in params.items():
            if not is_finite(v):
                problems.append(f"{where}: params.{k}: must be a finite number, got {v!r}")
        out.append(Controller(name, mode, params_file, {k: float(v) for k, v in params.items()
                                                        if is_finite(v)}))  # fmt: skip
    names = [c.name for c in out]
    for dup in sorted({x for x in names if names.count(x) > 1}):
        problems.append(f"controllers: {dup!r} twice: give each a distinct name")
    return tuple(out)


def _criteria(items: Any, problems: list[str]) -> tuple[Criterion, ...]:
    if items is None:
        return ()
    if not isinstance(items, list):
        problems.append("criteria: must be an array of tables ([[criteria]])")
        return ()
    out = []
    for n, item in enumerate(items):
        where = f"[[criteria]] #{n + 1}"
        f = Fields(item, problems, f"{where}: ", name=where,
                   allowed={"metric", "statistic", "max", "min"})  # fmt: skip
        metric = f.string("metric")
        if metric is not None and metric not in RUN_METRICS:
            f.add(
                "metric", f"{metric!r} is not a per-run metric{did_you_mean(metric, RUN_METRICS)}"
            )
        statistic = f.choice("statistic", STATISTICS, "mean")
        lo = f.number("min", math.nan) if "min" in f else None
        hi = f.number("max", math.nan) if "max" in f else None
        if lo is None and hi is None:
            f.add(None, "needs max and/or min")
        elif lo is not None and hi is not None and lo > hi:
            f.add("min", f"{lo:g} is above max {hi:g}: the criterion could never pass")
        if metric is not None:
            out.append(Criterion(metric, statistic, hi, lo))
    return tuple(out)
