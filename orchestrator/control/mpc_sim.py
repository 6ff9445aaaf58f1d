"""MtapsMpc.fmu (the compiled C, through FMPy) in closed loop with the discrete linear plant.

The design's check on the linear model: there is no QP solver in Python, so the MPC is judged
as it runs, the FMU's own code in the loop. The plant is the linear model linearised at the
design's u0 and sampled at its step (zero-order hold), driven by the regular sea at mid-step;
it starts as `mtaps run` does: vertical, at rest in the crane frame, the winches at F_s. The
FMU sees what a run's controller sees: the plant's angles, rates and tensions and the ship's
roll, pitch and their rates; its command acts one step later (strictly proper FMU, Jacobi).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exudyn_model.linear import linearize
from exudyn_model.params import CraneParams
from orchestrator.control.design import sample, ship_signal
from orchestrator.control.mpc_model import IMU_Y, NU, PLANT_TO_Y, U_MPC, Y_MPC


@dataclass(frozen=True)
class LoopResult:
    """Per communication point: the angles (rad), the commands (N), qp_status, fault, and the
    measurement the FMU was given (its y, in its order; the last row is never given)."""

    t: np.ndarray
    angles: np.ndarray  # (K + 1, 4)
    commands: np.ndarray  # (K + 1, 4)
    qp_status: np.ndarray  # (K + 1,)
    fault: np.ndarray  # (K + 1,)
    measurements: np.ndarray  # (K + 1, NY)


#: the design's matrices: a design sets only their nonzero entries
_MATRICES = ("Ae", "Be", "H", "F", "G")


def whole_design(params: Mapping[str, float]) -> dict[str, float]:
    """`params` with every matrix entry it leaves out set to 0 (not to the FMU's deployed
    start values: a design file lists only the nonzero entries)."""
    from fmus.spec import packaged_spec

    spec = packaged_spec("mpc")
    zeros = {n: 0.0 for a in _MATRICES for n in spec.array(a).element_names()}
    return {**zeros, **params}


class FmuController:
    """One MtapsMpc (or any controller FMU with the y/u vectors) instance, by name."""

    def __init__(self, fmu: Path, params: Mapping[str, float], instance: str = "mpc") -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu))
        self.unzip = extract(str(fmu))
        vr = {v.name: v.valueReference for v in self.md.modelVariables}
        types = {v.name: v.type for v in self.md.modelVariables}
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance,
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        reals = [(vr[k], float(v)) for k, v in params.items() if types[k] == "Real"]
        ints = [(vr[k], int(v)) for k, v in params.items() if types[k] != "Real"]
        if reals:
            self.slave.setReal(*map(list, zip(*reals, strict=True)))
        if ints:
            self.slave.setInteger(*map(list, zip(*ints, strict=True)))
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.y_vr = [vr[n] for n in Y_MPC]
        self.u_vr = [vr[n] for n in U_MPC]
        self.status_vr = [vr[n] for n in ("qp_status", "fault") if n in vr]

    def commands(self) -> list[float]:
        return self.slave.getReal(self.u_vr)

    def status(self) -> list[int]:
        return self.slave.getInteger(self.status_vr) if self.status_vr else [1, 0]

    def step(self, t: float, h: float, y: np.ndarray) -> None:
        self.slave.setReal(self.y_vr, [float(v) for v in y])
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def closed_loop(
    fmu: Path,
    params: Mapping[str, float],
    plant_params: CraneParams,
    ship: Mapping[str, float],
    stop: float = 120.0,
) -> LoopResult:
    """The FMU with `params` on the linear plant under the regular sea `ship` (see the module
    docstring), from t = 0 to `stop` at the design's sample time."""
    h = float(params["sample_time"])
    F_s = np.array([params[f"F_s_{j}"] for j in range(1, NU + 1)])
    delta = np.array([params[f"delta_{j}"] for j in range(1, NU + 1)])
    u0 = np.array([params[f"u0[{j}]"] for j in range(1, NU + 1)])
    sp = sample(linearize(plant_params, u0, delta), h)
    plant = sp.plant
    n = sp.phi.shape[0]
    nq = (n - 4) // 2
    x = np.zeros(n)
    x[:nq] = -plant.q0
    x[2 * nq :] = F_s - u0
    ship_at = ship_signal(ship)
    t = np.arange(round(stop / h) + 1) * h
    out = _Arrays(t.size)
    ctl = FmuController(fmu, whole_design(params))
    try:
        for k in range(t.size):
            u = np.asarray(ctl.commands())
            y_plant = plant.C @ x + plant.y0
            out.record(k, y_plant[:4], u, ctl.status())
            if k == t.size - 1:
                break
            y = np.zeros(len(Y_MPC))
            y[list(PLANT_TO_Y)] = y_plant
            y[list(IMU_Y)] = ship_at(t[k])[:4]
            out.measurements[k] = y
            ctl.step(t[k], h, y)
            x = sp.phi @ x + sp.gam_u @ (u - u0) + sp.gam_d @ ship_at(t[k] + 0.5 * h)
    finally:
        ctl.close()
    return LoopResult(
        t, out.angles, out.commands, out.status[:, 0], out.status[:, 1], out.measurements
    )


class _Arrays:
    def __init__(self, rows: int) -> None:
        self.angles = np.zeros((rows, 4))
        self.commands = np.zeros((rows, NU))
        self.status = np.zeros((rows, 2), dtype=int)
        self.measurements = np.zeros((rows, len(Y_MPC)))

    def record(self, k: int, angles: np.ndarray, u: np.ndarray, status: list[int]) -> None:
        self.angles[k], self.commands[k], self.status[k] = angles, u, status


def summary(res: LoopResult, window: float, bands: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """Per angle half p-p, mean (deg) over the last `window` s; commands' extremes and the
    shares of steps solved / at a band edge."""
    F_s, delta = bands
    w = res.t >= res.t[-1] - window - 1e-9
    yw = np.degrees(res.angles[w])
    uw = res.commands[w]
    edge = np.mean((uw <= F_s - delta + 1e-9) | (uw >= F_s + delta - 1e-9), axis=0)
    return {
        "amplitude_deg": (0.5 * (yw.max(0) - yw.min(0))).tolist(),
        "mean_deg": yw.mean(0).tolist(),
        "command_min_N": res.commands.min(0).tolist(),
        "command_max_N": res.commands.max(0).tolist(),
        "band_edge_fraction": edge.tolist(),
        "solved_fraction": float(np.mean(res.qp_status == 1)),
        "fault_steps": int(np.sum(res.fault != 0)),
    }
