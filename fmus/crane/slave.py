"""Crane.fmu's pythonfmu slave: ExudynCrane behind the FMI 2.0 co-simulation calls.

Bundled into the FMU under a private package (fmus/crane/build.py rewrites the imports), so it
runs the crane code it was built with whatever else the host has on sys.path.

- The Exudyn model is built lazily: ExudynCrane.setup needs the ship pose at t0, which the host
  sets during initialisation. It is built at fmi2ExitInitializationMode from the inputs and
  parameters then; an output read during initialisation builds it early from the values so far
  (hosts such as libcosim read outputs in their initialisation passes), and exit rebuilds it
  only if an input or parameter changed since.
- Nothing raises into pythonfmu (an exception there is fmi2Fatal and leaves a released
  instance behind): every failure is logged once as an fmi2Error line naming the variable or the
  time, and the FMU's C layer (status_shim.c) returns fmi2Error for that call. After a failure
  every call but fmi2Terminate fails the same way.
- fmi2GetReal/fmi2SetReal/fmi2DoStep are the hot path: value references map to (store, key)
  through tables made once (the inputs go straight into ExudynCrane's input store, outputs are
  read from its output store), with no per-call property or getattr machinery.
"""

from __future__ import annotations

import math
import re
from operator import itemgetter
from typing import Any

from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.variables import Integer, Real, String

from fmus.crane.variables import (
    CONFIG_CODES,
    EXUDYN_RANGE,
    EXUDYN_SPEC,
    MODEL_IDENTIFIER,
    OVERRIDE_ELSEWHERE,
    PAYLOAD_CODES,
    SETUP,
    SUSPENSION_CODES,
    VARIABLES,
    override_message,
    parameter_problem,
    parse_overrides,
)

_KINDS = {"Real": Real, "Integer": Integer, "String": String}
#: log category of an error whose status the C layer defers (status_shim.c's DEFERRED)
DEFERRED = "deferredError"
#: the longest log line (a hostile value or a long exception text stays one bounded line)
MAX_LINE = 2000


def environment_problem() -> str | None:
    """Why this Python cannot run the crane (exudyn missing or outside EXUDYN_SPEC, numpy
    missing), or None. Reads the installed metadata: nothing heavy is imported."""
    import sys
    from importlib import metadata, util

    where = f"the Python running the FMU ({sys.executable}, {sys.version.split()[0]})"
    if util.find_spec("numpy") is None:
        return f"Crane.fmu needs numpy, which is not installed in {where}"
    try:
        version = metadata.version("exudyn")
    except metadata.PackageNotFoundError:
        return f"Crane.fmu needs exudyn{EXUDYN_SPEC}, which is not installed in {where}"
    parts = tuple(int(x) for x in re.findall(r"\d+", version)[:2])
    low, high = EXUDYN_RANGE
    if not low <= parts < high:
        return (
            f"Crane.fmu needs exudyn{EXUDYN_SPEC} but {where} has exudyn {version}: "
            f"install a matching one (pip install 'exudyn{EXUDYN_SPEC}')"
        )
    return None


def resources_folder(resources: object) -> str:
    """The resources folder pythonfmu was given, as a real path: status_shim.c hands it
    /proc/self/fd/N of the folder when pythonfmu would misread the folder's own path."""
    import os

    text = str(resources or "")
    return os.path.realpath(text) if text.startswith("/proc/self/fd/") else text


def terminates_on_init_error(resources: object) -> bool:
    """Whether the host is libcosim (it unpacks FMUs into libcosim_* folders), which calls
    std::terminate when an FMU returns an error status during initialisation (libcosim 0.x,
    libcosimpy 0.0.6) but reports an error status from a step and lives on."""
    return "libcosim_" in str(resources or "")


def _leave_host_path(resources: object) -> None:
    """Take the FMU's resources folder back off sys.path: pythonfmu puts it first on every
    instantiation. The bundle is imported by then (its package finds its own modules), and
    the host's imports stay the host's."""
    import sys

    while resources in sys.path:
        sys.path.remove(resources)


