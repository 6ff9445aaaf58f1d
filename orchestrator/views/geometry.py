"""What a 3D view of a run needs (`mtaps run --record-geometry`): the observer that records it,
the results file it writes and the reader `mtaps animate` uses.

DIR/geometry.csv holds one row per communication point, at the same times as timeseries.csv:
`time` (s), then exudyn_model.geometry's points and axes in the inertial frame (`<name>_x`,
`_y`, `_z`, m; unit vectors for the axes), the four tagline tensions `tension_1..4` (N) and the
swing angles `theta1, psi1, theta2, psi2` (rad, crane frame). manifest.json's "geometry"
entry says it was recorded (null otherwise) and carries what the drawing needs besides: the
tension band of each tagline as the controller was set up (F_s_j -+ delta_j, N), whether the
taglines are attached, the suspension, the payload and the ASPD's and the beam's sizes.

The points are read from the plant's Exudyn state after each step (the pose the solver used),
not recomputed from the ship's signals, so the jib, rope, taglines and beam drawn are the ones
simulated; reading changes nothing, the plant's results are the same to the last bit.
Numbers are printed with 10 significant digits (0.1 nm at 1 m): a picture's precision, a third
less text than timeseries.csv's round-trip 17.

A results folder is untrusted input to `load_geometry`: both files must be regular files
within their size limits, manifest.json's "geometry" entry must hold what the drawing reads
(each value of its type and range), and geometry.csv's times must be finite and increasing,
every value finite (the beam's points may be NaN: a run without a beam) and every coordinate
within MAX_COORDINATE_M of the origin. Anything else is one GeometryError line.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.files import FileRefusedError, open_regular, read_regular_file
from orchestrator.signals import ANGLES, TAGLINES, TENSIONS

GEOMETRY_FILE = "geometry.csv"
MANIFEST_FILE = "manifest.json"
#: how to record it (the one-line hint of every "no geometry" message)
HOW_TO_RECORD = "record it with `mtaps run SCENARIO --out DIR --record-geometry`"
#: the largest files read: geometry.csv is about 1 KB a row (a 200 s rig run at 10 ms is
#: 20 MB; one hour at 10 ms 360 MB); our manifests are under 2 KB
MAX_GEOMETRY_BYTES = 512 * 2**20
MAX_MANIFEST_BYTES = 2**20
#: no recorded point is farther from the origin along an axis (the full-scale jib reaches
#: about 40 m; a ship's heave is metres)
MAX_COORDINATE_M = 1.0e4
#: what manifest.json's "geometry" may say (exudyn_model.params.SUSPENSIONS and PAYLOADS)
SUSPENSIONS = ("hook", "aspd")
PAYLOADS = ("sbp", "regular", "none")
#: the ASPD's half width and the beam's length and radius the drawing accepts, m
MAX_SIZE_M = 100.0


class GeometryError(ValueError):
    """A results folder `mtaps animate` cannot draw (one line: which folder and why)."""


def columns() -> list[str]:
    """geometry.csv's header."""
    from exudyn_model.geometry import COLUMNS

    return ["time", *COLUMNS, *(f"tension_{j}" for j in TAGLINES), *ANGLES]


class GeometryRecorder:
    """Observer: the crane's geometry (exudyn_model.geometry) with the tensions and angles at
    every communication point, in a preallocated array. `crane` is the ExudynCrane component;
    its reader is made at the first observation (after set-up)."""

    def __init__(self, crane: Any, n_steps: int) -> None:
        self.crane = crane
        self.names = columns()
        self.data = np.full((n_steps + 1, len(self.names)), np.nan)
        self.rows = 0
        self._reader = None
        prefix = f"{crane.name}."
        self._signals = [prefix + t for t in TENSIONS] + [prefix + a for a in ANGLES]

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        if self._reader is None:
            from exudyn_model.geometry import GeometryReader

            self._reader = GeometryReader(self.crane)
        row = self.data[self.rows]
        row[0] = t
        values = self._reader.read()
        n = len(values)
        row[1 : n + 1] = values
        row[n + 1 :] = [signals[s] for s in self._signals]
        self.rows += 1

    def write_csv(self, path: Path) -> None:
        data = self.data[: self.rows].copy()
        data[:, 0] = np.round(data[:, 0], 9)
        np.savetxt(path, data, fmt="%.10g", delimiter=",", header=",".join(self.names), comments="")


