"""An export folder checked as untrusted input before `mtaps run-osp` hands it to libcosim.

What is checked (each refusal a UsageError of one line naming the file and the rule):

- the folder's files (orchestrator/osp/folder.py: no links or special files, size limits);
- mtaps-export.json (read_info): strict JSON (no NaN, no duplicate keys), format 2, every
  number finite and in the range the scenario reader allows (window, band in (0, 90] deg,
  dwell, slew), the [[checks]] through the scenario reader's own check, and the sha256 of
  each FMU the export copied;
- the system file (orchestrator/osp/system_file.py: no DTD or entity, only what an export
  writes, times within the reader's bounds); its simulators are the export's instances and
  each `source` is a plain file name of a regular file in the folder (no path, URI, `..`;
  libcosim resolves a source as a URI relative to the file, so anything else could load an
  FMU from elsewhere), whose sha256 is the one mtaps-export.json recorded, unless the user
  says they swapped it on purpose (`allow_swapped`; the manifest then lists it);
- each FMU through orchestrator.fmu_archive.FmuArchive (zip and model description vetted);
  each initial value against its FMU's model description (the variable exists, is a
  parameter or input of that type, and lies in its declared [min, max]: our C FMUs refuse
  a value outside with an error status, which ends a libcosim process during its
  initialisation);
- events.yml (orchestrator/osp/events_file.py), each event against the simulators and
  their variables;
- the run's size: steps x observed outputs at most MAX_SAMPLES (libcosim keeps every
  sample of every output, 24 bytes each).

`stage` writes the bytes that were checked, and only the files libcosim needs, into a
private folder: libcosim never reads the user's folder, so a file swapped after the check,
or a file the check did not read (an `X_OspModelDescription.xml` that libcosim would pick up
beside an FMU), cannot reach it.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.errors import UsageError
from orchestrator.fmu_archive import FmuArchive, FmuError, one_line
from orchestrator.osp.events_file import FileEvent, read_events
from orchestrator.osp.export_osp import EVENTS_FILE, EXPORT_INFO_FILE, OSP_FILE
from orchestrator.osp.export_ssp import SSD_FILE
from orchestrator.osp.folder import FolderFile, read_folder
from orchestrator.osp.system_file import INT32, SystemFile, read_system_file

#: the mtaps-export.json format run-osp reads (2: with the FMUs' sha256 and the instances)
INFO_FORMAT = 2
#: steps x observed outputs of one run (libcosim: 24 B a sample, 1.2 GB at the limit); our
#: largest exports observe 36 outputs for 12 001 steps, 0.43e6 samples
MAX_SAMPLES = 50_000_000
#: a plain FMU file name in the folder (no separator, URI scheme, '%', '..')
_FMU_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,100}\.fmu")
_SHA256 = re.compile(r"[0-9a-f]{64}")
_MAX_TEXT = 2000
#: the instances an export has (orchestrator/osp/export_system.py)
INSTANCES = ("ship", "crane", "controller")
_OSP_MODEL_DESCRIPTION = "_ospmodeldescription.xml"
_SLEW_RAD = 2 * math.pi  # geometry.slew's range in the scenario reader
#: the FMI types a libcosim scenario value may take, by the Python type read
_EVENT_TYPES = {"Real": (float, int), "Integer": (int,), "Enumeration": (int,), "String": (str,)}


@dataclass(frozen=True)
class CheckedExport:
    """A folder that passed every check: what the run, the metrics and the manifest need."""

    folder: Path
    ssp: bool
    info: dict[str, Any]
    checks: list
    system: SystemFile
    #: every regular file of the folder: name -> sha256 (manifest.json)
    files: dict[str, str]
    #: what libcosim gets: name -> the bytes that were checked
    staged: dict[str, bytes]
    #: FMUs whose sha256 differs from mtaps-export.json's (allowed on purpose)
    swapped: list[dict[str, str]] = field(default_factory=list)
    n_outputs: int = 0

    @property
    def system_name(self) -> str:
        return SSD_FILE if self.ssp else OSP_FILE


def check_export(
    folder: Path, ssp: bool, stop: float | None, allow_swapped: bool, work: Path
) -> CheckedExport:
    """Check `folder` (see the module docstring) for a run to `stop` s (None: its end);
    `work` is a private folder for the FMUs' vetting. UsageError (one line) if refused."""
    if not folder.is_dir():
        raise UsageError(
            f"{one_line(folder)}: no such folder (write one with `mtaps export-osp SCENARIO DIR`)"
        )
    files = read_folder(folder, {EXPORT_INFO_FILE, EVENTS_FILE}, {OSP_FILE, SSD_FILE})
    _refuse_model_descriptions(files, folder)
    name = SSD_FILE if ssp else OSP_FILE
    if name not in files:
        raise UsageError(
            f"{one_line(folder)}: no {name}: not a folder `mtaps export-osp` wrote "
            "(write one with `mtaps export-osp SCENARIO DIR`)"
        )
    info_path = folder / EXPORT_INFO_FILE
    if EXPORT_INFO_FILE not in files:
        raise UsageError(
            f"{one_line(folder)}: no {EXPORT_INFO_FILE} (the evaluation window and band the "
            "metrics need, the FMUs' sha256): export the scenario again with `mtaps export-osp`"
        )
    info, checks = read_info(files[EXPORT_INFO_FILE].data or b"", info_path)
    system = read_system_file(files[name].data or b"", folder / name, ssp)
    swapped = _check_sources(system, info, files, folder, allow_swapped)
    outputs = _vet_fmus(system, files, folder, work)
    _check_metric_outputs(outputs, system)
    _check_values(system, outputs)
    _check_connections(system, outputs)
    staged = {name: files[name].data or b""}
    staged.update({src: files[src].data or b"" for src in system.simulators.values()})
    if EVENTS_FILE in files:
        data = files[EVENTS_FILE].data or b""
        _check_events(read_events(data, folder / EVENTS_FILE), system, outputs, folder)
        staged[EVENTS_FILE] = data
    n_outputs = sum(1 for variables in outputs.values() for v in variables.values() if _observed(v))
    _check_samples(system, stop, n_outputs)
    return CheckedExport(
        folder,
        ssp,
        info,
        checks,
        system,
        {n: f.sha256 for n, f in files.items()},
        staged,
        swapped,
        n_outputs,
    )


