"""Crane.fmu in a user's tool: whatever folder it is unpacked into and whatever values it is
given, the host lives, and a refused value is fmi2Error with one log line naming it.

Every case runs in its own host process (FMPy in a fresh interpreter, or `mtaps run-osp`'s
libcosim), so a crash is a failed test, not a dead test run: the child prints what it saw as
JSON, the test judges it.

- The unzip folder's path may hold any character: pythonfmu's library decodes only "%20" of
  the resource URI, so FMPy's and libcosim's escapes of '(', "'", '"', '%' and non-ASCII
  bytes named a folder that did not exist and fmi2Instantiate crashed the host (SIGSEGV).
  status_shim.c decodes the URI itself.
- A resource location that names no usable folder is one log line and a NULL instance.
- plant_overrides and the set-up parameters pass the same checks as a scenario's [plant]
  table (exudyn_model.params.checked_override for the overrides: the scenario's and the
  FMU's reasons are the same text), bounded in time and in log output.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("exudyn")
pytest.importorskip("pythonfmu")

from tests.conftest import REPO

#: seconds a host may take for one case (instantiate, build the rig plant, a few steps);
#: measured about 2 s on an idle machine
HOST_TIMEOUT = 120
#: the longest log line a refused value may give (the slave's MAX_LINE)
MAX_LINE = 2000

CHILD = textwrap.dedent(
    r"""
    import ctypes, json, math, os, sys, zipfile
    from fmpy import calloc, free, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    fmu, folder, job = sys.argv[1], os.fsencode(sys.argv[2]), json.loads(sys.stdin.read())
    os.makedirs(folder, exist_ok=True)
    zipfile.ZipFile(fmu).extractall(os.fsdecode(folder))
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, cat, msg: log.append([status, msg.decode("utf-8", "replace")]))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=os.fsdecode(folder),
                      modelIdentifier="Crane", instanceName="crane")
    out = {"failed": None, "log": log, "outputs": None}
    location = job.get("location")
    if location is None:  # as FMPy gives it: a percent-escaped file: URI
        from pathlib import Path
        location = Path(os.fsdecode(folder), "resources").as_uri()
    slave.component = slave.fmi2Instantiate(
        b"crane", 1, md.guid.encode(), location.encode("utf-8", "surrogateescape"),
        ctypes.byref(cb), 0, 0)
    if not slave.component:
        out["failed"] = "fmi2Instantiate"
        print(json.dumps(out))
        sys.exit(0)
    calls = [("fmi2SetupExperiment", lambda: slave.setupExperiment(startTime=0.0))]
    for name, value in job.get("start", {}).items():
        setter = {"Real": slave.setReal, "Integer": slave.setInteger,
                  "String": slave.setString}[types[name]]
        calls.append((f"set {name}", lambda s=setter, n=name, v=value: s([vr[n]], v)))
    calls += [("fmi2EnterInitializationMode", slave.enterInitializationMode),
              ("fmi2ExitInitializationMode", slave.exitInitializationMode)]
    calls += [(f"fmi2DoStep {k}", lambda k=k: slave.doStep(k * 0.01, 0.01))
              for k in range(job.get("steps", 3))]
    for name, call in calls:
        try:
            call()
        except FMICallException as exc:
            out["failed"], out["status"] = name, exc.status
            break
    else:
        out["outputs"] = slave.getReal([vr[n] for n in ("theta1", "psi1", "hoist_length")])
    try:
        slave.terminate()
    except FMICallException:
        pass
    slave.freeInstance()
    print(json.dumps(out))
    """
)


def host(crane: Path, folder: Path | bytes, **job: object) -> dict:
    """One FMPy host process: `crane` unpacked into `folder` (str or bytes path),
    instantiated (at job's `location`, else FMPy's URI), `start` values set, initialised and
    stepped `steps` times. What it saw, as a dict; the test fails if the host died."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(crane), os.fsdecode(folder)],
        input=json.dumps(job).encode(),
        capture_output=True,
        timeout=HOST_TIMEOUT,
        env=env,
        cwd=REPO,
    )
    assert proc.returncode == 0, (
        f"the host died: exit {proc.returncode}\n{proc.stderr.decode(errors='replace')[-3000:]}"
    )
    return json.loads(proc.stdout.decode().strip().splitlines()[-1])


def errors(seen: dict) -> list[str]:
    return [m for status, m in seen["log"] if status >= 3]


# ---- the unzip folder's path ---------------------------------------------------------------

