"""Hostile operability specs: every limit and every value a run would refuse is one problem at
load naming the spec's key (exit 2, nothing run, no results folder), and a study leaves no
scratch folder in the temp folder."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.errors import UsageError
from orchestrator.operability import spec as ops
from orchestrator.operability import study as op

REPO = Path(__file__).resolve().parents[2]

BASE = """name = "base"
[time]
stop = 40.0
step = 0.01
[plant]
config = "rig"
payload = "sbp"
suspension = "aspd"
[ship]
preset = "rig_condition_1"
[controller]
mode = "tension_law"
"""

SPEC = """name = "tiny"
base = "base.toml"
duration_s = 20.0
controllers = ["off", "tension_law"]
[grid]
hs_m = [1.5, 3.0]
tp_s = [8.0, 10.0]
[seeds]
count = 2
[sea]
spectrum = "jonswap"
heading_deg = 120.0
"""


def write(folder: Path, text: str = SPEC, base: str = BASE) -> Path:
    (folder / "base.toml").write_text(base)
    (folder / "spec.toml").write_text(text)
    return folder / "spec.toml"


def problems(path: Path, fmu_dir: Path | None = None) -> list[str]:
    with pytest.raises(ops.OperabilityError) as err:
        spec = ops.load_spec(path)
        op.check_runs(spec, fmu_dir)
    assert all("\n" not in p for p in err.value.problems)
    return err.value.problems


def test_grid_seed_and_controller_counts_are_limited_at_load(tmp_path):
    """A 1e6-cell grid (past 120 s before starting), seeds.count = 1e9 (a MemoryError
    traceback): refused on their sizes before any list is built."""
    hs = ", ".join(str(0.01 * i) for i in range(101))
    assert problems(write(tmp_path, SPEC.replace("[1.5, 3.0]", f"[{hs}]"))) == [
        "[grid].hs_m: 101 values, more than the 100 an axis may hold"
    ]
    axis = ", ".join(str(1.0 + 0.1 * i) for i in range(100))
    big = SPEC.replace("hs_m = [1.5, 3.0]", f"hs_m = [{axis}]").replace("[8.0, 10.0]", f"[{axis}]")
    assert problems(write(tmp_path, big.replace("count = 2", "count = 3"))) == [
        "[grid] x [seeds] x controllers: 60000 runs, more than the 50000 a study may hold "
        "(split it into several specs)"
    ]
    assert problems(write(tmp_path, SPEC.replace("count = 2", "count = 1000000000"))) == [
        "[seeds].count: 1000000000 seeds, more than the 1000 allowed"
    ]
    seeds = ", ".join(str(i) for i in range(1001))
    assert problems(write(tmp_path, SPEC.replace("count = 2", f"list = [{seeds}]"))) == [
        "[seeds].list: 1001 seeds, more than the 1000 allowed"
    ]
    many = ", ".join(f'{{mode = "off", name = "c{i}"}}' for i in range(21))
    text = SPEC.replace('["off", "tension_law"]', f"[{many}]")
    assert problems(write(tmp_path, text)) == [
        "controllers: 21 controllers, more than the 20 allowed"
    ]


def test_a_grid_value_listed_twice_is_refused(tmp_path):
    text = SPEC.replace("[1.5, 3.0]", "[1.5, 3.0, 1.5]").replace("[8.0, 10.0]", "[8, 8.0]")
    assert problems(write(tmp_path, text)) == [
        "[grid].hs_m: 1.5 is listed twice (each value once)",
        "[grid].tp_s: 8 is listed twice (each value once)",
    ]
    text = SPEC.replace("heading_deg = 120.0\n", "").replace(
        "tp_s = [8.0, 10.0]", "tp_s = [8.0, 10.0]\nheading_deg = [90, 90.0]"
    )
    assert problems(write(tmp_path, text)) == [
        "[grid].heading_deg: 90 is listed twice (each value once)"
    ]


def test_names_that_cannot_name_the_runs_folders_are_refused(tmp_path):
    [problem] = problems(write(tmp_path, SPEC.replace('"tiny"', '"../x y"')))
    assert problem.startswith("name: '../x y' cannot name the runs' results folders")
    text = SPEC.replace('"off", ', '{mode = "off", name = "a/b"}, ')
    [problem] = problems(write(tmp_path, text))
    assert problem.startswith("controllers #1: name: 'a/b' cannot be part of a results folder")


def test_files_the_spec_names_must_be_small_regular_files(tmp_path):
    """The spec, its base, a params_file and a raos.csv: a FIFO is refused (it blocked the
    reader), an oversized spec is refused unread, a deep TOML is not a traceback."""
    os.mkfifo(tmp_path / "fifo")
    proc = subprocess.run(  # a child: a reader that blocks fails at the timeout
        [sys.executable, "-m", "orchestrator.cli", "operability", str(tmp_path / "fifo"),
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=REPO, timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.splitlines()[1:] == [
        f"    {tmp_path / 'fifo'}: not a regular file (a FIFO, socket or device is not read)"
    ], proc.stderr
    (tmp_path / "big.toml").write_text("#" * (ops.MAX_FILE_BYTES + 1))
    with pytest.raises(ops.OperabilityError) as err:
        ops.load_spec(tmp_path / "big.toml")
    assert err.value.problems == ["larger than the 1 MiB allowed"]
    (tmp_path / "deep.toml").write_text("x = " + "[" * 100_000)
    with pytest.raises(ops.OperabilityError) as err:
        ops.load_spec(tmp_path / "deep.toml")
    assert err.value.problems == ["not valid TOML: nested too deeply"]
    path = write(tmp_path, SPEC.replace('"base.toml"', '"fifo"'))
    assert problems(path) == [f"base: {tmp_path / 'fifo'}: not a regular file (a FIFO, socket "
                              "or device is not read)"]  # fmt: skip
    text = SPEC.replace('"off", ', '{mode = "positioning", params_file = "fifo"}, ')
    text += 'raos = "."\n'
    assert problems(write(tmp_path, text)) == [
        f"[sea].raos: {tmp_path} is a folder, not a file",
        f"controllers #1: params_file: {tmp_path / 'fifo'}: not a regular file (a FIFO, socket "
        "or device is not read)",
    ]


@pytest.mark.parametrize(
    "change,expected",
    [
        (
            ("[1.5, 3.0]", "[1.5, 1e300]"),
            "[grid].hs_m: in the run (controller off, hs_m 1e+300, tp_s 8.0, heading_deg 120.0, "
            "seed 2): [ship].hs_m: 1e+300 is outside [0, 30] (ShipMotion's range)",
        ),
        (
            ("heading_deg = 120.0", "heading_deg = 120.0\ngamma = 1e9"),
            "[sea].gamma: in the run (controller off, hs_m 1.5, tp_s 8.0, heading_deg 120.0, "
            "seed 2): [ship].gamma: must be in [1, 10], got 1e+09",
        ),
        (
            ("heading_deg = 120.0", "heading_deg = 120.0\nn_components = 100000"),
            "[sea].n_components: in the run (controller off, hs_m 1.5, tp_s 8.0, heading_deg "
            "120.0, seed 2): [ship].n_components: must be an integer in [1, 1024], got 100000",
        ),
        (
            ("heading_deg = 120.0", "heading_deg = 400.0"),
            "heading_deg: in the run (controller off, hs_m 1.5, tp_s 8.0, heading_deg 400.0, "
            "seed 2): [ship].heading_deg: must be in [0, 360) deg (DNV: 180 head seas, 90 beam "
            "seas), got 400",
        ),
        (
            ("count = 2", "count = 2\nfirst = 4294967296"),
            "[seeds]: in the run (controller off, hs_m 1.5, tp_s 8.0, heading_deg 120.0, seed "
            "4294967297): [ship].seed: 4294967297 is outside [0, 2147483647] (ShipMotion's "
            "range)",
        ),
        (
            ("duration_s = 20.0", "duration_s = 1e12"),
            "duration_s: in the run (controller off, hs_m 1.5, tp_s 8.0, heading_deg 120.0, seed "
            "2): [time].stop: 1000000000000.0 s is longer than the 1e+06 s a run may last",
        ),
        (
            ('"tension_law"]', '{mode = "tension_law", params = {K = -1.0}}]'),
            "controllers #2 (tension_law): in the run (controller tension_law, hs_m 1.5, tp_s "
            "8.0, heading_deg 120.0, seed 2): [controller.params].K: -1 is outside [0, 1e+09] "
            "(MtapsController's range)",
        ),
    ],
)
def test_a_value_a_run_would_refuse_is_named_by_its_spec_key_at_load(
    tmp_path, fmu_dir, change, expected
):
    """Before: each such run failed on its own (exit 1), hs_m = 1e300 blamed on the
    results-folder name its run was given; now one problem at load, by the spec's key."""
    found = problems(write(tmp_path, SPEC.replace(*change)), fmu_dir)
    assert found == [expected], found


