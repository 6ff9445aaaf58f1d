"""FmuComponent: an FMI 2.0 Co-Simulation FMU as a Component, over fmpy.

Two layers, as in FMPy: fmpy's FMU2Slave does the life cycle (instantiate, initialise,
terminate), while the hot path (set inputs, doStep, get outputs) calls the FMU's own
functions through cached ctypes pointers with preallocated arrays, about 3-6x cheaper per
step than FMU2Slave's methods (bench/fmu_step.py). An FMI status worse than fmi2Warning
becomes a StepError carrying the FMU's own log lines.
"""

from __future__ import annotations

import ctypes
import difflib
import math
import os
from collections import deque
from collections.abc import Mapping
from ctypes import byref
from pathlib import Path

from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from orchestrator.component import Port, StepError
from orchestrator.fmu_archive import FmuArchive, FmuError, one_line

FMI2_WARNING = 1
_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


def _no_such_parameter(name: str, fmu: FmuComponent) -> str:
    """One line naming the closest parameters (an FMU may have thousands: never list them all)."""
    close = difflib.get_close_matches(name, list(fmu.parameters), n=5, cutoff=0.5)
    hint = f"did you mean {', '.join(close)}?" if close else "none is close"
    return f"no parameter {name!r} in {fmu.path.name} ({len(fmu.parameters)} parameters; {hint})"