#: folder names with every character the resource URI escapes or pythonfmu misreads
FOLDERS = {
    "parenthesis": "crane (copy)",
    "quote": "it's",
    "double quote": 'say "crane"',
    "space": "my crane",
    "percent": "100% crane",
    "escaped-looking %20": "a%20b",
    "escaped-looking %28": "a%28b",
    "unicode": "kran-ü-起重机",
    "hash and query": "a#b?c=d",
    "semicolon and brackets": "a;b[c]{d}",
    "backslash": "a\\b",
    "newline": "a\nb",
}


@pytest.mark.parametrize("name", list(FOLDERS))
def test_unpacked_into_any_folder_it_runs(crane_fmu, tmp_path, name):
    seen = host(crane_fmu, tmp_path / FOLDERS[name] / "unzip")
    assert seen["failed"] is None, seen
    assert all(math.isfinite(v) for v in seen["outputs"]), seen
    assert not errors(seen), seen


def test_unpacked_into_a_folder_whose_name_is_not_utf8_it_runs(crane_fmu, tmp_path):
    folder = os.fsencode(tmp_path) + b"/bad-\xff\xfe-name"
    seen = host(crane_fmu, folder)
    assert seen["failed"] is None, seen
    assert all(math.isfinite(v) for v in seen["outputs"]), seen


@pytest.mark.parametrize("name", ["100% crane", "a%20b", "a%28b (c)", "kran-ü"])
@pytest.mark.parametrize("form", ["file://", ""])
def test_a_host_that_writes_the_path_unescaped_is_understood(crane_fmu, tmp_path, name, form):
    """Hosts that write `file://` + the raw path (tests/native_host/host.c does), or the bare
    path: the literal path is used when the decoded one is not the folder."""
    folder = tmp_path / name / "unzip"
    seen = host(crane_fmu, folder, location=form + str(folder / "resources"))
    assert seen["failed"] is None, seen
    assert all(math.isfinite(v) for v in seen["outputs"]), seen


def test_two_instances_from_odd_folders_in_one_host(crane_fmu, tmp_path):
    """The same build from a folder pythonfmu could read and one it could not (the shim's
    two ways of handing the folder over), one after the other in one process."""
    first = host(crane_fmu, tmp_path / "plain")
    second = host(crane_fmu, tmp_path / "a%20b (2)")
    assert first["failed"] is None and second["failed"] is None, (first, second)
    assert first["outputs"] == second["outputs"]


@pytest.mark.parametrize(
    ("location", "words"),
    [
        ("file:///nonexistent/crane/resources", "is not a folder that can be opened"),
        ("file://elsewhere.example/crane/resources", "names another host"),
        ("file:///tmp/%zz", "starts no %XX escape"),
        ("file:///tmp/%00x", "escaped NUL"),
        ("resources", "neither a file: URI nor an absolute path"),
        ("http://example.com/resources", "neither a file: URI nor an absolute path"),
        ("", "no resource location was given"),
        ("file:///" + "x" * 5000, "longer than 4095 bytes"),
    ],
)
def test_a_resource_location_that_names_no_usable_folder_is_one_line(
    crane_fmu, tmp_path, location, words
):
    seen = host(crane_fmu, tmp_path / "unzip", location=location)
    assert seen["failed"] == "fmi2Instantiate", seen
    (line,) = errors(seen)
    assert line.startswith("Crane: the resource") and words in line, line
    assert "\n" not in line and len(line) <= MAX_LINE


def test_a_folder_without_the_fmus_loader_files_is_one_line(crane_fmu, tmp_path):
    """The unzip folder itself (no slavemodule.txt there), and a resources folder whose
    entry module is gone: pythonfmu would call a NULL class in both."""
    seen = host(crane_fmu, tmp_path / "unzip", location=(tmp_path / "unzip").as_uri())
    assert seen["failed"] == "fmi2Instantiate"
    assert "has no slavemodule.txt" in errors(seen)[0], seen
    res = tmp_path / "broken" / "resources"
    shutil.copytree(tmp_path / "unzip" / "resources", res)
    (res / ((res / "slavemodule.txt").read_text().strip() + ".py")).unlink()
    seen = host(crane_fmu, tmp_path / "other", location=res.as_uri())
    assert seen["failed"] == "fmi2Instantiate"
    assert "the module its slavemodule.txt names is not there" in errors(seen)[0], seen


