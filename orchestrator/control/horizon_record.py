"""The ship record the clairvoyant bound knows in advance: the scenario's ShipMotion FMU stepped
by the orchestrator's master at the run's step, what each crane ship input gets in `mtaps run`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.control.bound_scenario import BoundError

#: the crane inputs the linear model takes from the ship (exudyn_model.linear.D_NAMES' order)
SHIP_DRIVE = ("roll", "pitch", "roll_dot", "pitch_dot", "roll_ddot", "pitch_ddot")


@dataclass(frozen=True)
class ShipRecord:
    """What the crane's ship inputs get at every communication point of the run."""

    t: np.ndarray  # (K + 1,) s
    drive: np.ndarray  # (K + 1, 6) SHIP_DRIVE, SI
    heave: np.ndarray  # (K + 1,) m (the linear model has no heave input)


class _Columns:
    """Observer: the named signals at every communication point, preallocated."""

    def __init__(self, names: Sequence[str], n_rows: int) -> None:
        self.names = list(names)
        self.t = np.zeros(n_rows)
        self.data = np.zeros((n_rows, len(self.names)))
        self.rows = 0

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        self.t[self.rows] = t
        self.data[self.rows] = [signals[s] for s in self.names]
        self.rows += 1


def _ship_sources(sc: Any) -> dict[str, str | None]:
    """For each crane ship input (SHIP_DRIVE, heave): the ShipMotion output that feeds it in
    the scenario's wiring, or None (unconnected: the input stays 0)."""
    feeds = {c.target: c.source for c in sc.connections}
    out: dict[str, str | None] = {}
    for name in (*SHIP_DRIVE, "heave"):
        source = feeds.get(f"crane.{name}")
        if source is not None and not source.startswith("ship."):
            raise BoundError(
                f"{sc.path}: crane.{name} is fed from {source}: the clairvoyant bound takes the "
                "ship motion from the ship component only"
            )
        out[name] = source
    return out


def ship_record(sc: Any) -> ShipRecord:
    """The scenario's ShipMotion FMU stepped alone by the orchestrator's master at the run's
    step, with the run's parameters and the scenario's events on the ship: the record the
    crane gets in `mtaps run` (Jacobi: the values at each step's start; Gauss-Seidel, where
    the ship steps first: the values at its end)."""
    from orchestrator.fmu import FmuComponent
    from orchestrator.fmu_archive import FmuError
    from orchestrator.master import Master, SetupError

    sources = _ship_sources(sc)
    wanted = sorted({s for s in sources.values() if s is not None})
    shift = 1 if sc.algorithm == "gauss-seidel" else 0
    n = sc.n_steps + shift
    cols = _Columns(wanted, n + 1)
    events = [e for e in sc.events if e.target.startswith("ship.")]
    try:
        ship = FmuComponent(sc.ship_fmu, "ship")
        master = Master([ship], [], sc.step, events=events, observers=[cols])
        try:
            master.initialize({"ship": sc.ship})
            for _ in range(n):
                master.step()
        finally:
            master.terminate()
    except (FmuError, SetupError, RuntimeError) as exc:
        raise BoundError(f"{sc.path}: the ship record: {exc}") from None
    index = {s: i for i, s in enumerate(wanted)}

    def column(name: str) -> np.ndarray:
        """The record of one crane input: the crane's step from t_k sees the ship's values at
        t_k (Jacobi) or t_(k+1) (Gauss-Seidel); an unconnected input stays 0."""
        source = sources[name]
        if source is None:
            return np.zeros(sc.n_steps + 1)
        return cols.data[shift : shift + sc.n_steps + 1, index[source]].copy()

    drive = np.column_stack([column(name) for name in SHIP_DRIVE])
    if not np.all(np.isfinite(drive)):
        raise BoundError(f"{sc.path}: the ship record is not finite")
    return ShipRecord(cols.t[: sc.n_steps + 1].copy(), drive, column("heave"))
