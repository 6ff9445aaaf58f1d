"""The uncontrolled reference both bounds divide by: the Exudyn run of the scenario's "without"
case (taglines detached, controller off: the run `mtaps tables` compares with), cached per
process; and the check of the reference's kind."""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
from pathlib import Path
from typing import Any

from orchestrator.control.bound_scenario import ANGLE_INDEX, BoundError

#: the uncontrolled references a bound can divide by
REFERENCES = ("exudyn", "linear")


def check_reference(reference: str) -> None:
    """The reference's kind, refused unless one of REFERENCES."""
    if reference not in REFERENCES:
        raise BoundError(f"reference must be 'exudyn' or 'linear', got {reference!r}")


_REFERENCE_CACHE: dict[str, dict[str, dict[str, float]]] = {}


def exudyn_uncontrolled_stats(sc: Any) -> dict[str, dict[str, float]]:
    """The window's statistics (metrics.json's angles_deg: amplitude = half p-p, mean,
    max_abs, rms; deg) of every angle in the Exudyn run of the scenario's "without" case:
    taglines detached, controller off, same plant, ship (an irregular sea: the same seed),
    [time] and window. Cached per process."""
    from orchestrator.run import run_scenario
    from orchestrator.system import CONTROLLER_FMUS

    key = json.dumps(
        [
            sc.plant_config,
            sc.payload,
            sc.suspension,
            sc.plant_overrides,
            sc.ship,
            sc.stop,
            sc.step,
            sc.window_s,
            sc.initial,
            sc.algorithm,
            str(sc.ship_fmu),
            [(c.source, c.target) for c in sc.connections],
        ],
        sort_keys=True,
        default=str,
    )
    if key not in _REFERENCE_CACHE:
        # The "without" case runs MtapsController off whatever the scenario's controller is
        # (a positioning scenario names MtapsPositioner.fmu, which has no `mode`).
        without = dataclasses.replace(
            sc,
            controller_mode="off",
            controller_fmu=sc.controller_fmu.with_name(CONTROLLER_FMUS["off"]),
            controller_params={},
            taglines=False,
            events=[],
            checks=[],
            sensors={},
        )
        with tempfile.TemporaryDirectory(prefix="mtaps-bound-") as tmp:
            res = run_scenario(without, Path(tmp), progress=False)
        if res.error is not None or res.metrics is None:
            raise BoundError(f"the uncontrolled Exudyn run failed: {res.error}")
        _REFERENCE_CACHE[key] = {a: dict(res.metrics["angles_deg"][a]) for a in ANGLE_INDEX}
    return {a: dict(v) for a, v in _REFERENCE_CACHE[key].items()}


def exudyn_uncontrolled(sc: Any) -> dict[str, float]:
    """Half peak-to-peak (rad) of every angle in the Exudyn run of the scenario's "without"
    case (exudyn_uncontrolled_stats)."""
    stats = exudyn_uncontrolled_stats(sc)
    return {a: math.radians(stats[a]["amplitude"]) for a in ANGLE_INDEX}
