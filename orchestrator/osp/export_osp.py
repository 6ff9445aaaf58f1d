"""`mtaps export-osp`: a scenario as a folder the OSP toolchain (libcosim, cosim-cli, Vico) runs
unchanged: the three FMUs, an OspSystemStructure.xml and, when the scenario has events, a
libcosim scenario file (events.yml); export_ssp.py adds the SSP 1.0 SystemStructure.ssd, and
mtaps-export.json holds what `mtaps run-osp` needs to write `mtaps run`'s metrics.json from
the folder (evaluation window, band, slew, checks; scenario name, sha256, paper reference).

What is exported is what `mtaps run` steps (orchestrator.system.build_system): the instances
ship, crane and controller (ShipMotion.fmu, Crane.fmu and the scenario's controller FMU), each
with the set-up values the master gives it as initial values (the crane's as Crane.fmu's
parameters, fmus.crane.variables.crane_start_values), the scenario's connections, its step as
BaseStepSize and the fixed-step algorithm, which is the master's Jacobi scheme: the outputs of
step k reach the inputs of step k+1.

What a fixed-step OSP master cannot express, and what is done with it:

- [[events]] are mapped to a libcosim scenario file (events.yml, read by libcosim's scenario
  manager; libcosimpy: CosimManipulator.create_scenario_manager + CosimExecution.load_scenario):
  a parameter change or an input override is an "override" action at the event's step time
  (the master's step index k times the step), the release of an override (`until`) a "reset".
  libcosim re-applies an override before every step; setting a tunable parameter of our C
  FMUs again to the same value changes nothing, so this is the master's one-off set.
- [sensors] with any noise, bias, quantisation, delay or dropout are refused: an OSP system
  has no sensor stage between an output and the inputs it feeds (that would need a sensor
  FMU). An ideal sensor (all zero) is the identity and is exported as a plain connection.
- [master] algorithm = "gauss-seidel" is refused: libcosim's fixed-step algorithm is Jacobi.
- A step that is not a whole number of nanoseconds (libcosim's time unit) is refused.

Every refusal is an orchestrator.errors.UsageError of one line naming the file and the field
(`mtaps export-osp` exits 2), as are a missing FMU folder or FMU and an output folder that
exists and is not empty (unless `force`).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

from orchestrator.errors import UsageError
from orchestrator.fmu_archive import one_line
from orchestrator.osp.export_ssp import SSD_FILE, ssd_xml
from orchestrator.osp.export_system import (
    CRANE_FMU,
    ExportedSystem,
    Value,
    check_fmu_dir,
    exported_system,
    xml_value,
)
from orchestrator.system import Scenario

#: the OspSystemStructure file libcosim looks for in a folder
OSP_FILE = "OspSystemStructure.xml"
#: the libcosim scenario file holding the scenario's events
EVENTS_FILE = "events.yml"
#: what `mtaps run-osp` needs beyond the OSP files to write `mtaps run`'s results (export_info)
EXPORT_INFO_FILE = "mtaps-export.json"
#: every file name an export may write (removed first by a forced export into a used folder)
KNOWN_FILES = (
    OSP_FILE,
    SSD_FILE,
    EVENTS_FILE,
    EXPORT_INFO_FILE,
    "ShipMotion.fmu",
    CRANE_FMU,
    "MtapsController.fmu",
    "MtapsPositioner.fmu",
)


# ---- the OspSystemStructure.xml and the events ---------------------------------------------


def osp_xml(system: ExportedSystem) -> str:
    """The OspSystemStructure.xml (OSP schema 0.1) of an exported system."""
    sc = system.scenario
    lines = [
        '<?xml version="1.0" encoding="utf-8"?>',
        f"<!-- {sc.name}: exported by `mtaps export-osp` from {sc.path.name} "
        f"(scenario sha256 {sc.digest()[:16]}) -->",
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"'
        ' version="0.1">',
        "  <StartTime>0.0</StartTime>",
        f"  <EndTime>{xml_value(float(system.stop))}</EndTime>",
        f"  <BaseStepSize>{xml_value(system.step)}</BaseStepSize>",
        "  <Algorithm>fixedStep</Algorithm>",
        "  <Simulators>",
    ]
    for inst in system.instances:
        lines.append(
            f"    <Simulator name={quoteattr(inst.name)} source={quoteattr(inst.fmu.name)}>"
        )
        if inst.initial:
            lines.append("      <InitialValues>")
            for name, value in inst.initial.items():
                kind = inst.variables[name].kind
                lines.append(
                    f"        <InitialValue variable={quoteattr(name)}>"
                    f"<{kind} value={quoteattr(xml_value(value))}/></InitialValue>"
                )
            lines.append("      </InitialValues>")
        lines.append("    </Simulator>")
    lines += ["  </Simulators>", "  <Connections>"]
    for (s_inst, s_var), (t_inst, t_var) in system.connections:
        lines += [
            "    <VariableConnection>",
            f"      <Variable simulator={quoteattr(s_inst)} name={quoteattr(s_var)}/>",
            f"      <Variable simulator={quoteattr(t_inst)} name={quoteattr(t_var)}/>",
            "    </VariableConnection>",
        ]
    lines += ["  </Connections>", "</OspSystemStructure>", ""]
    return "\n".join(lines)


def _yaml_value(value: Value) -> str:
    if isinstance(value, float):
        return ".nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(value)


def events_yaml(system: ExportedSystem) -> str:
    """The libcosim scenario file (YAML, libcosim's scenario_parser) of the events. `end` is
    the run's stop: without it libcosim resets every override one step after the last event."""
    sc = system.scenario
    lines = [
        f"# {sc.name}: the [[events]] of {sc.path.name} as libcosim scenario actions",
        "# (exported by `mtaps export-osp`; load it with libcosim's scenario manager)",
        f"end: {xml_value(float(system.stop))}",
        "events:",
    ]
    for ev in sorted(system.events, key=lambda e: e.time):
        lines += [
            f"  - time: {ev.time!r}",
            f"    model: {ev.instance}",
            f"    variable: {_yaml_value(ev.variable)}",
            f"    action: {'reset' if ev.value is None else 'override'}",
        ]
        if ev.value is not None:
            lines.append(f"    value: {_yaml_value(ev.value)}")
    return "\n".join(lines) + "\n"


def export_info(system: ExportedSystem, fmu_sha256: dict[str, str]) -> dict:
    """mtaps-export.json: what `mtaps run-osp` needs to compute metrics.json as `mtaps run`
    does (evaluation window, stability band, the plant's slew angle, the checks), to say
    what the folder is (scenario name, file, sha256, paper reference; stop, step) and to
    know the FMUs it holds (each instance's FMU file, each file's sha256: run-osp refuses a
    folder whose FMUs differ)."""
    from orchestrator.system import plant_params

    sc = system.scenario
    return {
        "format": 2,
        "scenario": str(sc.path),
        "scenario_name": sc.name,
        "scenario_sha256": sc.digest(),
        "paper_ref": sc.paper_ref,
        "stop_s": float(system.stop),
        "step_s": system.step,
        "window_s": float(sc.window_s),
        "band_deg": float(sc.band_deg),
        "stability_dwell_s": float(sc.dwell_s),
        "suspension": sc.suspension,
        "slew_rad": float(plant_params(sc).geometry.slew),
        "checks": [{"metric": c.metric, "min": c.min, "max": c.max} for c in sc.checks],
        "instances": {i.name: i.fmu.name for i in system.instances},
        "fmus": dict(fmu_sha256),
    }


# ---- the folder --------------------------------------------------------------------------------


def prepare_out_dir(out_dir: Path, force: bool) -> bool:
    """Refuse (one line) an output path that is a file, or a folder that is not empty unless
    `force` (then the files an earlier export wrote go first). True if the folder was made
    here."""
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"{one_line(out_dir)}: exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not force:
            raise UsageError(
                f"{one_line(out_dir)}: folder exists and is not empty (use --force to write "
                "into it)"
            )
        for name in KNOWN_FILES:
            (out_dir / name).unlink(missing_ok=True)
    made = not out_dir.is_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    return made


def export_scenario(sc: Scenario, fmu_dir: Path, out_dir: Path, force: bool = False) -> list[Path]:
    """Write `sc` as an OSP folder: the FMUs, OspSystemStructure.xml, SystemStructure.ssd,
    mtaps-export.json and (if it has events) events.yml. Returns the files written. A folder
    that cannot be made or written is a UsageError of one line; what was written is removed
    again."""
    check_fmu_dir(fmu_dir)
    system = exported_system(sc, fmu_dir / CRANE_FMU)
    names = [i.fmu.name for i in system.instances]
    if len(set(names)) != len(names):
        raise UsageError(f"{sc.path}: two instances use FMU files of the same name ({names})")
    try:
        sources = {fmu_dir.resolve(), *(i.fmu.parent.resolve() for i in system.instances)}
        reads_from = out_dir.resolve() in sources
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop
        raise UsageError(f"{one_line(out_dir)}: cannot be resolved ({exc})") from None
    if reads_from:
        raise UsageError(
            f"{one_line(out_dir)}: is an FMU folder the export reads from; choose another DIR"
        )
    texts = {OSP_FILE: osp_xml(system), SSD_FILE: ssd_xml(system)}
    if system.events:
        texts[EVENTS_FILE] = events_yaml(system)
    written: list[Path] = []
    made = False
    try:
        made = prepare_out_dir(out_dir, force)
        written += _write_files(system, texts, out_dir)
    except OSError as exc:
        for path in written:
            path.unlink(missing_ok=True)
        if made:
            shutil.rmtree(out_dir, ignore_errors=True)
        what = exc.filename if exc.filename is not None else out_dir
        raise UsageError(
            f"{one_line(out_dir)}: cannot write the export ({one_line(what)}: "
            f"{exc.strerror or exc})"
        ) from None
    return written


def _write_files(system: ExportedSystem, texts: dict[str, str], out_dir: Path) -> list[Path]:
    """The FMUs (their bytes read once, hashed as written), the texts and mtaps-export.json;
    the paths, each appended as soon as it exists."""
    written: list[Path] = []
    sha256 = {}
    for inst in system.instances:
        data = inst.fmu.read_bytes()
        target = out_dir / inst.fmu.name
        written.append(target)
        target.write_bytes(data)
        sha256[inst.fmu.name] = hashlib.sha256(data).hexdigest()
    for name, text in texts.items():
        written.append(out_dir / name)
        (out_dir / name).write_text(text)
    written.append(out_dir / EXPORT_INFO_FILE)
    info = json.dumps(export_info(system, sha256), indent=2)
    (out_dir / EXPORT_INFO_FILE).write_text(info + "\n")
    return written