def _refuse_model_descriptions(files: dict[str, FolderFile], folder: Path) -> None:
    """An OSP model description (X_OspModelDescription.xml) is what libcosim would read
    beside an FMU, unchecked (its reader fetches external DTDs); an export writes none."""
    for name in files:
        if name.casefold().endswith(_OSP_MODEL_DESCRIPTION):
            raise UsageError(
                f"{one_line(folder / name)}: an OSP model description (variable groups): an "
                "export has none and run-osp loads none; remove it"
            )


def stage(checked: CheckedExport, target: Path) -> Path:
    """Write the checked bytes of the files libcosim needs into `target` (a new folder in a
    private one); returns it."""
    target.mkdir(mode=0o700)
    for name, data in checked.staged.items():
        (target / name).write_bytes(data)
    return target


# ---- mtaps-export.json -----------------------------------------------------------------------


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a number JSON allows")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key[:40]!r} appears twice")
        out[key] = value
    return out


def read_info(data: bytes, path: Path) -> tuple[dict[str, Any], list]:
    """mtaps-export.json's content and its checks, every key checked (UsageError)."""
    try:
        info = json.loads(
            data.decode("utf-8"), parse_constant=_no_constant, object_pairs_hook=_no_duplicates
        )
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        cause = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise UsageError(f"{path}: not readable JSON ({one_line(cause, 200)})") from None
    if not isinstance(info, dict):
        raise UsageError(f"{path}: not an object")
    if info.get("format") != INFO_FORMAT:
        raise UsageError(
            f"{path}: format {one_line(info.get('format'), 20)}, not {INFO_FORMAT} (written by "
            "another mtaps export-osp: it lacks the FMUs' sha256); export the scenario again"
        )
    _check_info_numbers(info, path)
    _check_info_texts(info, path)
    _check_info_fmus(info, path)
    return info, _info_checks(info.get("checks"), path)


