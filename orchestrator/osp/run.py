"""Run a folder written by `mtaps export-osp` in libcosim (through libcosimpy) and return
its time series in `mtaps run`'s timeseries.csv columns: time, then every output of every
instance as "instance.variable", sorted, one row per communication point k = 0..n.

This is how `mtaps run-osp` (orchestrator/osp/run_cli.py), the tests and bench/cosim_step.py
check the export against `mtaps run`; a user runs the same folder with cosim-cli or Vico.
ExportedRun loads the folder and steps it, so a failed run still gives the rows recorded so
far; run_exported is the whole run in one call.

It works around three faults of libcosimpy 0.0.6: its time_series_real_samples trims by
counting step numbers equal to 0 (so it always drops a sample, the initial one's count), its
default time-series observer keeps only 10 000 samples, and simulate_until reports success
for any status but -1. Here the observer is buffered for the whole run, the samples are read
through libcosimc's own cosim_observer_slave_get_real_samples with the count it returns, and
the run advances with execution.step, whose status is checked.
"""

from __future__ import annotations

from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from orchestrator.osp.export_osp import EVENTS_FILE, OSP_FILE
from orchestrator.osp.export_ssp import SSD_FILE
from orchestrator.osp.export_system import NS_PER_S

if TYPE_CHECKING:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

#: steps per libcosim call (the status is checked after each)
_CHUNK = 1000


class OspRunError(RuntimeError):
    """libcosim could not load or step the exported system (one line with its message)."""


class OspLoadError(OspRunError):
    """The folder is not a system libcosim can load (a bad or incomplete export): bad input."""


def read_times(folder: Path, ssp: bool = False) -> tuple[int, float]:
    """(step in ns, stop in s) of an exported folder's OspSystemStructure.xml (with `ssp`, its
    SystemStructure.ssd), read strictly (orchestrator/osp/system_file.py)."""
    from orchestrator.errors import UsageError
    from orchestrator.osp.folder import MAX_SYSTEM_FILE_BYTES
    from orchestrator.osp.system_file import read_system_file

    path = Path(folder) / (SSD_FILE if ssp else OSP_FILE)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SYSTEM_FILE_BYTES + 1)
        if len(data) > MAX_SYSTEM_FILE_BYTES:
            raise UsageError(f"{path}: more than {MAX_SYSTEM_FILE_BYTES} bytes")
        system = read_system_file(data, path, ssp)
    except OSError as exc:
        raise OspLoadError(f"{path}: {exc}") from None
    except UsageError as exc:
        raise OspLoadError(str(exc)) from None
    return system.step_ns, system.stop