def test_a_base_scenario_problem_names_the_base(tmp_path, fmu_dir):
    base = BASE.replace('config = "rig"', 'config = "rig"\nfoo = 3')
    assert problems(write(tmp_path, base=base), fmu_dir) == [
        f"base: {tmp_path / 'base.toml'}: [plant].foo: unknown key (known: config, initial, "
        "params, payload, suspension, taglines)"
    ]


def test_a_raos_file_the_runs_refuse_names_sea_raos(tmp_path, fmu_dir):
    rows = [f"{0.1 + i * 1e-3:.4f},roll,{i * 0.5:.1f},0.1,0" for i in range(1, 700)]
    (tmp_path / "r.csv").write_text("frequency_rad_s,dof,heading_deg,amplitude,phase_deg\n"
                                    + "\n".join(rows) + "\n")  # fmt: skip
    found = problems(write(tmp_path, SPEC + 'raos = "r.csv"\n'), fmu_dir)
    assert found[0].startswith("[sea].raos: in the run (controller off, hs_m 1.5") and found[
        0
    ].endswith("r.csv: 699 frequencies; ShipMotion takes at most 64 (resample the table)")


def test_run_names_are_plain_names_whatever_the_values():
    spec = ops.Spec(
        path=Path("s.toml"), name="s", base=Path("b.toml"), base_raw={}, duration_s=1.0,
        window_s=1.0, hs_m=(1e20,), tp_s=(1e-7,), heading_deg=(None,), seeds=(1,),
        controllers=(ops.Controller("off", "off"),), criteria=(), sea="jonswap", sea_fields={},
    )  # fmt: skip
    from orchestrator.scenario.checks import NAME_RE

    name = op.run_name(spec, op.plan(spec)[0])
    assert name == "s-off-hs1e20-tp1e-07-s1" and NAME_RE.fullmatch(name)