def _number(info: dict, key: str, path: Path, lo: float, hi: float, lo_open: bool) -> None:
    value = info.get(key)
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise UsageError(f"{path}: {key} missing or not a number")
    low_ok = value > lo if lo_open else value >= lo
    if not (math.isfinite(value) and low_ok and value <= hi):
        bracket = "(" if lo_open else "["
        raise UsageError(f"{path}: {key} = {value} is outside {bracket}{lo:g}, {hi:g}]")


def _check_info_numbers(info: dict, path: Path) -> None:
    from orchestrator.scenario.reader import MAX_STOP_S

    _number(info, "window_s", path, 0.0, MAX_STOP_S, True)
    _number(info, "band_deg", path, 0.0, 90.0, True)
    _number(info, "stability_dwell_s", path, 0.0, MAX_STOP_S, False)
    _number(info, "slew_rad", path, -_SLEW_RAD, _SLEW_RAD, False)
    for key in ("stop_s", "step_s"):  # what the export wrote; the system file's are run
        if key in info:
            _number(info, key, path, 0.0, MAX_STOP_S, True)


def _check_info_texts(info: dict, path: Path) -> None:
    from orchestrator.scenario.checks import name_problem

    name = info.get("scenario_name")
    if not isinstance(name, str) or name_problem(name, False):
        raise UsageError(f"{path}: scenario_name missing or not a plain name (1-100 letters...)")
    sha = info.get("scenario_sha256")
    if not isinstance(sha, str) or not _SHA256.fullmatch(sha):
        raise UsageError(f"{path}: scenario_sha256 missing or not 64 hex digits")
    for key in ("scenario", "paper_ref", "suspension"):
        value = info.get(key)
        if value is not None and (not isinstance(value, str) or len(value) > _MAX_TEXT):
            raise UsageError(f"{path}: {key} must be a string of at most {_MAX_TEXT} characters")


def _check_info_fmus(info: dict, path: Path) -> None:
    fmus, instances = info.get("fmus"), info.get("instances")
    if not isinstance(fmus, dict) or not 0 < len(fmus) <= 8:
        raise UsageError(f"{path}: fmus missing or not an object of FMU file -> sha256")
    for name, sha in fmus.items():
        if not _FMU_NAME.fullmatch(name) or not isinstance(sha, str) or not _SHA256.fullmatch(sha):
            raise UsageError(f"{path}: fmus: {one_line(name, 60)!r} -> not a plain .fmu name and "
                             "a sha256")  # fmt: skip
    if not isinstance(instances, dict) or set(instances) != set(INSTANCES):
        raise UsageError(
            f"{path}: instances missing or not an object of {', '.join(INSTANCES)} -> FMU file"
        )
    for name, fmu in instances.items():
        if fmu not in fmus:
            raise UsageError(f"{path}: instances: {one_line(name, 60)!r} -> an FMU not in fmus")


def _info_checks(items: Any, path: Path) -> list:
    """The checks, by the rules of a scenario's [[checks]] (the one checker,
    orchestrator.scenario.checks.parse_checks), at most 1000 of them; UsageError naming the
    first problem."""
    from orchestrator.scenario.checks import parse_checks

    if not isinstance(items, list) or len(items) > 1000:
        raise UsageError(f"{path}: checks missing or not a list (of at most 1000)")
    problems: list[str] = []
    checks = parse_checks(items, problems)
    if problems:
        raise UsageError(f"{path}: checks: {problems[0]}")
    return checks


