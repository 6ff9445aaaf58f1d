"""The floors of docs/design.md section 1, held: every module of our packages is on one floor,
and every import runs down (to a lower floor) or stays inside its own unit; units that share a
floor never import each other. The plant (exudyn_model) and the FMU sources (fmus) take from
the orchestrator only its ground floor (signal names, the Component protocol, errors, the
problem reader, the bounded file reader), which imports nothing of ours.

And every module imports first in a fresh interpreter: a circle that the static graph missed
(an import built at run time) fails there with "partially initialized module".
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.unit.test_imports import REPO, import_graph, our_modules

#: (floor, {unit: module prefixes}), lowest first; a prefix takes the module and its submodules
FLOORS: tuple[tuple[str, dict[str, tuple[str, ...]]], ...] = (
    (
        "ground",
        {
            "ground": (
                "orchestrator.signals",
                "orchestrator.component",
                "orchestrator.errors",
                "orchestrator.problems",
                "orchestrator.files",
            )
        },
    ),
    ("plant", {"exudyn_model": ("exudyn_model",)}),
    ("FMU sources", {"fmus": ("fmus",)}),
    (
        "core",
        {
            "core": (
                "orchestrator.fmu_archive",
                "orchestrator.fmu",
                "orchestrator.sensors",
                "orchestrator.metrics",
                "orchestrator.master",
                "orchestrator.system",
            )
        },
    ),
    ("views", {"views": ("orchestrator.views",)}),
    (
        "run loop, scenario reading",
        {"run": ("orchestrator.run",), "scenario": ("orchestrator.scenario",)},
    ),
    ("sweep engine", {"sweep": ("orchestrator.sweep",)}),
    (
        "capabilities",
        {
            "control": ("orchestrator.control",),
            "osp": ("orchestrator.osp",),
            "operability": ("orchestrator.operability",),
            "tables": ("orchestrator.tables",),
            "gateway": ("gateway",),
        },
    ),
    ("command line", {"cli": ("orchestrator.cli",)}),
)
#: package roots whose __init__ is empty: on the ground floor, but not as a prefix (a new
#: orchestrator module must be placed above, not fall onto the ground floor unseen)
ROOTS = ("orchestrator",)


def place(module: str) -> tuple[int, str] | None:
    """(floor index, unit) of a module: the longest matching prefix; None if unplaced."""
    if module in ROOTS:
        return 0, "ground"
    best: tuple[int, int, str] | None = None
    for floor, (_, units) in enumerate(FLOORS):
        for unit, prefixes in units.items():
            for p in prefixes:
                if (module == p or module.startswith(p + ".")) and (
                    best is None or len(p) > best[0]
                ):
                    best = (len(p), floor, unit)
    return None if best is None else (best[1], best[2])


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that runs up a floor or sideways between units of one floor."""
    out = []
    for module, targets in sorted(graph.items()):
        a = place(module)
        for target in sorted(targets):
            b = place(target)
            if a is None or b is None or a[1] == b[1] or b[0] < a[0]:
                continue
            way = "sideways" if a[0] == b[0] else "up"
            out.append(
                f"{module} ({FLOORS[a[0]][0]}: {a[1]}) imports {target} "
                f"({FLOORS[b[0]][0]}: {b[1]}): {way}"
            )
    return out


def test_every_module_is_on_a_floor():
    unplaced = [m for m in our_modules() if place(m) is None]
    assert not unplaced, "modules on no floor (add them to FLOORS and design.md section 1):\n" + (
        "\n".join(unplaced)
    )


def test_imports_run_down_the_floors():
    graph, _ = import_graph()
    found = violations(graph)
    assert not found, "imports against the floors:\n" + "\n".join(found)


def test_the_ground_floor_imports_nothing_of_ours():
    graph, _ = import_graph()
    ground = {m: t for m, t in graph.items() if place(m) == (0, "ground")}
    assert set(FLOORS[0][1]["ground"]) <= set(ground)
    assert {m: t for m, t in ground.items() if t} == {}


def test_the_plant_takes_only_the_ground_floor_from_the_orchestrator():
    graph, _ = import_graph()
    taken = {
        t
        for m, targets in graph.items()
        if m.startswith(("exudyn_model", "fmus"))
        for t in targets
        if t.startswith("orchestrator")
    }
    assert taken == {"orchestrator.signals", "orchestrator.component"}


def test_the_check_sees_an_upward_and_a_sideways_import():
    graph = {
        "exudyn_model.crane": {"orchestrator.master", "orchestrator.signals"},
        "orchestrator.control.bound": {"orchestrator.osp.run", "orchestrator.control.design"},
        "orchestrator.run": {"orchestrator.views.plots", "orchestrator.scenario.reader"},
    }
    assert violations(graph) == [
        "exudyn_model.crane (plant: exudyn_model) imports orchestrator.master (core: core): up",
        "orchestrator.control.bound (capabilities: control) imports orchestrator.osp.run "
        "(capabilities: osp): sideways",
        "orchestrator.run (run loop, scenario reading: run) imports "
        "orchestrator.scenario.reader (run loop, scenario reading: scenario): sideways",
    ]
    assert place("orchestrator.newthing") is None
    assert place("orchestrator") == (0, "ground")


def _import_alone(module: str) -> tuple[str, int, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-c", f"import {module}"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=300,
    )
    return module, proc.returncode, "\n".join(proc.stderr.strip().splitlines()[-20:])


def test_every_module_imports_first_in_a_fresh_interpreter():
    """Each module as the first import of its own interpreter, so no other import order can
    have filled in a name a circle would miss."""
    modules = sorted(our_modules())
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_import_alone, modules))
    failed = [f"{m}: exit {rc}\n{err}" for m, rc, err in results if rc != 0]
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("circle", [True, False])
def test_the_fresh_import_sees_a_circle(tmp_path, circle):
    """The check bites: a two-module circle that takes a name fails when imported first."""
    pkg = tmp_path / "circ"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from circ.b import g\n\ndef f():\n    return 1\n")
    (pkg / "b.py").write_text(
        ("from circ.a import f\n" if circle else "") + "\ndef g():\n    return 2\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", "import circ.a"], capture_output=True, text=True, cwd=tmp_path
    )
    assert (proc.returncode != 0) == circle
    assert ("partially initialized module" in proc.stderr) == circle