def test_run_osp_with_parentheses_and_quotes_in_tmpdir(fmu_dir, tmp_path):
    """libcosim unpacks the FMUs under TMPDIR and escapes the path in the resource URI: with a
    '(' there `mtaps run-osp` ended with exit 139 and no message."""
    source = REPO / "scenarios" / "paper" / "table4_condition_1_with.toml"
    text = source.read_text()
    scenario = tmp_path / source.name
    scenario.write_text(
        "\n".join("stop = 0.5" if line.startswith("stop =") else line for line in text.splitlines())
        .replace("window_s = ", "window_s = 0.5 #")
        .strip()
        + "\n"
    )
    temp = tmp_path / 'tmp (it\'s "odd") ü'
    temp.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(temp)}

    def mtaps(*args: object) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "orchestrator.cli", *map(str, args)],
            capture_output=True, text=True, cwd=REPO, env=env, timeout=600,
        )  # fmt: skip

    export = mtaps("export-osp", scenario, tmp_path / "osp", "--fmus", fmu_dir)
    assert export.returncode == 0, export.stderr
    run = mtaps("run-osp", tmp_path / "osp", "--out", tmp_path / "out", "--quiet")
    assert run.returncode == 0, (run.returncode, run.stderr[-3000:])
    assert (tmp_path / "out" / "timeseries.csv").is_file()
    assert list(temp.iterdir()) == []  # libcosim's unpacked FMUs are gone


# ---- parameters: the checks of a scenario's [plant] table -------------------------------------