# ---- the FMUs ---------------------------------------------------------------------------------


def _check_sources(
    system: SystemFile,
    info: dict,
    files: dict[str, FolderFile],
    folder: Path,
    allow_swapped: bool,
) -> list[dict[str, str]]:
    """Simulators and sources as the export wrote them; FMUs as it recorded them (the ones
    that differ, if `allow_swapped`)."""
    where = system.path
    if system.simulators.keys() != info["instances"].keys():
        raise UsageError(
            f"{where}: simulators {sorted(system.simulators)} are not the export's instances "
            f"{sorted(info['instances'])} (mtaps-export.json)"
        )
    swapped = []
    for sim, source in system.simulators.items():
        if not _FMU_NAME.fullmatch(source):
            raise UsageError(
                f"{where}: simulator {sim!r}: source {one_line(source, 80)!r} must be the name "
                "of an FMU file in the folder (no path, URI or '..')"
            )
        if source != info["instances"][sim]:
            raise UsageError(
                f"{where}: simulator {sim!r}: source {source!r} is not the export's "
                f"{info['instances'][sim]!r} (mtaps-export.json)"
            )
        if source not in files:
            raise UsageError(f"{folder / source}: not found (simulator {sim!r} of {where.name})")
        recorded, found = info["fmus"][source], files[source].sha256
        if found != recorded:
            if not allow_swapped:
                raise UsageError(
                    f"{folder / source}: sha256 {found[:16]}... is not the {recorded[:16]}... "
                    "mtaps-export.json recorded: the FMU was replaced (export again, or "
                    "--allow-swapped-fmus if you swapped it on purpose)"
                )
            swapped.append({"fmu": source, "exported_sha256": recorded, "loaded_sha256": found})
    return swapped


def _vet_fmus(
    system: SystemFile, files: dict[str, FolderFile], folder: Path, work: Path
) -> dict[str, dict[str, Any]]:
    """Each simulator's FMU through FmuArchive (from a private copy of the bytes read): its
    model variables by name."""
    out = {}
    vetting = work / "vet"
    vetting.mkdir(mode=0o700, exist_ok=True)
    for sim, source in system.simulators.items():
        copy = vetting / source
        copy.write_bytes(files[source].data or b"")
        try:
            with FmuArchive.open(copy, name=sim) as arc:
                out[sim] = {v.name: v for v in arc.model_description.modelVariables}
        except FmuError as exc:
            raise UsageError(one_line(str(exc).replace(str(copy), str(folder / source)))) from None
        finally:
            copy.unlink(missing_ok=True)
    return out


def _check_metric_outputs(variables: dict[str, dict[str, Any]], system: SystemFile) -> None:
    """The crane's FMU has the outputs metrics.json is computed from."""
    from orchestrator.signals import ANGLES, TENSIONS

    crane = variables["crane"]
    for name in (*ANGLES, *TENSIONS, "hook_x", "hook_y", "beam_x", "beam_y"):
        var = crane.get(name)
        if var is None or var.causality != "output" or var.type != "Real":
            raise UsageError(
                f"{system.path}: the FMU of simulator 'crane' ({system.simulators['crane']}) has "
                f"no Real output {name!r}, which metrics.json needs"
            )


def _observed(var: Any) -> bool:
    return var.causality == "output" and var.type in ("Real", "Integer")


# ---- values, connections, events --------------------------------------------------------------


def _settable(var: Any) -> bool:
    return var.causality in ("parameter", "input") and var.variability != "constant"


def _check_values(system: SystemFile, variables: dict[str, dict[str, Any]]) -> None:
    """Every initial value: a settable variable of its FMU, of its type, within its range."""
    for iv in system.initial:
        where = f"{system.path}: line {iv.line}: {iv.simulator}.{iv.variable}"
        var = variables[iv.simulator].get(iv.variable)
        if var is None or not _settable(var):
            raise UsageError(f"{where}: no parameter or input of that name in its FMU")
        if var.type != iv.kind:
            raise UsageError(f"{where}: is {var.type} in its FMU, not {iv.kind}")
        _check_range(where, iv.value, var)


