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
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.signals import ANGLES, TAGLINES, TENSIONS

GEOMETRY_FILE = "geometry.csv"
#: how to record it (the one-line hint of every "no geometry" message)
HOW_TO_RECORD = "record it with `mtaps run SCENARIO --out DIR --record-geometry`"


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
    is missing, has no geometry or the file is unreadable."""
    folder = Path(folder)
    if not folder.is_dir():
        raise GeometryError(f"{folder}: no such results folder")
    path = folder / GEOMETRY_FILE
    manifest_path = folder / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError):
        manifest = {}
    meta = manifest.get("geometry")
    if not path.is_file() or not meta:
        raise GeometryError(f"{folder}: no geometry recorded ({GEOMETRY_FILE}); {HOW_TO_RECORD}")
    try:
        with path.open() as f:
            header = f.readline().strip().split(",")
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise GeometryError(f"{path}: unreadable: {' '.join(str(exc).split())}") from exc
    missing = [c for c in columns() if c not in header]
    if missing or table.shape[1] != len(header):
        raise GeometryError(
            f"{path}: not a geometry file of this version (missing {', '.join(missing[:3])}); "
            f"{HOW_TO_RECORD}"
        )
    if len(table) < 1:
        raise GeometryError(f"{path}: no rows; {HOW_TO_RECORD}")
    data = {name: table[:, i] for i, name in enumerate(header)}
    name = manifest.get("scenario_name") or folder.name
    return Geometry(folder=folder, name=name, time=data["time"], data=data, meta=meta)
