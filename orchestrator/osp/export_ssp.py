"""The SSP 1.0 system structure description (SystemStructure.ssd) of an exported scenario.

The same system as the OspSystemStructure.xml (orchestrator/osp/export_osp.py): one component
per instance with a connector for every variable it connects or sets, the initial values as
an inline parameter set, the connections, and the run's start and stop times with the
fixed-step algorithm and its step as libcosim's annotation
(com.opensimulationplatform: osp:FixedStepAlgorithm baseStepSize). The namespace prefixes
ssd, ssc, ssv and osp are the ones libcosim's SSP parser looks for. Events have no SSP 1.0
form; the folder's events.yml holds them for libcosim.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

if TYPE_CHECKING:
    from orchestrator.osp.export_system import ExportedSystem, Instance

#: the file libcosim's SSP loader reads from a folder
SSD_FILE = "SystemStructure.ssd"

NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
#: FMI causality -> SSP connector kind
KINDS = {"input": "input", "output": "output", "parameter": "parameter"}


def ssd_xml(system: ExportedSystem) -> str:
    """The SystemStructure.ssd text of an exported system."""
    sc = system.scenario
    used = _used_variables(system)
    xmlns = " ".join(f"xmlns:{p}={quoteattr(u)}" for p, u in NAMESPACES.items())
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- {sc.name}: exported by `mtaps export-osp` from {sc.path.name} -->",
        f'<ssd:SystemStructureDescription name={quoteattr(sc.name)} version="1.0" {xmlns}>',
        f"  <ssd:System name={quoteattr(sc.name)}"
        + (f" description={quoteattr(sc.description)}>" if sc.description else ">"),
        "    <ssd:Elements>",
    ]
    for inst in system.instances:
        lines += _component(inst, used[inst.name])
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    lines += _connections(system)
    lines += ["    </ssd:Connections>", "  </ssd:System>"]
    lines += _default_experiment(system)
    return "\n".join(lines)


def _used_variables(system: ExportedSystem) -> dict[str, set[str]]:
    """Per instance, the variables it connects or sets (each gets a connector)."""
    used: dict[str, set[str]] = {i.name: set(i.initial) for i in system.instances}
    for src, dst in system.connections:
        used[src[0]].add(src[1])
        used[dst[0]].add(dst[1])
    return used


def _component(inst: Instance, used: set[str]) -> list[str]:
    """One instance's ssd:Component: its connectors and its initial values."""
    lines = [
        f"      <ssd:Component name={quoteattr(inst.name)} source={quoteattr(inst.fmu.name)}>",
        "        <ssd:Connectors>",
    ]
    for var in inst.variables.values():  # model-description order
        if var.name in used:
            kind = KINDS.get(var.causality, "inout")
            lines.append(
                f'          <ssd:Connector name={quoteattr(var.name)} kind="{kind}">'
                f"<ssc:{var.kind}/></ssd:Connector>"
            )
    lines.append("        </ssd:Connectors>")
    if inst.initial:
        lines += _parameter_bindings(inst)
    lines.append("      </ssd:Component>")
    return lines


def _parameter_bindings(inst: Instance) -> list[str]:
    """An instance's initial values as an inline parameter set."""
    from orchestrator.osp.export_system import xml_value

    lines = [
        "        <ssd:ParameterBindings>",
        "          <ssd:ParameterBinding>",
        "            <ssd:ParameterValues>",
        '              <ssv:ParameterSet version="1.0" name="initialValues">',
        "                <ssv:Parameters>",
    ]
    for name, value in inst.initial.items():
        kind = inst.variables[name].kind
        lines.append(
            f"                  <ssv:Parameter name={quoteattr(name)}>"
            f"<ssv:{kind} value={quoteattr(xml_value(value))}/></ssv:Parameter>"
        )
    lines += [
        "                </ssv:Parameters>",
        "              </ssv:ParameterSet>",
        "            </ssd:ParameterValues>",
        "          </ssd:ParameterBinding>",
        "        </ssd:ParameterBindings>",
    ]
    return lines


def _connections(system: ExportedSystem) -> list[str]:
    """One ssd:Connection per connection of the system."""
    return [
        f"      <ssd:Connection startElement={quoteattr(s_inst)} "
        f"startConnector={quoteattr(s_var)} endElement={quoteattr(t_inst)} "
        f"endConnector={quoteattr(t_var)}/>"
        for (s_inst, s_var), (t_inst, t_var) in system.connections
    ]


def _default_experiment(system: ExportedSystem) -> list[str]:
    """The run's start and stop times, and libcosim's fixed-step algorithm with its step."""
    from orchestrator.osp.export_system import xml_value

    return [
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{xml_value(float(system.stop))}">',
        "    <ssd:Annotations>",
        '      <ssc:Annotation type="com.opensimulationplatform">',
        "        <osp:Algorithm>",
        f'          <osp:FixedStepAlgorithm baseStepSize="{xml_value(system.step)}"/>',
        "        </osp:Algorithm>",
        "      </ssc:Annotation>",
        "    </ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        "",
    ]