def manifest_entry(
    params: Any, setup: Mapping[str, Mapping[str, float]], rows: int
) -> dict[str, Any]:
    """manifest.json's "geometry": the file, its rows and what the drawing needs besides
    (`params`: the plant's CraneParams; `setup`: the system's set-up values by component)."""
    ctrl = setup.get("controller", {})
    bands = []
    for j in TAGLINES:
        fs, dl = ctrl.get(f"F_s_{j}"), ctrl.get(f"delta_{j}")
        bands.append(None if fs is None or dl is None else [fs - dl, fs + dl])
    p = params
    return {
        "file": GEOMETRY_FILE,
        "rows": rows,
        "frame": "inertial x0y0z0, z up; m, N, rad",
        "taglines_attached": bool(setup.get("crane", {}).get("taglines", 1)),
        "tension_bands_N": bands,
        "suspension": p.suspension,
        "payload": p.payload.kind,
        "aspd_half_width_m": p.hook.platform_half_width if p.suspension == "aspd" else 0.0,
        "beam_length_m": p.payload.length if p.payload.kind == "sbp" else 0.0,
        "beam_radius_m": p.payload.radius if p.payload.kind == "sbp" else 0.0,
    }


@dataclass
class Geometry:
    """One results folder's recorded geometry: `time` (n,), `data[name]` (n,) by column,
    and the manifest's "geometry" entry (`meta`) and scenario name."""

    folder: Path
    name: str
    time: np.ndarray
    data: dict[str, np.ndarray]
    meta: dict[str, Any]

    def point(self, name: str) -> np.ndarray:
        """Point or axis `name` over time, (n, 3)."""
        return np.column_stack([self.data[f"{name}_{c}"] for c in "xyz"])


def load_geometry(folder: str | Path) -> Geometry:
    """Read DIR/geometry.csv and DIR/manifest.json; a GeometryError (one line) if the folder
    is missing, has no geometry, or either file is unreadable or not what it should be."""
    folder = Path(folder)
    if not folder.is_dir():
        raise GeometryError(f"{_shown(folder)}: no such results folder")
    path = folder / GEOMETRY_FILE
    manifest = _manifest(folder)
    meta = manifest.get("geometry")
    if not meta or not _exists(path):
        raise GeometryError(
            f"{_shown(folder)}: no geometry recorded ({GEOMETRY_FILE}); {HOW_TO_RECORD}"
        )
    _check_meta(meta, folder / MANIFEST_FILE)
    name = manifest.get("scenario_name", folder.name)
    if not isinstance(name, str) or not name.isprintable() or not 0 < len(name) <= 100:
        raise GeometryError(
            f"{_shown(folder / MANIFEST_FILE)}: scenario_name: must be a name of 1 to 100 "
            f"printable characters, got {_shown(repr(name))}"
        )
    header, table = _table(path)
    data = {column: table[:, i] for i, column in enumerate(header)}
    _check_values(path, header, data)
    return Geometry(folder=folder, name=name, time=data["time"], data=data, meta=meta)


def _shown(text: Any, limit: int = 200) -> str:
    """A path or repr as one bounded line."""
    text = str(text)
    if not text.isprintable():
        text = repr(text)
    return text if len(text) <= limit else text[:limit] + "..."


def _exists(path: Path) -> bool:
    return os.path.lexists(path)


def _refused(path: Path, exc: FileRefusedError) -> GeometryError:
    """The reader's refusal as this module's one line."""
    why = "not a regular file" if exc.reason == "not_regular" else str(exc)
    return GeometryError(f"{_shown(path)}: {why}")


def _open_regular(path: Path, limit: int) -> int:
    """A descriptor on the regular file `path` of at most `limit` bytes, opened without
    blocking (orchestrator.files.open_regular); GeometryError if not."""
    try:
        return open_regular(path, limit)
    except FileRefusedError as exc:
        raise _refused(path, exc) from None


def _manifest(folder: Path) -> dict[str, Any]:
    """manifest.json as a table ({} when there is none: then there is no geometry)."""
    path = folder / MANIFEST_FILE
    if not _exists(path):
        return {}
    try:
        data = read_regular_file(path, MAX_MANIFEST_BYTES)
    except FileRefusedError as exc:
        raise _refused(path, exc) from None
    try:
        manifest = json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise GeometryError(f"{_shown(path)}: not valid JSON: {_shown(exc)}") from None
    if not isinstance(manifest, dict):
        raise GeometryError(f"{_shown(path)}: not a JSON object")
    return manifest