def cli(argv: list[str]) -> int:
    from orchestrator.operability.cli import add_parser

    parser = argparse.ArgumentParser(prog="mtaps")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_the_command_refuses_before_making_anything(tmp_path, fmu_dir):
    path = write(tmp_path, SPEC.replace("[1.5, 3.0]", "[1.5, 1e300]"))
    out = tmp_path / "out"
    with pytest.raises(UsageError, match=r"\[grid\].hs_m: in the run") as err:
        cli(["operability", str(path), "--out", str(out), "--fmus", str(fmu_dir)])
    assert str(err.value).count("\n") == 1 and not out.exists()
    (tmp_path / "file").write_text("")
    with pytest.raises(UsageError, match="cannot create it: Not a directory"):
        cli(["operability", str(write(tmp_path)), "--out", str(tmp_path / "file" / "o"),
             "--fmus", str(fmu_dir)])  # fmt: skip
    with pytest.raises(UsageError, match=r"--workers must be in \[1, 256\], got 100000"):
        cli(["operability", str(path), "--out", str(out), "--workers", "100000"])


def test_a_study_leaves_nothing_in_the_temp_folder(tmp_path, fmu_dir):
    """One 2 s run on a LocalCluster, TMPDIR a fresh folder: empty afterwards (the cluster's
    dask-scratch-space folder stayed behind before)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    text = SPEC.replace("duration_s = 20.0", "duration_s = 2.0").replace('"off", ', "")
    text = text.replace("[1.5, 3.0]", "[1.5]").replace("[8.0, 10.0]", "[8.0]")
    path = write(tmp_path, text.replace("count = 2", "count = 1"))
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmp)}
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", "operability", str(path), "--out",
         str(tmp_path / "out"), "--fmus", str(fmu_dir), "--workers", "1"],
        capture_output=True, text=True, cwd=REPO, env=env, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1 of 1 runs completed" in proc.stdout
    assert sorted(p.name for p in tmp.iterdir()) == []