#: plant_overrides the FMU ran with status OK, or hung, or crashed, before
BAD_OVERRIDES = {
    "ancf 1e8 (hung)": ("hoist.model=ancf;hoist.mass_per_length=0.1;hoist.ancf_elements=100000000",
                        "hoist.ancf_elements", "outside [1, 100]"),
    "ancf 1e5 (crashed)": ("hoist.model=ancf;hoist.mass_per_length=0.1;hoist.ancf_elements=100000",
                           "hoist.ancf_elements", "outside [1, 100]"),
    "ancf fraction": ("hoist.ancf_elements=2.5", "hoist.ancf_elements", "whole number"),
    "negative radius": ("payload.radius=-1", "payload.radius", "> 0"),
    "nan": ("hoist.EA=nan", "hoist.EA", "finite number"),
    "inf": ("gravity=inf", "gravity", "finite number"),
    "jib angle": ("geometry.luff=2", "geometry.luff", "outside [-1.5708, 1.5708]"),
    "spectral radius": ("solver.spectral_radius=1.5", "solver.spectral_radius", "outside [0, 1]"),
    "short tuple": ("geometry.base_offset=1.0,2.0", "geometry.base_offset", "list of 3"),
    "text for a number": ("hoist.length=long", "hoist.length", "finite number"),
    "hoist model": ("hoist.model=chain", "hoist.model", "must be one of"),
    "chosen leaf": ("suspension=hook", "suspension", "set with the suspension parameter"),
    "payload kind": ("payload.kind=none", "payload.kind", "set with the payload parameter"),
    "unknown": ("hoist.colour=3", "hoist.colour", "unknown parameter"),
    "ambiguous": ("mass=3", "mass", "ambiguous"),
    "one leaf twice": ("EA=1e6;hoist.EA=2e6", "hoist.EA", "given twice"),
    "one path twice": ("hoist.EA=1e6;hoist.EA=2e6", "hoist.EA", "given twice"),
    "cross-check": ("payload.length=0", "payload.length", "> 0 for a slender beam"),
    "1e300 (divided by zero)": ("geometry.L_O2D=1e300", "geometry.L_O2D", "larger than 1e+12"),
    "heavier than the rope": ("hook.mass=1e9", "hoist.EA", "must exceed the hanging weight"),
    "hoist 1e-300 m (divided by zero)": ("hoist.length=1e-300", "hoist.length",
                                         "smaller than 1e-12"),
    "inner step 1e-12 (hung)": ("solver.max_inner_step=1e-12", "solver.max_inner_step",
                                "outside [1e-05, 1]"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(BAD_OVERRIDES))
def test_a_refused_override_is_fmi2_error_with_one_line_naming_it(crane_fmu, tmp_path, case):
    text, leaf, words = BAD_OVERRIDES[case]
    seen = host(crane_fmu, tmp_path / "unzip", start={"plant_overrides": [text]})
    assert seen["failed"] == "fmi2ExitInitializationMode" and seen["status"] == 3, seen
    line = errors(seen)[0]
    assert "plant_overrides" in line and leaf in line and words in line, line
    assert len(errors(seen)) == 1, seen  # one line for the cause
    assert len(line) <= MAX_LINE


#: set-up parameters the FMU ran with status OK before
BAD_SETUP = {
    "theta1_0": (1e300, "outside [-1.5708, 1.5708] rad"),
    "psi2_0": (-2.0, "outside [-1.5708, 1.5708] rad"),
    "taglines": (7, "outside [0, 1]"),
    "sea_fastened": (-1, "outside [0, 1]"),
    "tension_0_1": (-5.0, "outside [0, 1e+08] N"),
    "tension_0_3": (1e300, "outside [0, 1e+08] N"),
    "theta2_0": (math.nan, "not a finite number"),
}


@pytest.mark.parametrize("name", list(BAD_SETUP))
def test_a_refused_setup_parameter_is_fmi2_error_naming_it(crane_fmu, tmp_path, name):
    value, words = BAD_SETUP[name]
    seen = host(crane_fmu, tmp_path / "unzip", start={name: [value]})
    assert seen["failed"] == "fmi2ExitInitializationMode" and seen["status"] == 3, seen
    (line,) = errors(seen)
    assert f"parameter {name} = " in line and words in line, line


def test_the_edges_of_every_range_are_accepted(crane_fmu, tmp_path):
    """What the checks allow runs: the ends of the set-up ranges and a plant at its limits."""
    start = {
        "theta1_0": [0.3], "psi1_0": [-0.2], "taglines": [0], "sea_fastened": [0],
        "tension_0_1": [0.0], "tension_0_2": [30.0],
        "plant_overrides": ["hoist.model=ancf;hoist.mass_per_length=0.1;hoist.ancf_elements=1;"
                            "solver.spectral_radius=1;geometry.luff=0.7"],
    }  # fmt: skip
    seen = host(crane_fmu, tmp_path / "unzip", start=start)
    assert seen["failed"] is None, seen
    assert all(math.isfinite(v) for v in seen["outputs"]), seen


def test_an_oversized_or_flooding_plant_overrides_is_one_bounded_line(crane_fmu, tmp_path):
    """A 1 MB text, and 1000 unknown keys: one short line each, no flood of names."""
    huge = host(crane_fmu, tmp_path / "a", start={"plant_overrides": ["x=1;" * 250_000]})
    (line,) = errors(huge)
    assert "longer than the 16384 allowed" in line and len(line) <= MAX_LINE, line
    many = ";".join(f"nosuch{k}=1" for k in range(1000))
    flood = host(crane_fmu, tmp_path / "b", start={"plant_overrides": [many]})
    (line,) = errors(flood)
    assert "'nosuch0': unknown parameter" in line and "and 995 more" in line, line
    assert len(line) <= MAX_LINE


SCENARIO = """
name = "one_checker"
[time]
step = 0.01
stop = 1.0
[plant]
config = "rig"
suspension = "hook"
payload = "regular"
[plant.params]
{params}
[controller]
mode = "off"
"""


@pytest.mark.parametrize(
    "key,value",
    [
        ("hoist.ancf_elements", 100000), ("payload.radius", -1.0), ("hoist.EA", 0.0),
        ("geometry.slew", 7.0), ("solver.jacobian_refresh_steps", 0), ("hoist.model", "x"),
        ("hook.tagline_drop", 0.01), ("geometry.base_offset", [1.0]), ("colour", 1.0),
        ("length", 1.0), ("hook.radius_of_gyration", 1e300), ("solver.max_inner_step", 1e-9),
    ],
)  # fmt: skip
def test_the_fmu_and_a_scenario_refuse_an_override_in_the_same_words(
    crane_fmu, fmu_dir, tmp_path, key, value
):
    """One checker: the reason after the key is the same text in a scenario's problem
    ([plant.params].KEY: why) and in Crane.fmu's log line ('KEY': why)."""
    from fmus.crane.variables import encode_overrides
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    shown = json.dumps(value) if not isinstance(value, str) else f'"{value}"'
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(params=f'"{key}" = {shown}'))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, fmu_dir)
    prefix = f"[plant.params].{key}: "
    (problem,) = [p for p in info.value.problems if p.startswith(prefix)]
    why = problem.removeprefix(prefix)
    text = encode_overrides({key: tuple(value) if isinstance(value, list) else value})
    start = {"config": [0], "suspension": [0], "payload": [1], "plant_overrides": [text]}
    seen = host(crane_fmu, tmp_path / "unzip", start=start, steps=0)
    (line,) = errors(seen)
    if why.startswith("must be a list"):  # the FMU's text is a tuple: the shown value differs
        why = why.split(", got")[0]
    assert f"{key!r}: {why}" in line, (why, line)
