"""Files with very many unknown keys, or keys and name lists of any length (issue 27): the
message is bounded whatever a file holds. Before, every unknown key was one problem line and
each "known:" hint listed every allowed name: 20,000 unknown keys in [time] gave 1.3 MB of
stderr, and a hint for MtapsPositioner's 1827 parameters was 25 KB. Now a table lists the
first orchestrator.problems.MAX_UNKNOWN_KEYS unknown keys and counts the rest, a hint lists
at most MAX_LISTED_NAMES names within MAX_LIST_CHARS characters, and a ScenarioError at most
MAX_PROBLEMS problems. Each refusal: exit 2, no traceback, nothing left in the temp folder."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from orchestrator.problems import (
    MAX_LIST_CHARS,
    MAX_NAME_CHARS,
    MAX_UNKNOWN_KEYS,
    Fields,
    did_you_mean,
    listing,
)
from orchestrator.scenario.reader import MAX_PROBLEMS
from tests.conftest import run_mtaps

N = 20_000
RIG = '[time]\nstop = 1.0\nstep = 0.01\n[plant]\nconfig = "rig"\n'
#: what a refusal may print at most, for a file of any number of keys
MAX_STDERR = 12_000


def mtaps(tmp_path: Path, *args: object) -> subprocess.CompletedProcess:
    """The CLI in a fresh interpreter with a private TMPDIR, checked empty after."""
    return run_mtaps(*args, timeout=300, tmpdir=tmp_path / "tmp")


def refused_briefly(proc: subprocess.CompletedProcess, tail: str) -> None:
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr) < MAX_STDERR, len(proc.stderr)
    assert proc.stderr.rstrip().endswith(tail), proc.stderr[-500:]


CASES = {
    # before: 1.3 MB of stderr, one line per key
    "time_keys": (RIG + "".join(f"zz_{i} = 1\n" for i in range(N)), "19980 more unknown keys"),
    "top_keys": ("".join(f"zz_{i} = 1\n" for i in range(N)) + RIG, "19980 more unknown keys"),
    "plant_params": (
        RIG + "[plant.params]\n" + "".join(f"zz_{i} = 1.0\n" for i in range(N)),
        "more problems",
    ),
    "events": (RIG + "".join(f"[[events]]\nzz_{i} = 1.0\n" for i in range(N)), "more problems"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_scenario_with_20000_unknown_keys_gives_bounded_stderr(case, tmp_path, fmu_dir):
    text, tail = CASES[case]
    path = tmp_path / "s.toml"
    path.write_text(text)
    proc = mtaps(tmp_path, "run", path, "--out", tmp_path / "out", "--fmus", fmu_dir)
    refused_briefly(proc, tail)
    assert not (tmp_path / "out").exists()


def test_a_huge_unknown_key_is_shown_cut(tmp_path, fmu_dir):
    path = tmp_path / "s.toml"
    path.write_text(RIG.replace("[plant]", f"{'k' * 200_000} = 1\n[plant]"))
    proc = mtaps(tmp_path, "run", path, "--out", tmp_path / "out", "--fmus", fmu_dir)
    assert proc.returncode == 2 and len(proc.stderr) < 1000, len(proc.stderr)
    assert "k" * MAX_NAME_CHARS + "...: unknown key" in proc.stderr


def test_a_sweep_with_20000_unknown_keys_and_a_huge_grid_is_refused_briefly(tmp_path):
    (tmp_path / "base.toml").write_text(RIG)
    grid = "".join(f'"g{j}" = [{", ".join(["1.0"] * 1000)}]\n' for j in range(3))
    path = tmp_path / "sweep.toml"
    path.write_text('base = "base.toml"\n' + "".join(f"zz_{i} = 1\n" for i in range(N))
                    + "[grid]\n" + grid)  # fmt: skip
    proc = mtaps(tmp_path, "sweep", path, "--out", tmp_path / "out")
    refused_briefly(proc, "1000000000 grid points and 0 [[points]], more than the 10000 a "
                    "sweep may run")  # fmt: skip
    assert "... and 19980 more unknown keys" in proc.stderr


def test_a_hint_is_bounded_whatever_the_names():
    many = [f"parameter_{i}" for i in range(5000)]
    hint = did_you_mean("zzzz", many)
    assert hint.startswith(" (known: parameter_0, ") and hint.endswith("(5000 in all))")
    assert len(hint) <= MAX_LIST_CHARS + 40
    long_names = ["x" * 10_000 + str(i) for i in range(3)]
    assert len(did_you_mean("q", long_names)) <= MAX_LIST_CHARS + 40
    assert len(did_you_mean("x" * 1_000_000, long_names)) <= MAX_LIST_CHARS + 40
    assert len(listing("expected")("q", many)) <= MAX_LIST_CHARS + 40
    few = ["stop", "step"]
    assert did_you_mean("sto", few) == " (did you mean 'stop'?)"
    assert did_you_mean("zzz", few) == " (known: step, stop)"


def test_a_table_counts_the_unknown_keys_it_does_not_list():
    problems: list[str] = []
    Fields({f"k{i}": 1 for i in range(N)}, problems, "[t].", allowed={"a"})
    assert len(problems) == MAX_UNKNOWN_KEYS + 1
    assert problems[-1] == f"[t]: ... and {N - MAX_UNKNOWN_KEYS} more unknown keys"
    assert MAX_PROBLEMS <= 100
