"""Bad scenario files are refused when loaded, and a run that fails midway keeps its results.

Every file in tests/data/bad_scenarios states in its header what it breaks:

    # class: controller                    (what kind of value: see CLASSES)
    # expect: [controller.params].delta_1  (the key the one problem line must name)
    # message: needs delta_1 < F_s_1      (optional: the rule or allowed range it must give)

`mtaps run FILE` must exit 2 with exactly one problem line naming the file and that key, no
traceback, and run nothing (no results folder at all). Most files go through
orchestrator.cli.main in-process (fast); a sample of every class also through a subprocess,
which is what a user runs.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.cli import main
from orchestrator.scenario.reader import ScenarioError, load_scenario
from tests.conftest import REPO, run_mtaps

BAD = REPO / "tests" / "data" / "bad_scenarios"
FILES = sorted(BAD.glob("*.toml"))
CLASSES = {
    "structure", "time", "plant", "ship", "controller", "sensors", "events", "checks",
    "connections", "name", "fmu",
}  # fmt: skip


def header(path: Path) -> dict[str, list[str]]:
    """The '# class:', '# expect:' and '# message:' lines at the top of a bad scenario."""
    out: dict[str, list[str]] = {"class": [], "expect": [], "message": []}
    for line in path.read_text().splitlines():
        m = re.match(r"# (class|expect|message): (.*)$", line)
        if not m:
            break
        out[m.group(1)].append(m.group(2))
    return out


def problem_lines(stderr: str) -> list[str]:
    """The problems `mtaps run` lists under 'invalid scenario:' (one indented line each)."""
    return [line for line in stderr.splitlines() if line.startswith("  ")]


def test_there_are_enough_bad_scenarios_and_each_says_what_it_breaks():
    assert len(FILES) >= 40
    per_class: dict[str, int] = {}
    for path in FILES:
        h = header(path)
        assert len(h["class"]) == 1 and h["class"][0] in CLASSES, path.name
        assert h["expect"], f"{path.name}: no '# expect:' line"
        per_class[h["class"][0]] = per_class.get(h["class"][0], 0) + 1
    # the classes the issue names each have several files
    for cls in ("controller", "plant", "ship", "sensors", "events", "checks", "name", "time"):
        assert per_class.get(cls, 0) >= 3, (cls, per_class)


def _check_refused(path: Path, code: int, stderr: str, out: Path) -> None:
    h = header(path)
    assert code == 2, stderr
    assert "Traceback" not in stderr
    lines = problem_lines(stderr)
    assert len(lines) == len(h["expect"]), stderr  # exactly one line per problem
    for expect, line in zip(h["expect"], lines, strict=True):
        assert str(path) in line, line  # names the file
        assert expect in line, line  # names the key
    for message in h["message"]:
        assert any(message in line for line in lines), (message, stderr)
    assert not out.exists()  # nothing ran: not even the results folder


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_bad_scenario_is_refused_in_one_line_and_nothing_runs(tmp_path, fmu_dir, capsys, path):
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--fmus", str(fmu_dir), "--quiet"])
    _check_refused(path, code, capsys.readouterr().err, out)


def _one_per_class() -> list[Path]:
    seen: dict[str, Path] = {}
    for path in FILES:
        seen.setdefault(header(path)["class"][0], path)
    return sorted(seen.values())


@pytest.mark.parametrize("path", _one_per_class(), ids=lambda p: p.stem)
def test_bad_scenario_through_the_command(tmp_path, fmu_dir, path):
    out = tmp_path / "out"
    proc = run_mtaps("run", path, "--out", out, "--fmus", fmu_dir, "--quiet")
    _check_refused(path, proc.returncode, proc.stderr, out)


def test_every_shipped_scenario_still_loads(fmu_dir):
    """scenarios/**/*.toml, except the design parameter files, the sweeps (a sweep is not a
    scenario) and the table of known deviations."""
    skip = {"designs", "sweeps", "operability"}  # not scenario files
    paths = [
        p
        for p in sorted((REPO / "scenarios").rglob("*.toml"))
        if not skip & set(p.parts) and p.name != "known_deviations.toml"
    ]
    assert len(paths) >= 20
    failed = {}
    for p in paths:
        try:
            load_scenario(p, fmu_dir)
        except ScenarioError as exc:
            failed[p.name] = exc.problems
    assert not failed


# ---- names: one folder per scenario -------------------------------------------------------

GOOD = """name = "{name}"
[time]
stop = {stop}
step = 0.01
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[ship]
preset = "rig_condition_1"
[controller]
mode = "tension_law"
"""


def _write(path: Path, name: str, stop: float = 0.1) -> Path:
    path.write_text(GOOD.format(name=name, stop=stop))
    return path


@pytest.mark.parametrize(
    "first,second", [("same", "same"), ("Case", "case")], ids=["equal", "equal-without-case"]
)
def test_duplicate_names_in_one_run_are_refused_before_anything_runs(
    tmp_path, fmu_dir, capsys, first, second
):
    a, b = _write(tmp_path / "a.toml", first), _write(tmp_path / "b.toml", second)
    out = tmp_path / "out"
    code = main(["run", str(a), str(b), "--out", str(out), "--fmus", str(fmu_dir), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    [line] = problem_lines(err)
    assert f"{b}: name: '{second}' is also the name of {a}" in line
    assert not out.exists()


def test_the_same_file_twice_is_refused(tmp_path, fmu_dir, capsys):
    a = _write(tmp_path / "a.toml", "once")
    out = tmp_path / "out"
    code = main(["run", str(a), str(a), "--out", str(out), "--fmus", str(fmu_dir)])
    assert code == 2 and "is also the name of" in capsys.readouterr().err
    assert not out.exists()


def test_a_name_taken_from_the_file_name_is_checked_too(tmp_path, fmu_dir):
    path = tmp_path / "has space.toml"
    path.write_text(GOOD.replace('name = "{name}"\n', "").format(stop=0.1))
    with pytest.raises(ScenarioError, match=r"name \(taken from the file name; set `name`\)"):
        load_scenario(path, fmu_dir)


def test_distinct_names_each_get_their_folder(tmp_path, fmu_dir):
    a, b = _write(tmp_path / "a.toml", "one"), _write(tmp_path / "b.toml", "two")
    out = tmp_path / "out"
    code = main(["run", str(a), str(b), "--out", str(out), "--fmus", str(fmu_dir), "--quiet"])
    assert code == 0
    assert (out / "one" / "timeseries.csv").is_file() and (out / "two" / "manifest.json").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["one", "two"]


# ---- failures during the run: one line, results flushed and marked partial ----------------


def _manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def test_a_diverging_plant_is_one_line_exit_1_and_partial_results(tmp_path, fmu_dir):
    """A valid scenario whose simulation fails (the plant diverges under a huge base
    acceleration): the failure names the component, the time and the cause in one line;
    exit 1 (a result about the system, not an input error); results so far flushed."""
    path = _write(tmp_path / "d.toml", "diverges", stop=3.0)
    path.write_text(
        path.read_text()
        + '[[events]]\ntime = 1.0\ntarget = "crane.roll_ddot"\nkind = "input"\nvalue = 1e9\n'
    )
    out = tmp_path / "out"
    proc = run_mtaps("run", path, "--out", out, "--fmus", fmu_dir, "--quiet")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    [line] = [x for x in proc.stderr.splitlines() if x.strip()]
    assert line.startswith(f"mtaps run: {path}: crane: step at t = 1 s failed: ")
    assert "partial results (100 steps)" in line
    m = _manifest(out)
    assert m["completed"] is False and m["partial"] is True and m["error_kind"] == "run"
    assert m["steps_done"] == 100 and m["time_reached_s"] == 1.0
    assert m["error"].startswith("crane: step at t = 1 s failed") and "\n" not in m["error"]
    ts = pd.read_csv(out / "timeseries.csv")
    assert len(ts) == 101 and ts["time"].iloc[-1] == pytest.approx(1.0)
    assert not (out / "metrics.json").exists()


def test_an_interrupted_run_flushes_its_results_and_marks_them_partial(tmp_path, fmu_dir):
    """Ctrl-C (SIGINT) in the middle of a long run: exit 130, timeseries.csv holds every step
    done, manifest.json says interrupted. Nothing is timed: the signal is sent once the run
    has started writing (its results folder exists), and every assertion holds wherever the
    run was when it arrived."""
    path = _write(tmp_path / "long.toml", "long", stop=600.0)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", str(out),
         "--fmus", str(fmu_dir), "--quiet"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        while not out.exists() and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(2.0)  # let it take some steps (not asserted: any number is fine)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    m = _manifest(out)
    assert m["completed"] is False and m["partial"] is True
    assert m["error_kind"] == "interrupted" and m["error"].startswith("run: interrupted at t = ")
    assert m["steps_done"] < 60000
    ts = pd.read_csv(out / "timeseries.csv")
    if m["steps_done"] > 0:
        assert len(ts) == m["steps_done"] + 1
        assert ts["time"].iloc[-1] == pytest.approx(m["time_reached_s"])


def test_an_fmu_refusing_set_up_is_exit_2_with_a_partial_manifest(tmp_path, fmu_dir):
    """An input error found only at set-up (an FMU whose GUID does not match its binary)."""
    import zipfile

    bad = tmp_path / "MtapsController.fmu"
    with zipfile.ZipFile(fmu_dir / "MtapsController.fmu") as zin, zipfile.ZipFile(bad, "w") as z:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"',
                              data, count=1)  # fmt: skip
            z.writestr(item, data)
    path = _write(tmp_path / "g.toml", "guid")
    path.write_text(path.read_text().replace("[controller]\n", f'[controller]\nfmu = "{bad}"\n'))
    out = tmp_path / "out"
    proc = run_mtaps("run", path, "--out", out, "--fmus", fmu_dir, "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and f"{path}: controller: " in proc.stderr
    assert "GUID" in proc.stderr
    assert len([x for x in proc.stderr.splitlines() if x.strip()]) == 1
    m = _manifest(out)
    assert m["partial"] is True and m["error_kind"] == "input" and m["steps_done"] == 0


class _Solver:
    """A component whose step raises a plain Python exception at t = 0.2 s, as a plant's
    solver binding may (a ValueError out of Exudyn, say), instead of a StepError."""

    def __init__(self) -> None:
        from orchestrator.component import Port

        self.name = "plant"
        self.inputs = {"u": Port("u", start=0.0)}
        self.outputs = {"x": Port("x")}
        self.x = 0.0

    def setup(self, t0: float, params) -> None:
        self.x = 0.0

    def set_inputs(self, values) -> None:
        pass

    def do_step(self, t: float, h: float) -> None:
        if t >= 0.2 - 1e-12:
            raise ValueError("Newton did not converge\n  (residual 1e9)")
        self.x += h

    def get_outputs(self) -> dict[str, float]:
        return {"x": self.x}

    def terminate(self) -> None:
        pass


def test_a_plain_exception_out_of_a_step_names_component_time_and_cause():
    from orchestrator.component import StepError
    from orchestrator.master import Master

    m = Master([_Solver()], [], step=0.1)
    m.initialize({})
    m.step()
    m.step()
    with pytest.raises(StepError) as err:
        m.step()
    assert str(err.value) == (
        "plant: step at t = 0.2 s failed: ValueError: Newton did not converge (residual 1e9)"
    )
    assert m.k == 2


@pytest.mark.parametrize("stop", ["0", "-1", "nan", "inf"])
def test_a_bad_stop_option_is_refused_before_anything_runs(tmp_path, fmu_dir, capsys, stop):
    path = _write(tmp_path / "s.toml", "stop")
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--fmus", str(fmu_dir), "--stop", stop])
    err = capsys.readouterr().err
    assert code == 2 and "--stop must be a finite number > 0" in err and "Traceback" not in err
    assert not out.exists()


def test_an_event_the_fmu_refuses_midway_is_an_input_error_with_partial_results(tmp_path, fmu_dir):
    """A Scenario built without the loader's checks (as a sweep point or a validation run is
    built in code) whose event the controller FMU refuses at 0.5 s: the run stops there,
    names the component, the time and the FMU's reason, and flushes 50 steps."""
    import dataclasses

    from orchestrator.master import Event
    from orchestrator.run import run_scenario

    sc = load_scenario(_write(tmp_path / "e.toml", "event", stop=1.0), fmu_dir)
    sc = dataclasses.replace(sc, events=[Event(0.5, "controller.B", -1.0)])
    out = tmp_path / "out"
    res = run_scenario(sc, out, progress=False)
    assert res.error_kind == "input" and res.setup_failed and res.steps_done == 50
    text = str(res.error)
    assert text.startswith("controller: event at t = 0.5 s failed: ") and "B" in text
    m = _manifest(out)
    assert m["partial"] is True and m["error_kind"] == "input" and m["time_reached_s"] == 0.5
    assert len(pd.read_csv(out / "timeseries.csv")) == 51
