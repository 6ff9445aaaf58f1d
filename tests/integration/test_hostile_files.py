"""The files a scenario or an operability spec names, and the results folders `mtaps animate`
reads, as a user's command meets them when they are hostile: one line per problem naming the
file and key, exit 2, no traceback, no hang (each command has a timeout), bounded output,
and nothing written. The classes in detail: tests/scenario/test_raos.py and
test_scenario_values.py (raos.csv, params_file), tests/operability/test_hostile_spec.py,
tests/views/test_hostile_animate.py."""

from __future__ import annotations

import json
import os

from tests.conftest import REPO, run_mtaps

RIG = """[time]
stop = 1.0
step = 0.01
[plant]
config = "rig"
"""
SEA = '[ship]\nspectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\nheading_deg = 90.0\n'


def one_problem(proc, command: str) -> str:
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith(f"mtaps {command}: error: "), proc.stderr[-2000:]
    problems = [line for line in lines[1:] if line.startswith("  ")]
    assert len(problems) <= 1, proc.stderr[-2000:]
    return problems[0].strip() if problems else lines[0]


def test_run_refuses_a_fifo_raos_at_once(tmp_path, fmu_dir):
    """A FIFO named as [ship].raos blocked `mtaps run` for ever."""
    os.mkfifo(tmp_path / "raos.csv")
    path = tmp_path / "s.toml"
    path.write_text(RIG + SEA + 'raos = "raos.csv"\n')
    proc = run_mtaps("run", path, "--out", tmp_path / "out", "--fmus", fmu_dir, timeout=120)
    line = one_problem(proc, "run")
    assert line.endswith(f"[ship].raos: {tmp_path / 'raos.csv'}: not a regular file (a FIFO, "
                         "socket or device is not read)"), line  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_run_keeps_the_unknown_keys_of_a_params_file_short(tmp_path, fmu_dir):
    """2000 unknown keys in a positioner design: under 10 KB of stderr (38 MB before)."""
    keys = "".join(f'"zz_{i}" = 1.0\n' for i in range(2000))
    (tmp_path / "d.toml").write_text("partial = true\n" + keys)
    path = tmp_path / "s.toml"
    path.write_text(RIG + '[controller]\nmode = "positioning"\nparams_file = "d.toml"\n')
    proc = run_mtaps("run", path, "--out", tmp_path / "out", "--fmus", fmu_dir, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr) < 10_000, len(proc.stderr)
    assert "... and 1980 more names MtapsPositioner has no parameter of" in proc.stderr


def test_operability_names_the_spec_key_of_a_value_its_runs_refuse(tmp_path, fmu_dir):
    (tmp_path / "base.toml").write_text(RIG)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'base = "base.toml"\nduration_s = 1.0\ncontrollers = ["off"]\n[grid]\n'
        'hs_m = [1e300]\ntp_s = [8.0]\n[seeds]\ncount = 1\n[sea]\nspectrum = "jonswap"\n'
        "heading_deg = 90.0\n"
    )
    proc = run_mtaps("operability", spec, "--out", tmp_path / "out", "--fmus", fmu_dir)
    line = one_problem(proc, "operability")
    assert "[grid].hs_m: in the run" in line and "1e+300 is outside [0, 30]" in line, line
    assert not (tmp_path / "out").exists()


def test_animate_refuses_infinite_coordinates_and_writes_nothing(tmp_path, fmu_dir):
    """inf at a tagline's attachment point was drawn with exit 0 before."""
    run = tmp_path / "run"
    proc = run_mtaps(
        "run", REPO / "scenarios/paper/table5_condition_1_with.toml", "--stop", "0.1",
        "--out", run, "--fmus", fmu_dir, "--record-geometry", "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = (run / "geometry.csv").read_text().splitlines()
    col = lines[0].split(",").index("attach_1_x")
    cells = lines[2].split(",")
    cells[col] = "inf"
    lines[2] = ",".join(cells)
    (run / "geometry.csv").write_text("\n".join(lines) + "\n")
    proc = run_mtaps("animate", run, "--out", tmp_path / "a.gif", "--dpi", "20")
    line = one_problem(proc, "animate")
    assert line.endswith("geometry.csv: row 3: attach_1_x: must be a finite number within "
                         "+-10000 m, got inf"), line  # fmt: skip
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob(".*"))
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["geometry"]["tension_bands_N"] = "abc"
    (run / "manifest.json").write_text(json.dumps(manifest))
    line = one_problem(run_mtaps("animate", run, "--out", tmp_path / "a.gif"), "animate")
    assert "geometry.tension_bands_N: must be 4 bands" in line