class ExportedRun:
    """The exported system in `folder` loaded into libcosim, observed for `n_steps` steps
    (to `stop` s, default its EndTime): `advance` steps it, `frame` gives the rows recorded so
    far. Loading raises OspLoadError, a failed step OspRunError. `log_level` is libcosim's
    console log level (TRACE ... FATAL): "fatal" keeps the FMUs' error lines, which the
    OspRunError repeats, off the console."""

    def __init__(
        self,
        folder: Path | str,
        stop: float | None = None,
        ssp: bool = False,
        log_level: str = "warning",
    ) -> None:
        from libcosimpy._internal import get_last_error_message
        from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver

        folder = Path(folder)
        self.folder = folder
        self.step_ns, end = read_times(folder, ssp)
        self.n_steps = round((end if stop is None else min(stop, end)) * NS_PER_S / self.step_ns)
        self.steps_done = 0
        log_output_level(CosimLogLevel[log_level.upper()])
        try:
            if ssp:
                execution = CosimExecution.from_ssp_file(str(folder / SSD_FILE))
            else:
                execution = CosimExecution.from_osp_config_file(str(folder / OSP_FILE))
        except AssertionError:
            what = SSD_FILE if ssp else OSP_FILE
            raise OspLoadError(f"{folder / what}: libcosim: {get_last_error_message()}") from None
        self.execution = execution
        self.observer = CosimObserver.create_time_series(buffer_size=self.n_steps + 1)
        execution.add_observer(self.observer)
        #: name, slave, value reference, type of every observed output
        self.columns: list[tuple[str, int, int, CosimVariableType]] = []
        for info in execution.slave_infos():
            for var in execution.slave_variables(info.index):
                real = var.type in (CosimVariableType.REAL.value, CosimVariableType.INTEGER.value)
                if var.causality == CosimVariableCausality.OUTPUT.value and real:
                    kind = CosimVariableType(var.type)
                    if not self.observer.start_time_series(info.index, var.reference, kind):
                        raise OspLoadError(f"libcosim: cannot observe {var.name.decode()}")
                    name = f"{info.name.decode()}.{var.name.decode()}"
                    self.columns.append((name, info.index, var.reference, kind))
        self.columns.sort()
        if (folder / EVENTS_FILE).is_file():
            manager = CosimManipulator.create_scenario_manager()
            execution.add_manipulator(manager)
            if not execution.load_scenario(manager, str(folder / EVENTS_FILE)):
                raise OspLoadError(f"{folder / EVENTS_FILE}: libcosim: {get_last_error_message()}")

    @property
    def time_reached(self) -> float:
        """Simulated time after the steps done, s."""
        return self.steps_done * self.step_ns / NS_PER_S

    def advance(self, n: int | None = None) -> None:
        """Take `n` more steps (default: all that are left), in chunks whose status is checked.
        A failed step raises OspRunError; `steps_done` then counts the steps that completed."""
        from libcosimpy._internal import get_last_error_message

        target = self.n_steps if n is None else min(self.n_steps, self.steps_done + n)
        while self.steps_done < target:
            chunk = min(_CHUNK, target - self.steps_done)
            ok = self.execution.step(chunk)
            if not ok:
                message = get_last_error_message()
                self.steps_done = self._completed()
                raise OspRunError(
                    f"libcosim: the step after t = {self.time_reached:.6g} s failed: {message}"
                )
            self.steps_done += chunk

    def _completed(self) -> int:
        """Steps completed according to libcosim's clock (after a failed chunk)."""
        now = int(self.execution.status().current_time)
        return max(0, min(self.steps_done + _CHUNK, now // self.step_ns))

    def frame(self) -> pd.DataFrame:
        """time and every output, sorted by name, at steps 0..steps_done (fewer rows if
        libcosim recorded fewer: a failure during initialisation leaves none)."""
        count = self.steps_done + 1
        series = {}
        for name, slave, ref, kind in self.columns:
            series[name] = _samples(self.observer, slave, ref, kind, count)
            count = min(count, len(series[name]))
        data = {"time": np.round(np.arange(count) * self.step_ns / NS_PER_S, 9)}
        data.update({name: values[:count] for name, values in series.items()})
        return pd.DataFrame(data)


def run_exported(folder: Path | str, stop: float | None = None, ssp: bool = False) -> pd.DataFrame:
    """Run the exported system in `folder` from 0 to `stop` s (default: its EndTime), loaded
    from OspSystemStructure.xml or, with `ssp`, from SystemStructure.ssd, with events.yml if
    present. Raises OspRunError (OspLoadError if it cannot be loaded) if libcosim fails."""
    run = ExportedRun(folder, stop, ssp)
    run.advance()
    out = run.frame()
    if len(out) != run.n_steps + 1:
        raise OspRunError(f"libcosim: observer returned {len(out)} of {run.n_steps + 1} samples")
    return out


def _samples(
    observer: CosimObserver, slave: int, ref: int, kind: CosimVariableType, count: int
) -> np.ndarray:
    """Steps 0..count-1 of one observed variable, through libcosimc directly (see the module
    docstring): as many as it holds, which must be steps 0, 1, ... without a gap."""
    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver as Observer

    real = kind == CosimVariableType.REAL
    c_type = c_double if real else c_int
    get = wrap_function(
        lib=libcosimc(),
        funcname=f"cosim_observer_slave_get_{'real' if real else 'integer'}_samples",
        argtypes=[
            POINTER(Observer),
            c_int,
            c_uint32,
            c_int64,
            c_size_t,
            c_type * count,
            c_int64 * count,
            c_int64 * count,
        ],
        restype=c_int64,
    )
    values, steps, times = (c_type * count)(), (c_int64 * count)(), (c_int64 * count)()
    got = max(0, get(observer.ptr(), slave, ref, 0, count, values, steps, times))
    step_numbers = np.frombuffer(steps, dtype=np.int64)[:got]
    if not np.array_equal(step_numbers, np.arange(got)):
        raise OspRunError(f"libcosim: observer of slave {slave} skipped steps")
    return np.array(values[:got], dtype=float)