def _check_range(where: str, value: Any, var: Any) -> None:
    """`value` within the variable's declared [min, max] (numbers only)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return
    lo, hi = _declared(var.min), _declared(var.max)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise UsageError(
            f"{where} = {value} is outside its FMU's range "
            f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        )


def _declared(bound: Any) -> float | None:
    try:
        value = float(bound)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _check_connections(system: SystemFile, variables: dict[str, dict[str, Any]]) -> None:
    for (a_sim, a_var), (b_sim, b_var) in system.connections:
        for sim, name, causality in ((a_sim, a_var, "output"), (b_sim, b_var, "input")):
            var = variables.get(sim, {}).get(name)
            if var is None or var.causality != causality:
                raise UsageError(
                    f"{system.path}: connection {a_sim}.{a_var} -> {b_sim}.{b_var}: "
                    f"{one_line(sim, 40)} has no {causality} {one_line(name, 60)!r}"
                )


def _check_events(
    read: tuple[float | None, list[FileEvent]],
    system: SystemFile,
    variables: dict[str, dict[str, Any]],
    folder: Path,
) -> None:
    from orchestrator.scenario.reader import MAX_STOP_S

    end, events = read
    path = folder / EVENTS_FILE
    if end is not None and end > MAX_STOP_S:
        raise UsageError(f"{path}: end = {end} s is after {MAX_STOP_S:g} s")
    for ev in events:
        where = f"{path}: line {ev.line}"
        if ev.time > min(MAX_STOP_S, end if end is not None else MAX_STOP_S):
            raise UsageError(f"{where}: time = {ev.time} s is after the end ({end} s)")
        if ev.model not in system.simulators:
            raise UsageError(f"{where}: model {ev.model!r} is not a simulator of {system.path}")
        var = variables[ev.model].get(ev.variable)
        if var is None or not _settable(var):
            raise UsageError(f"{where}: {ev.model} has no parameter or input {ev.variable!r}")
        if var.causality == "parameter" and var.variability != "tunable":
            raise UsageError(
                f"{where}: {ev.model}.{ev.variable} is a {var.variability} parameter: set "
                "before the run only (an event may change an input or a tunable parameter)"
            )
        if ev.value is not None:
            _check_event_value(where, ev, var)


def _check_event_value(where: str, ev: FileEvent, var: Any) -> None:
    value = ev.value
    if var.type == "Boolean":
        if value not in ("true", "false", 0, 1):
            raise UsageError(f"{where}: value {value!r}: {ev.variable} is Boolean (true/false)")
        return
    kinds = _EVENT_TYPES.get(var.type, ())
    if not isinstance(value, kinds):
        raise UsageError(f"{where}: value {value!r}: {ev.variable} is {var.type}")
    if isinstance(value, int) and var.type != "Real" and not INT32[0] <= value <= INT32[1]:
        raise UsageError(f"{where}: value {value}: not a 32-bit integer")
    if isinstance(value, float) and math.isnan(value):
        return  # a NaN input override: a dropout, as the master's events allow
    _check_range(f"{where}: {ev.model}.{ev.variable}", value, var)


def _check_samples(system: SystemFile, stop: float | None, n_outputs: int) -> None:
    run_stop = system.stop if stop is None else min(stop, system.stop)
    steps = round(run_stop * 1e9 / system.step_ns)
    samples = (steps + 1) * n_outputs
    if samples > MAX_SAMPLES:
        raise UsageError(
            f"{system.path}: {steps} steps x {n_outputs} outputs = {samples:.3g} samples, more "
            f"than the {MAX_SAMPLES:g} libcosim may keep in one run (use --stop)"
        )
