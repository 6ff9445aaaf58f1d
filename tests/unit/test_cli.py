"""The mtaps command line: help, build-fmus output, and the missing-toolchain error."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

MTAPS = [sys.executable, "-m", "orchestrator.cli"]
REPO = Path(__file__).resolve().parents[2]


def run(*args, env=None):
    return subprocess.run(
        [*MTAPS, *args], capture_output=True, text=True, cwd=REPO, env=env, timeout=300
    )


def test_help_explains_commands():
    proc = run("--help")
    assert proc.returncode == 0
    assert "build-fmus" in proc.stdout and "Exit status" in proc.stdout
    sub = run("build-fmus", "--help")
    assert sub.returncode == 0 and "--out" in sub.stdout and "fmpy.build" in sub.stdout


def test_unknown_command_is_a_usage_error():
    proc = run("fly")
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


def test_build_fmus_prints_where_they_went(tmp_path):
    proc = run("build-fmus", "--out", str(tmp_path / "fmus"))
    assert proc.returncode == 0, proc.stderr
    for name in ("MtapsController", "MtapsPositioner", "ShipMotion"):
        path = tmp_path / "fmus" / f"{name}.fmu"
        assert path.is_file()
        assert str(path) in proc.stdout


def test_missing_cmake_is_one_clear_message(tmp_path):
    bare = tmp_path / "bin"
    bare.mkdir()
    env = {**os.environ, "PATH": str(bare)}
    proc = run("build-fmus", "--out", str(tmp_path / "x"), env=env)
    assert proc.returncode == 2
    assert "CMake not found" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_missing_compiler_is_one_clear_message(tmp_path):
    bare = tmp_path / "bin"
    bare.mkdir()
    (bare / "cmake").symlink_to(
        "/usr/bin/cmake"
        if Path("/usr/bin/cmake").exists()
        else subprocess.check_output(["which", "cmake"], text=True).strip()
    )
    env = {**os.environ, "PATH": str(bare), "CC": "no-such-cc"}
    proc = run("build-fmus", "--out", str(tmp_path / "x"), env=env)
    assert proc.returncode == 2
    assert "no C compiler found" in proc.stderr and "Traceback" not in proc.stderr