def _number(value: Any, lo: float, hi: float) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
        and lo <= value <= hi
    )


def _check_meta(meta: Any, path: Path) -> None:
    """manifest.json's "geometry": each entry the drawing reads, of its type and range."""
    where = f"{_shown(path)}: geometry"
    if not isinstance(meta, dict):
        raise GeometryError(f"{where}: must be a JSON object, got {_shown(repr(meta))}")

    def refuse(key: str, what: str) -> None:
        raise GeometryError(f"{where}.{key}: must be {what}, got {_shown(repr(meta.get(key)))}")

    if not isinstance(meta.get("taglines_attached", True), bool):
        refuse("taglines_attached", "true or false")
    if meta.get("suspension") not in SUSPENSIONS:
        refuse("suspension", f"one of {', '.join(SUSPENSIONS)}")
    if meta.get("payload") not in PAYLOADS:
        refuse("payload", f"one of {', '.join(PAYLOADS)}")
    for key in ("aspd_half_width_m", "beam_length_m", "beam_radius_m"):
        if not _number(meta.get(key, 0.0), 0.0, MAX_SIZE_M):
            refuse(key, f"a number in [0, {MAX_SIZE_M:g}] m")
    bands = meta.get("tension_bands_N")
    ok = isinstance(bands, list) and len(bands) == len(TAGLINES)
    for band in bands if ok else ():
        ok = ok and (
            band is None
            or (
                isinstance(band, list)
                and len(band) == 2
                and all(_number(b, -1e12, 1e12) for b in band)
                and band[0] < band[1]
            )
        )
    if not ok:
        refuse("tension_bands_N", f"{len(TAGLINES)} bands [low, high] N (low < high) or null")


def _table(path: Path) -> tuple[list[str], np.ndarray]:
    """geometry.csv's header and numbers: this version's columns, each once, and a row or
    more of as many numbers."""
    fd = _open_regular(path, MAX_GEOMETRY_BYTES)
    try:
        with os.fdopen(fd, "r", encoding="utf-8", errors="strict") as f, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": said below, once
            header = f.readline(1 << 16).strip().split(",")
            table = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        why = _shown(" ".join(str(exc).split()))
        raise GeometryError(f"{_shown(path)}: unreadable: {why}") from None
    missing = [c for c in columns() if c not in header]
    if not missing and table.size == 0:
        raise GeometryError(f"{_shown(path)}: no rows; {HOW_TO_RECORD}")
    if missing or table.shape[1] != len(header):
        raise GeometryError(
            f"{_shown(path)}: not a geometry file of this version (missing "
            f"{', '.join(missing[:3])}); {HOW_TO_RECORD}"
        )
    twice = sorted({c for c in header if header.count(c) > 1})
    if twice:
        raise GeometryError(f"{_shown(path)}: column {_shown(twice[0])} appears twice")
    return header, table


def _check_values(path: Path, header: list[str], data: dict[str, np.ndarray]) -> None:
    """Times finite and increasing; every value finite, the beam's points finite or NaN
    (no beam); every coordinate within MAX_COORDINATE_M."""
    t = data["time"]
    if not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        bad = int(np.argmax(~np.isfinite(t))) if not np.isfinite(t).all() else None
        if bad is None:
            bad = int(np.argmax(np.diff(t) <= 0)) + 1
        raise GeometryError(
            f"{_shown(path)}: row {bad + 2}: time must be finite and increase row by row, "
            f"got {float(t[bad])!r}"
        )
    for name in header:
        x = data[name]
        allowed_nan = name.startswith(("beam_top_", "beam_bottom_"))
        bad_mask = np.isinf(x) if allowed_nan else ~np.isfinite(x)
        if name.endswith(("_x", "_y", "_z")):
            bad_mask |= np.abs(x) > MAX_COORDINATE_M
        if bad_mask.any():
            i = int(np.argmax(bad_mask))
            limit = f" within +-{MAX_COORDINATE_M:g} m" if name.endswith(("_x", "_y", "_z")) else ""
            raise GeometryError(
                f"{_shown(path)}: row {i + 2}: {_shown(name)}: must be a finite number{limit}, "
                f"got {float(x[i])!r}"
            )