class FmuComponent:
    """One FMU instance. Ports are the FMU's inputs and outputs (Real and Integer)."""

    def __init__(self, source: Path | str | FmuArchive, name: str) -> None:
        """`source`: an open FmuArchive (the caller closes it) or a path (this component
        opens its own archive, vetted and read once, and closes it in terminate())."""
        if isinstance(source, FmuArchive):
            self._arc, self._own_archive = source, False
        else:
            self._arc, self._own_archive = FmuArchive.open(source, name=name), True
        self.name = name
        self.path = self._arc.path
        self.md = self._arc.model_description
        if self.md.coSimulation is None:
            self._close_own_archive()
            raise FmuError(f"{name}: {self.path} has no Co-Simulation interface")
        self._vars = {v.name: v for v in self.md.modelVariables}
        self.inputs = {
            v.name: Port(v.name, v.unit or "", _start(v), v.description or "")
            for v in self.md.modelVariables
            if v.causality == "input"
        }
        self.outputs = {
            v.name: Port(v.name, v.unit or "", None, v.description or "")
            for v in self.md.modelVariables
            if v.causality == "output"
        }
        self.parameters = {
            v.name: _start(v) for v in self.md.modelVariables if v.causality == "parameter"
        }
        self.log: deque[str] = deque(maxlen=50)
        self._slave: FMU2Slave | None = None
        self._unzip: Path | None = None
        self._pending: dict[str, float] = {}  # inputs set before setup

    @property
    def archive(self) -> FmuArchive:
        """The vetted archive this component loads from (its sha256 is what runs)."""
        return self._arc

    # ---- Component protocol ----------------------------------------------------------

    def setup(self, t0: float, params: Mapping[str, float]) -> None:
        """Instantiate from a fresh private extraction, set `params`, initialise. Any
        failure is one FmuError line (name, file, cause, FMU log) and leaves nothing
        behind: the instance freed, the folder removed, an archive of our own closed."""
        if self._slave is not None or self._unzip is not None:
            self.terminate()  # set up again: the previous instance goes first
        unknown = [k for k in params if k not in self.parameters]
        if unknown:
            self._close_own_archive()
            raise FmuError(f"{self.name}: {_no_such_parameter(unknown[0], self)}")
        if self._own_archive and self._arc.closed:  # set up again after terminate()
            self._arc = self._arc.reopen()
        self.log.clear()
        stage = "extraction"
        try:
            self._unzip = self._arc.extract()
            library = self._arc.library_path(self._unzip)
            stage = "loading the library"
            self._slave = self._load_library(library)
            self._make_callbacks()
            stage = "fmi2Instantiate"
            self._slave.instantiate(callbacks=self._callbacks)
            stage = "fmi2SetupExperiment"
            self._slave.setupExperiment(startTime=t0)
            for key, value in params.items():
                stage = f"setting {key} = {value}"
                self._set_variable(key, value)
            stage = "initialisation"
            self._slave.enterInitializationMode()
            self._slave.exitInitializationMode()
            stage = "reading the initial outputs"
            self._bind_hot_path()
        except BaseException as exc:
            self._release()
            self._close_own_archive()
            if not isinstance(exc, Exception) or (
                isinstance(exc, FmuError) and stage == "extraction"
            ):
                raise  # Ctrl-C, or the archive's own one-line refusal
            raise self._setup_error(stage, exc) from exc

    def _load_library(self, library: Path) -> FMU2Slave:
        """FMPy's slave of the extracted FMU, its library loaded (the cwd kept)."""
        cwd = os.getcwd()
        try:
            return FMU2Slave(
                guid=self.md.guid,
                unzipDirectory=str(self._unzip),
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=self.name,
                libraryPath=str(library),
            )
        finally:
            os.chdir(cwd)  # fmpy leaves the library folder as cwd if loading fails

    def _make_callbacks(self) -> None:
        """The FMI callbacks the instance gets: our logger (through FMPy's proxy), the C
        allocator."""
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))

    def _setup_error(self, stage: str, exc: Exception) -> FmuError:
        """The one-line error of a failed setup: the stage, the cause, the FMU log."""
        cause = exc.cause if isinstance(exc, StepError) else exc
        return FmuError(
            one_line(
                f"{self.name}: initialisation failed at {stage}: {cause} "
                f"(FMU {self.path}); FMU log: {self._log_text()}",
                limit=1200,
            )
        )

    def set_inputs(self, values: Mapping[str, float]) -> None:
        if self._slave is None:  # before setup: remember, apply once the arrays exist
            for key, value in values.items():
                if key not in self.inputs:
                    raise KeyError(f"{self.name} has no input '{key}'")
                self._pending[key] = value
            return
        index = self._in_index
        for key, value in values.items():
            if key in index:
                kind, k = index[key]
                if kind == "r":
                    self._in_real[k] = value
                else:
                    self._in_int[k] = int(value)
            else:
                raise KeyError(f"{self.name} has no input '{key}'")

    def do_step(self, t: float, h: float) -> None:
        if self._slave is None:
            raise StepError(self.name, t, "do_step before setup")
        c = self._c
        # status > fmi2Warning on any call is an error; checked once, named precisely below
        st = 0
        if self._n_in_real:
            st |= self._set_real(c, self._vr_in_real, self._n_in_real, self._in_real) > FMI2_WARNING
        if self._n_in_int:
            st |= self._set_int(c, self._vr_in_int, self._n_in_int, self._in_int) > FMI2_WARNING
        if st:
            raise StepError(self.name, t, f"setting inputs failed; FMU log: {self._log_text()}")
        self._check(self._do_step(c, t, h, 1), "fmi2DoStep", t)
        st = self._get_real(c, self._vr_out_real, self._n_out_real, self._out_real) > FMI2_WARNING
        if self._n_out_int:
            st |= self._get_int(c, self._vr_out_int, self._n_out_int, self._out_int) > FMI2_WARNING
        if st:
            raise StepError(self.name, t, f"reading outputs failed; FMU log: {self._log_text()}")

    def get_outputs(self) -> dict[str, float]:
        if self._slave is None:
            raise StepError(self.name, math.nan, "get_outputs before setup")
        out = dict(zip(self._out_real_names, self._out_real[: self._n_real], strict=True))
        if self._n_int:
            out.update(
                zip(self._out_int_names, map(float, self._out_int[: self._n_int]), strict=True)
            )
        return out

    def input_buffers(self) -> dict[str, tuple[object, int]]:
        """Each input's (ctypes array, index): the master copies values straight in."""
        if self._slave is None:
            raise StepError(self.name, math.nan, "input_buffers before setup")
        bufs = {
            name: (self._in_real, k) for name, (kind, k) in self._in_index.items() if kind == "r"
        }
        bufs.update(
            {name: (self._in_int, k) for name, (kind, k) in self._in_index.items() if kind == "i"}
        )
        return bufs

    def output_buffers(self) -> dict[str, tuple[object, int]]:
        """Each output's (ctypes array, index), valid after every do_step."""
        if self._slave is None:
            raise StepError(self.name, math.nan, "output_buffers before setup")
        bufs = {name: (self._out_real, k) for k, name in enumerate(self._out_real_names)}
        bufs.update({name: (self._out_int, k) for k, name in enumerate(self._out_int_names)})
        return bufs

    def terminate(self) -> None:
        """End the instance (safe after a failed or no setup, and twice); the extraction
        folder goes, and an archive this component opened itself is closed."""
        try:
            if self._slave is not None and getattr(self._slave, "component", None):
                self._slave.terminate()
        finally:
            try:
                self._release()
            finally:
                self._close_own_archive()

    # ---- events and parameters ----------------------------------------------------------

    def set_parameter(self, name: str, value: float) -> None:
        """Change a tunable parameter between steps (a scenario event)."""
        if name not in self.parameters:
            raise FmuError(f"{self.name}: no parameter {name!r}")
        if self._slave is None:
            raise StepError(self.name, math.nan, "set_parameter before setup")
        try:
            self._set_variable(name, value)
        except Exception as exc:
            raise FmuError(f"{self.name}: cannot set {name} = {value}: {self._log_text()}") from exc

    # ---- internals -----------------------------------------------------------------------

    def _release(self) -> None:
        """Free the instance and the library and remove the extraction folder (each step
        runs even if the one before raised)."""
        slave, self._slave = self._slave, None
        self._lib = None
        try:
            if slave is not None:
                if getattr(slave, "component", None):
                    slave.freeInstance()  # fmi2FreeInstance, then the library
                else:
                    slave.freeLibrary()
        finally:
            if self._unzip is not None:
                self._arc.remove(self._unzip)
                self._unzip = None

    def _close_own_archive(self) -> None:
        if self._own_archive:
            self._arc.close()

    def _logger(self, env, instance, status, category, message) -> None:  # noqa: ANN001
        text = (message or b"").decode(errors="replace")
        self.log.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {text}")

    def _log_text(self) -> str:
        return " | ".join(self.log) or "(no messages)"

    def _set_variable(self, name: str, value: float) -> None:
        var = self._vars[name]
        if var.type == "Integer":
            if float(value) != int(value):
                raise FmuError(f"{self.name}: {name} is an Integer, not {value}")
            self._slave.setInteger([var.valueReference], [int(value)])
        else:
            self._slave.setReal([var.valueReference], [float(value)])

    def _bind_hot_path(self) -> None:
        dll = self._slave.dll
        self._c = ctypes.c_void_p(self._slave.component)
        # Fresh function objects (fmpy's carry argtypes conversion we do not want here).
        lib = ctypes.CDLL(dll._name)
        self._lib = lib
        self._set_real, self._set_int = lib.fmi2SetReal, lib.fmi2SetInteger
        self._get_real, self._get_int = lib.fmi2GetReal, lib.fmi2GetInteger
        self._do_step = lib.fmi2DoStep
        self._do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        for f in (self._set_real, self._set_int, self._get_real, self._get_int, self._do_step):
            f.restype = ctypes.c_int
        ins = [v for v in self.md.modelVariables if v.causality == "input"]
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        in_r = [v for v in ins if v.type == "Real"]
        in_i = [v for v in ins if v.type == "Integer"]
        out_r = [v for v in outs if v.type == "Real"]
        out_i = [v for v in outs if v.type == "Integer"]
        self._vr_in_real = (ctypes.c_uint * max(1, len(in_r)))(*[v.valueReference for v in in_r])
        self._vr_in_int = (ctypes.c_uint * max(1, len(in_i)))(*[v.valueReference for v in in_i])
        self._vr_out_real = (ctypes.c_uint * max(1, len(out_r)))(*[v.valueReference for v in out_r])
        self._vr_out_int = (ctypes.c_uint * max(1, len(out_i)))(*[v.valueReference for v in out_i])
        self._in_real = (ctypes.c_double * max(1, len(in_r)))(*[_start(v) or 0.0 for v in in_r])
        self._in_int = (ctypes.c_int * max(1, len(in_i)))(*[int(_start(v) or 0) for v in in_i])
        self._out_real = (ctypes.c_double * max(1, len(out_r)))()
        self._out_int = (ctypes.c_int * max(1, len(out_i)))()
        self._n_in_real, self._n_in_int = ctypes.c_size_t(len(in_r)), ctypes.c_size_t(len(in_i))
        self._n_out_real, self._n_out_int = ctypes.c_size_t(len(out_r)), ctypes.c_size_t(len(out_i))
        self._in_index = {v.name: ("r", k) for k, v in enumerate(in_r)}
        self._in_index.update({v.name: ("i", k) for k, v in enumerate(in_i)})
        self._out_real_names = [v.name for v in out_r]
        self._out_int_names = [v.name for v in out_i]
        self._n_real, self._n_int = len(out_r), len(out_i)
        if not in_r:
            self._n_in_real = 0
        if not in_i:
            self._n_in_int = 0
        if not out_i:
            self._n_out_int = 0
        self.set_inputs(self._pending)
        self._pending = {}
        # Outputs at t0, so the master can propagate initial values before the first step.
        self._check(
            self._get_real(self._c, self._vr_out_real, self._n_out_real, self._out_real),
            "fmi2GetReal",
            math.nan,
        )
        if out_i:
            self._check(
                self._get_int(self._c, self._vr_out_int, self._n_out_int, self._out_int),
                "fmi2GetInteger",
                math.nan,
            )

    def _check(self, status: int, call: str, t: float) -> None:
        if status > FMI2_WARNING:
            raise StepError(
                self.name,
                t,
                f"{call} returned {_STATUS[status] if status < 6 else status}; "
                f"FMU log: {self._log_text()}",
            )


def _start(var) -> float | None:  # noqa: ANN001 (fmpy ScalarVariable)
    if var.start is None:
        return None
    return float(var.start)


def check_instantiates(
    source: Path | str | FmuArchive, name: str, params: Mapping[str, float] | None = None
) -> None:
    """Set the FMU up once at t = 0 and free it again: FmuError (one line) if it cannot be
    (a GUID that does not match its binary, a library that does not load, parameters it
    refuses). For commands that should refuse such an FMU up front, as an input error,
    rather than run minutes of checks that all fail the same way."""
    comp = FmuComponent(source, name)
    try:
        comp.setup(0.0, dict(params or {}))
    finally:
        comp.terminate()
