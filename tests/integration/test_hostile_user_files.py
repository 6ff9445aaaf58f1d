"""The files a user names on the command line (a scenario, a sweep and its base, a register
map) through the one bounded reader, orchestrator.files (issue 27): a FIFO, a device, a
folder, an oversized or non-UTF-8 file is one line naming the file and why, exit 2, no
traceback, no hang (a FIFO blocked `mtaps sweep` and `mtaps gateway --map` for ever; a
scenario named /dev/zero or a FIFO read "file not found"; a 2 GiB scenario was read whole),
and nothing left in the temp folder."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests.conftest import run_mtaps

RIG = '[time]\nstop = 1.0\nstep = 0.01\n[plant]\nconfig = "rig"\n'
FIFO = "not a regular file (a FIFO, socket or device is not read)"


def mtaps(tmp_path: Path, *args: object) -> subprocess.CompletedProcess:
    """The CLI in a fresh interpreter with a private TMPDIR, checked empty after."""
    return run_mtaps(*args, timeout=120, tmpdir=tmp_path / "tmp")


def one_line(proc: subprocess.CompletedProcess, command: str) -> str:
    """Exit 2, no traceback; the one problem (the error line, or its one indented line)."""
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith(f"mtaps {command}: error: "), proc.stderr[-2000:]
    assert len(lines) <= 2, proc.stderr[-2000:]
    return lines[-1].strip()


def hostile(folder: Path) -> dict[str, tuple[Path, str]]:
    """name -> (a hostile file, the end of its one-line refusal)."""
    os.mkfifo(folder / "fifo.toml")
    (folder / "zero.toml").symlink_to("/dev/zero")
    (folder / "dir.toml").mkdir()
    with open(folder / "big.toml", "wb") as f:  # sparse: nothing written to disk
        f.truncate(2 << 30)
    (folder / "latin1.toml").write_bytes(b'name = "gr\xfcn"\n' + RIG.encode())
    return {
        "fifo": (folder / "fifo.toml", FIFO),
        "dev_zero": (folder / "zero.toml", FIFO),
        "folder": (folder / "dir.toml", "is a folder, not a file"),
        "too_large": (folder / "big.toml", "larger than the 1 MiB allowed"),
        "not_utf8": (folder / "latin1.toml", "not UTF-8 text (invalid start byte at byte 10)"),
    }


KINDS = ("fifo", "dev_zero", "folder", "too_large", "not_utf8")


@pytest.mark.parametrize("kind", KINDS)
def test_run_refuses_a_hostile_scenario_file(kind, tmp_path, fmu_dir):
    path, tail = hostile(tmp_path)[kind]
    proc = mtaps(tmp_path, "run", path, "--out", tmp_path / "out", "--fmus", fmu_dir)
    line = one_line(proc, "run")
    assert line.startswith(str(path)) and line.endswith(tail), line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", KINDS)
def test_sweep_refuses_a_hostile_sweep_or_base_file(kind, tmp_path):
    path, tail = hostile(tmp_path)[kind]
    proc = mtaps(tmp_path, "sweep", path, "--out", tmp_path / "out")
    line = one_line(proc, "sweep")
    assert line.startswith(str(path)) and line.endswith(tail), line
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "{path.name}"\n[grid]\n"plant.suspension" = ["hook"]\n')
    proc = mtaps(tmp_path, "sweep", sweep, "--out", tmp_path / "out")
    line = one_line(proc, "sweep")
    assert f"base: scenario {path} {tail}" in line or f"base: {path} is not valid TOML" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ("fifo", "dev_zero", "too_large"))
def test_gateway_refuses_a_hostile_register_map(kind, tmp_path, controller_fmu):
    path, tail = hostile(tmp_path)[kind]
    proc = mtaps(
        tmp_path,
        "gateway",
        "--fmu",
        controller_fmu,
        "--map",
        path,
        "--plc",
        "127.0.0.1:9",
        "--log",
        tmp_path / "gw.csv",
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert f"{path}: unreadable register map: {tail}" in proc.stderr, proc.stderr[-2000:]
    assert len(proc.stderr) < 1000 and not (tmp_path / "gw.csv").exists()