def _import_crane() -> str | None:
    """Import the crane code now (and exudyn with it), while this FMU's files are there: a
    later instance of the same build may come from another folder. None, or why not."""
    try:
        import exudyn_model.component
        import exudyn_model.configs  # noqa: F401
    except BaseException as exc:
        return f"Crane.fmu cannot import its crane code: {exc!r}"
    return None


def _one_line(text: object) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= MAX_LINE else line[: MAX_LINE - 3] + "..."


class Crane(Fmi2Slave):
    """The Exudyn crane as an FMI 2.0 co-simulation slave (see the module docstring)."""

    author = "mtaps"
    description = (
        "Exudyn crane (MTAPS rig / full scale, hook or ASPD) for co-simulation: ship motion and "
        "winch commands in, swing angles, rates, tagline tensions and positions out"
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = MODEL_IDENTIFIER
        self._values: dict[str, Any] = {v.name: v.start for v in VARIABLES}
        self._names = [v.name for v in VARIABLES]
        self._crane: Any = None
        self._built_from: tuple | None = None
        self._t0 = 0.0
        self._failure: str | None = None
        self._real_set: dict[int, tuple[dict, str]] = {}
        self._int_set: dict[int, str] = {}
        self._str_set: dict[int, str] = {}
        self._outputs: dict[int, str] = {}
        for vr, v in enumerate(VARIABLES):
            causality = Fmi2Causality[v.causality]
            var = _KINDS[v.kind](
                v.name,
                causality=causality,
                variability=Fmi2Variability[v.variability],
                description=v.description,
                initial=Fmi2Initial[v.initial] if v.initial else None,
                getter=lambda n=v.name: self._values[n],
                setter=lambda value, n=v.name: self._values.__setitem__(n, value),
            )
            self.register_variable(var)
            if causality == Fmi2Causality.output:
                self._outputs[vr] = v.name
            elif v.kind == "Real":
                self._real_set[vr] = (self._values, v.name)
            elif v.kind == "Integer":
                self._int_set[vr] = v.name
            else:
                self._str_set[vr] = v.name
        self._real_get: dict[int, tuple[dict, str]] = {
            vr: (self._values, name) for vr, name in enumerate(self._names)
        }
        self._getters: dict[tuple, Any] = {}
        self._last_vrs: list | None = None
        self._last_getter: Any = None
        # libcosim ends the process on an error status during its initialisation: there the
        # initialisation errors are logged at once but failed at the first fmi2DoStep.
        self._defer = terminates_on_init_error(resources_folder(self.resources))
        _leave_host_path(self.resources)
        problem = environment_problem() or _import_crane()
        if problem is not None:
            self._fail(problem)  # pythonfmu delivers it with the next call's log

    # ---- failure -------------------------------------------------------------------------

    def _error(self, message: str) -> None:
        """Log an error line: the call fails with fmi2Error (the C layer sees the status), or,
        deferred during a libcosim initialisation, the first fmi2DoStep does."""
        self.log(message, Fmi2Status.error, DEFERRED if self._defer else None)

    def _fail(self, message: str) -> None:
        """Log `message` as an fmi2Error and refuse every later call (but terminate)."""
        message = _one_line(message)
        self._error(message)
        if self._failure is not None:
            return
        self._failure = message
        self.set_real = self.set_integer = self.set_string = self.set_boolean = self._refuse_set
        self.get_real = self._refuse_get(math.nan)
        self.get_integer = self.get_boolean = self._refuse_get(0)
        self.get_string = self._refuse_get("")
        self.enter_initialization_mode = self.exit_initialization_mode = self._refuse
        self.setup_experiment = self._refuse_setup
        self.do_step = self._refuse_step

    def _refused(self, call: str) -> None:
        if self._defer:  # the cause is logged; the first fmi2DoStep fails
            return
        self._error(f"Crane: {call} refused: the FMU failed before ({self._failure})")

    def _refuse_set(self, vrs: list, values: list) -> None:
        self._refused("setting a variable")

    def _refuse_get(self, fill: Any) -> Any:
        def refuse(vrs: list) -> list:
            self._refused("getting a variable")
            return [fill] * len(vrs)

        return refuse

    def _refuse(self) -> None:
        self._refused("initialisation")

    def _refuse_step(self, current_time: float, step_size: float) -> bool:
        self._defer = False
        self._refused(f"fmi2DoStep at t = {current_time:.9g} s")
        return False

    def _refuse_setup(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        self._refused("fmi2SetupExperiment")

    def _vr_name(self, vr: object) -> str:
        try:
            return f"value reference {vr} ({self._names[int(vr)]})"  # type: ignore[call-overload]
        except (IndexError, TypeError, ValueError):
            return f"value reference {vr} (no such variable)"

    def _bad_vr(self, call: str, vrs: list, table: dict, kind: str) -> None:
        bad = next((vr for vr in vrs if vr not in table), None)
        if bad is None:
            self._fail(f"Crane: {call} failed")
            return
        why = f"not a {kind} variable that can be set now"
        if 0 <= bad < len(VARIABLES) and VARIABLES[bad].causality == "parameter":
            if self._crane is not None:
                why = "a fixed parameter: it cannot change after initialisation"
        self._fail(f"Crane: {call}: {self._vr_name(bad)} is {why}")

    # ---- FMI calls -----------------------------------------------------------------------

    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        try:
            self._t0 = float(start_time)
        except BaseException as exc:
            self._fail(f"Crane: fmi2SetupExperiment failed: {exc!r}")

    def enter_initialization_mode(self) -> None:
        self.get_real = self._get_real_init

    def exit_initialization_mode(self) -> None:
        try:
            crane = self._ensure_built()
            if crane is None:
                return
            # From now on: inputs go straight into the crane's store, parameters are fixed.
            store = crane.input_buffers()
            out = crane.output_buffers()
            self._real_set = {
                vr: store[name] for vr, name in enumerate(self._names) if name in store
            }
            self._set_store = store[self._names[0]][0]  # ExudynCrane keeps one input store
            if any(pair[0] is not self._set_store for pair in self._real_set.values()):
                raise RuntimeError("ExudynCrane's inputs are not in one store")
            self._int_set, self._str_set = {}, {}
            for vr, name in enumerate(self._names):
                if name in store:
                    self._real_get[vr] = store[name]
                elif name in out:
                    self._real_get[vr] = out[name]
            self._getters.clear()
            self._last_vrs = None
            self.get_real = self._get_real_step
            self._set_vrs: list | None = None
            self.set_real = self._set_real_step
        except BaseException as exc:
            self._fail(f"Crane: fmi2ExitInitializationMode failed: {exc!r}")

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            self._defer = False
            self._crane.do_step(current_time, step_size)
            return True
        except BaseException as exc:
            if self._crane is None:
                self._fail(f"Crane: fmi2DoStep at t = {current_time:.9g} s before initialisation")
            else:
                self._fail(f"Crane: fmi2DoStep at t = {current_time:.9g} s failed: {exc}")
            return False

    def terminate(self) -> None:
        crane, self._crane = self._crane, None
        if crane is not None:
            try:
                crane.terminate()
            except BaseException as exc:
                self.log(_one_line(f"Crane: terminate: {exc!r}"), Fmi2Status.warning)

    # ---- setters and getters (the hot path) ----------------------------------------------

    def set_real(self, vrs: list, values: list) -> None:
        table = self._real_set
        try:
            for vr, value in zip(vrs, values, strict=False):
                store, key = table[vr]
                store[key] = value
        except KeyError:
            self._bad_vr("fmi2SetReal", vrs, table, "Real input or parameter")
        except BaseException as exc:
            self._fail(f"Crane: fmi2SetReal failed: {exc!r}")

    def _set_real_step(self, vrs: list, values: list) -> None:
        """After initialisation every settable Real is an input in the crane's one input store:
        one dict update per call, the keys cached per value-reference list."""
        try:
            if vrs != self._set_vrs:
                pairs = [self._real_set[vr] for vr in vrs]  # KeyError: not an input
                self._set_keys = [key for _, key in pairs]
                self._set_vrs = vrs
            self._set_store.update(zip(self._set_keys, values, strict=False))
        except KeyError:
            self._set_vrs = None
            self._bad_vr("fmi2SetReal", vrs, self._real_set, "Real input")
        except BaseException as exc:
            self._set_vrs = None
            self._fail(f"Crane: fmi2SetReal failed: {exc!r}")

    def set_integer(self, vrs: list, values: list) -> None:
        table, store = self._int_set, self._values
        try:
            for vr, value in zip(vrs, values, strict=False):
                store[table[vr]] = int(value)
        except KeyError:
            self._bad_vr("fmi2SetInteger", vrs, table, "Integer parameter")
        except BaseException as exc:
            self._fail(f"Crane: fmi2SetInteger failed: {exc!r}")

    def set_string(self, vrs: list, values: list) -> None:
        table, store = self._str_set, self._values
        try:
            for vr, value in zip(vrs, values, strict=False):
                store[table[vr]] = str(value)
        except KeyError:
            self._bad_vr("fmi2SetString", vrs, table, "String parameter")
        except BaseException as exc:
            self._fail(f"Crane: fmi2SetString failed: {exc!r}")

    def set_boolean(self, vrs: list, values: list) -> None:
        if len(vrs):
            self._fail(f"Crane: fmi2SetBoolean: {self._vr_name(vrs[0])} is not a Boolean")

    def get_boolean(self, vrs: list) -> list:
        if len(vrs):
            self._fail(f"Crane: fmi2GetBoolean: {self._vr_name(vrs[0])} is not a Boolean")
        return [False] * len(vrs)

    def _typed_get(self, call: str, vrs: list, kind: str, fill: Any) -> list:
        try:
            values = self._values
            out = []
            for vr in vrs:
                if not (0 <= vr < len(VARIABLES)) or VARIABLES[vr].kind != kind:
                    self._fail(f"Crane: {call}: {self._vr_name(vr)} is not a {kind}")
                    return [fill] * len(vrs)
                out.append(values[self._names[vr]])
            return out
        except BaseException as exc:
            self._fail(f"Crane: {call} failed: {exc!r}")
            return [fill] * len(vrs)

    def get_integer(self, vrs: list) -> list:
        return self._typed_get("fmi2GetInteger", vrs, "Integer", 0)

    def get_string(self, vrs: list) -> list:
        return self._typed_get("fmi2GetString", vrs, "String", "")

    def get_real(self, vrs: list) -> list:
        """Before initialisation: parameters and inputs (outputs are not known yet: nan)."""
        try:
            values = self._values
            return [math.nan if vr in self._outputs else values[self._names[vr]] for vr in vrs]
        except BaseException:
            self._bad_real(vrs)
            return [math.nan] * len(vrs)

    def _bad_real(self, vrs: list) -> None:
        bad = next(
            (vr for vr in vrs if not (0 <= vr < len(VARIABLES)) or VARIABLES[vr].kind != "Real"),
            vrs[0] if len(vrs) else None,
        )
        self._fail(f"Crane: fmi2GetReal: {self._vr_name(bad)} is not a Real")

    def _get_real_init(self, vrs: list) -> list:
        """In initialisation mode: outputs build the model from the values so far."""
        try:
            if any(vr in self._outputs for vr in vrs):
                crane = self._ensure_built()
                if crane is None:
                    return [math.nan] * len(vrs)
                out = crane.output_buffers()
                return [
                    out[self._outputs[vr]][0][self._outputs[vr]]
                    if vr in self._outputs
                    else self._values[self._names[vr]]
                    for vr in vrs
                ]
            return Crane.get_real(self, vrs)
        except BaseException:
            self._bad_real(vrs)
            return [math.nan] * len(vrs)

    def _get_real_step(self, vrs: list) -> list:
        """After initialisation: one cached getter per value-reference list."""
        try:
            if vrs != self._last_vrs:
                key = tuple(vrs)
                getter = self._getters.get(key)
                if getter is None:
                    getter = self._getters[key] = self._make_getter(key)
                self._last_vrs, self._last_getter = vrs, getter
            return self._last_getter()
        except BaseException:
            self._last_vrs = None
            self._bad_real(vrs)
            return [math.nan] * len(vrs)

    def _make_getter(self, vrs: tuple) -> Any:
        """A function returning the values of `vrs` as a list: an itemgetter on one store when
        all come from one (the outputs), else a lookup per value."""
        pairs = [self._real_get[vr] for vr in vrs]  # KeyError: not a Real
        for vr in vrs:
            if VARIABLES[vr].kind != "Real":
                raise KeyError(vr)
        stores = {id(store) for store, _ in pairs}
        if len(stores) == 1 and pairs:
            store = pairs[0][0]
            keys = [key for _, key in pairs]
            if len(keys) == 1:
                only = keys[0]
                return lambda: [store[only]]
            pick = itemgetter(*keys)
            return lambda: list(pick(store))
        return lambda: [store[key] for store, key in pairs]

    # ---- the model -----------------------------------------------------------------------

    def _snapshot(self) -> tuple:
        return (
            self._t0,
            *(self._values[n] for n in self._names if n not in self._outputs.values()),
        )

    def _ensure_built(self) -> Any:
        """The crane built from the current inputs and parameters (rebuilt if they changed
        since it was built during initialisation); None after a failure (logged)."""
        snapshot = self._snapshot()
        if self._crane is not None and snapshot == self._built_from:
            return self._crane
        if self._crane is not None:
            old, self._crane = self._crane, None
            old.terminate()
            self.log("Crane: inputs or parameters changed during initialisation: rebuilding")
        crane = self._build()
        if crane is not None:
            self._crane, self._built_from = crane, snapshot
        return crane

    def _code(self, name: str, codes: tuple[str, ...]) -> str | None:
        value = self._values[name]
        if isinstance(value, int) and 0 <= value < len(codes):
            return codes[value]
        choices = ", ".join(f"{i} = {c}" for i, c in enumerate(codes))
        self._fail(f"Crane: parameter {name} = {value!r} is not one of {choices}")
        return None

    def _setup_problem(self) -> str | None:
        """The first input that is not finite or set-up parameter outside its range (as a log
        line), or None."""
        values = self._values
        for v in VARIABLES:
            if v.kind == "Real" and v.causality == "input" and not math.isfinite(values[v.name]):
                at = f"at initialisation (t = {self._t0:.9g} s)"
                return f"Crane: input {v.name} is {values[v.name]} {at}"
        for name in SETUP:
            why = parameter_problem(name, values[name])
            if why is not None:
                return f"Crane: {why}"
        return None

    def _plant(self, config: str, suspension: str, payload: str) -> Any:
        """The plant's CraneParams with plant_overrides applied, checked by the one check
        every override passes (exudyn_model.params.checked_override); None after a failure
        (logged)."""
        try:
            overrides = parse_overrides(self._values["plant_overrides"])
        except ValueError as exc:
            self._fail(f"Crane: parameter plant_overrides: {exc}")
            return None
        from exudyn_model.configs import CONFIGS
        from exudyn_model.params import checked_override

        params, problems = checked_override(
            CONFIGS[config](suspension, payload), overrides, OVERRIDE_ELSEWHERE
        )
        if params is None:
            self._fail(
                f"Crane: parameter plant_overrides of the {config}/{suspension}/{payload} "
                f"plant: {override_message(problems)}"
            )
        return params

    def _build(self) -> Any:
        values = self._values
        config = self._code("config", CONFIG_CODES)
        suspension = self._code("suspension", SUSPENSION_CODES)
        payload = self._code("payload", PAYLOAD_CODES)
        if config is None or suspension is None or payload is None:
            return None
        problem = self._setup_problem()
        if problem is not None:
            self._fail(problem)
            return None
        params = self._plant(config, suspension, payload)
        if params is None:
            return None
        from exudyn_model.component import ExudynCrane
        from exudyn_model.ports import CRANE_INPUTS

        crane = ExudynCrane(params, self.instance_name)
        crane.set_inputs({name: values[name] for name in CRANE_INPUTS})
        setup = {name: values[name] for name in SETUP}
        try:
            crane.setup(self._t0, setup)
        except BaseException as exc:
            self._fail(f"Crane: building the {config}/{suspension}/{payload} plant failed: {exc}")
            return None
        self.log(
            f"Crane: built the {config}/{suspension}/{payload} plant at t0 = {self._t0:.9g} s",
            Fmi2Status.ok,
        )
        return crane
