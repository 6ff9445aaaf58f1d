"""Registers `mtaps export-osp` (orchestrator/osp/export_osp.py) with the `mtaps` parser."""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.errors import EXIT_OK, UsageError


def _cmd_export_osp(args: argparse.Namespace) -> int:
    from orchestrator.osp.export_osp import EVENTS_FILE, export_scenario
    from orchestrator.osp.export_system import check_fmu_dir
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    fmu_dir = Path(args.fmus)
    check_fmu_dir(fmu_dir)  # before the scenario: its FMU checks would only say "not found"
    try:
        sc = load_scenario(args.scenario, fmu_dir)
    except ScenarioError as exc:
        lines = str(exc).splitlines()
        raise UsageError(
            lines[0] if len(lines) == 1 else "invalid scenario:\n  " + "\n  ".join(lines)
        ) from None
    out = Path(args.dir)
    written = export_scenario(sc, fmu_dir, out, force=args.force)
    for path in written:
        print(path)
    events = next((p for p in written if p.name == EVENTS_FILE), None)
    scenario = f" --scenario {events}" if events is not None else ""
    print(
        f"{sc.name}: {len(written)} files in {out.resolve()}; run it with "
        f"`cosim run {out} --end-time {sc.stop:g}{scenario}` (cosim-cli) or with "
        f"`mtaps run-osp {out} --out DIR` (libcosimpy: `mtaps run`'s result files)"
    )
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export-osp",
        help="write a scenario as an OSP system (FMUs + OspSystemStructure.xml + SSP .ssd)",
        description=(
            "Write SCENARIO as a folder the Open Simulation Platform runs unchanged (libcosim, "
            "cosim-cli, Vico): ShipMotion.fmu, Crane.fmu and the scenario's controller FMU "
            "(MtapsController.fmu or MtapsPositioner.fmu), an OspSystemStructure.xml with the "
            "scenario's set-up values as initial values, its connections, its step as "
            "BaseStepSize and the fixed-step algorithm (the Jacobi scheme `mtaps run` uses, so "
            "libcosim gives the same angles), an SSP 1.0 SystemStructure.ssd of the same "
            "system, and, if the scenario has [[events]], events.yml: a libcosim scenario file "
            "(override and reset actions at the events' step times). Refused with one line and "
            "exit 2: [sensors] with noise, bias, quantisation, delay or dropout (an OSP system "
            "has no sensor stage), [master] algorithm = 'gauss-seidel' (libcosim's fixed-step "
            "algorithm is Jacobi), a missing FMU folder or Crane.fmu, a DIR that exists "
            "and is not empty (unless --force) and a DIR that cannot be created or written (what "
            "was written is removed). mtaps-export.json records each FMU's sha256: `mtaps "
            "run-osp` refuses the folder if an FMU is replaced."
        ),
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario TOML file, e.g. scenarios/paper/table4_...toml",
    )
    p.add_argument("dir", metavar="DIR", help="output folder (created; must be empty)")
    p.add_argument(
        "--fmus",
        default="build/fmus",
        metavar="DIR",
        help="where the built FMUs are, Crane.fmu included (default: build/fmus)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty DIR (the files of an earlier export are replaced)",
    )
    p.set_defaults(func=_cmd_export_osp, extra="sim")
