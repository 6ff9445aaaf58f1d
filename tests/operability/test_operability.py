"""mtaps operability on a tiny grid (2 Hs x 2 Tp, 2 seeds, 20 s runs) on a Dask LocalCluster
and on a scheduler and workers this test starts: tables, verdicts, determinism, a failed
run among good ones, resume."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_OK, UsageError
from orchestrator.operability import spec as ops
from orchestrator.operability import study as op

REPO = Path(__file__).resolve().parents[2]

BASE = """
name = "base"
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

SPEC = """
name = "tiny"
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
[statistics]
mpm_min_crossings = 2
{criteria}
"""

#: criterion 1 must pass everywhere, criterion 2 must fail everywhere
CRITERIA = """
[[criteria]]
metric = "mpm_inertial_deg.theta2"
statistic = "p90"
max = 90.0
[[criteria]]
metric = "angles_inertial_deg.theta2.max_abs"
statistic = "max"
max = 0.001
"""


def write_spec(folder: Path, criteria: str = CRITERIA, name: str = "tiny.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    (folder / name).write_text(SPEC.format(criteria=criteria))
    return folder / name


def runs_table(out: Path) -> pd.DataFrame:
    fmt = op.table_format()
    if fmt == "parquet":
        return pd.read_parquet(out / "runs.parquet")
    return pd.read_csv(out / "runs.csv", keep_default_na=False, na_values=[""])


@pytest.fixture(scope="module")
def study(tmp_path_factory, fmu_dir):
    folder = tmp_path_factory.mktemp("operability")
    spec = ops.load_spec(write_spec(folder))
    result = op.run_study(
        spec, folder / "out", fmu_dir, op.StudyOptions(workers=2, show_progress=False)
    )
    return spec, result, folder


def test_tiny_grid_on_a_local_cluster(study):
    spec, result, folder = study
    out = folder / "out"
    assert result.executed == 16 and result.skipped == 0 and not result.failed
    table = runs_table(out)
    assert len(table) == 16 and (table["error"].isna() | table["error"].eq("")).all()
    assert sorted(set(zip(table["hs_m"], table["tp_s"], strict=True))) == [
        (1.5, 8.0), (1.5, 10.0), (3.0, 8.0), (3.0, 10.0)
    ]  # fmt: skip
    assert table["mpm_inertial_deg.theta2"].notna().all()
    # without taglines the tagline statistics do not exist; with them they do
    off, law = table[table["controller"] == "off"], table[table["controller"] == "tension_law"]
    assert off["slack_fraction"].isna().all() and law["slack_fraction"].notna().all()
    assert law["tension_min_N"].gt(0).all() and law["band_edge_fraction"].between(0, 1).all()
    # the seed reaches the run (another sea) and Hs the motion
    first = off[(off["hs_m"] == 1.5) & (off["tp_s"] == 10.0)]
    assert first["mpm_inertial_deg.theta2"].nunique() == 2
    cells = {(c["controller"], c["hs_m"], c["tp_s"]): c for c in result.cells}
    assert len(cells) == 8
    for tp in spec.tp_s:
        small = cells[("off", 1.5, tp)]["criterion_1"]
        assert cells[("off", 3.0, tp)]["criterion_1"] > small > 0
    # the criterion that must pass passes, the one that must fail fails: every cell fails
    assert {c["criterion_1_pass"] for c in result.cells} == {"pass"}
    assert {c["criterion_2_pass"] for c in result.cells} == {"fail"}
    assert {c["verdict"] for c in result.cells} == {"fail"}
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 8 and set(summary["verdict"]) == {"fail"}
    stats = pd.read_csv(out / "cell_stats.csv")
    row = stats[(stats["metric"] == "mpm_inertial_deg.theta2") & (stats["controller"] == "off")]
    assert len(row) == 4 and (row["p90"] <= row["max"] + 1e-12).all() and (row["n"] == 2).all()
    for c in spec.controllers:
        assert result.files[f"diagram_{c.name}"].stat().st_size > 5_000
    legend = json.loads((out / "criteria.json").read_text())
    assert legend["criteria"]["criterion_2"].startswith("max(angles_inertial_deg.theta2")


def test_new_criteria_reuse_the_finished_runs(study, fmu_dir):
    """Criteria are judged on the records: a spec with other criteria runs nothing again."""
    _, first, folder = study
    criteria = CRITERIA.replace("max = 0.001", "max = 90.0")
    spec = ops.load_spec(write_spec(folder, criteria, "tiny_lenient.toml"))
    result = op.run_study(
        spec, folder / "out", fmu_dir, op.StudyOptions(workers=1, show_progress=False)
    )
    assert result.executed == 0 and result.skipped == 16
    assert {c["verdict"] for c in result.cells} == {"pass"}
    assert [r["mpm_deg.theta1"] for r in result.runs] == [r["mpm_deg.theta1"] for r in first.runs]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_the_runs_table_in_either_format_holds_the_same_runs(
    study, fmu_dir, tmp_path, fmt, monkeypatch
):
    """runs.parquet with pyarrow (mtaps[dist]), runs.csv without: the same rows either way."""
    if fmt == "parquet":
        pytest.importorskip("pyarrow")
    spec, first, folder = study
    out = tmp_path / fmt
    shutil.copytree(folder / "out" / "runs", out / "runs")  # judged again, nothing run
    monkeypatch.setattr(op, "table_format", lambda: fmt)
    result = op.run_study(spec, out, fmu_dir, op.StudyOptions(workers=1, show_progress=False))
    assert result.executed == 0 and result.skipped == 16
    assert (out / f"runs.{fmt}").is_file() and not (
        out / f"runs.{'csv' if fmt == 'parquet' else 'parquet'}"
    ).exists()
    table = runs_table(out)
    assert len(table) == 16
    ref = sorted(r["mpm_inertial_deg.theta2"] for r in first.runs)
    assert sorted(table["mpm_inertial_deg.theta2"]) == pytest.approx(ref, rel=1e-12, abs=0)


def test_same_spec_gives_the_same_table(study, fmu_dir):
    spec, _, folder = study
    again = op.run_study(
        spec, folder / "again", fmu_dir, op.StudyOptions(workers=2, show_progress=False)
    )
    assert again.executed == 16
    pd.testing.assert_frame_equal(runs_table(folder / "out"), runs_table(folder / "again"))


def test_on_a_scheduler_the_test_starts(study, tmp_path, fmu_dir):
    """`dask scheduler` and `dask worker` processes: the same runs, the same numbers."""
    spec, local, _ = study
    dask = Path(sys.executable).parent / "dask"
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    common = dict(cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen(
        [str(dask), "scheduler", "--scheduler-file", str(sched_file), "--port", "0",
         "--no-dashboard"], **common,
    )  # fmt: skip
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        worker = subprocess.Popen(
            [str(dask), "worker", address, "--nworkers", "2", "--nthreads", "1",
             "--no-dashboard"], **common,
        )  # fmt: skip
        one = dataclasses.replace(spec, controllers=spec.controllers[1:])  # tension_law
        result = op.run_study(
            one, tmp_path / "out", fmu_dir, op.StudyOptions(scheduler=address, show_progress=False)
        )
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=30)
    assert result.executed == 8 and not result.failed
    mine = {r["key"]: r for r in result.runs}
    theirs = {r["key"]: r for r in local.runs if r["controller"] == "tension_law"}
    assert mine.keys() == theirs.keys()
    for key, r in mine.items():
        assert r["mpm_inertial_deg.theta2"] == theirs[key]["mpm_inertial_deg.theta2"]
        assert r["slack_fraction"] == theirs[key]["slack_fraction"]


def test_a_failed_run_is_reported_and_the_others_complete_then_resume(tmp_path, fmu_dir):
    spec = ops.load_spec(write_spec(tmp_path))
    bad = dataclasses.replace(
        spec, controllers=spec.controllers[1:], hs_m=(1.5,), tp_s=(8.0, -1.0)
    )  # a period the scenario refuses: one cell of two
    result = op.run_study(
        bad, tmp_path / "out", fmu_dir, op.StudyOptions(workers=2, show_progress=False)
    )
    assert result.executed == 4 and len(result.failed) == 2
    for r in result.failed:
        assert r["tp_s"] == -1.0 and "[ship].tp_s: must be > 0" in r["error"]
        assert math.isnan(r.get("mpm_deg.theta1", math.nan))
    good = [r for r in result.runs if not r["error"]]
    assert len(good) == 2 and all(r["tp_s"] == 8.0 for r in good)
    cells = {c["tp_s"]: c for c in result.cells}
    assert cells[-1.0]["verdict"] == "fail" and "2 of 2 runs failed" in cells[-1.0]["reasons"]
    # again: the finished runs are skipped, the failed ones run again
    again = op.run_study(
        bad, tmp_path / "out", fmu_dir, op.StudyOptions(workers=1, show_progress=False)
    )
    assert (again.executed, again.skipped) == (2, 2)
    # an interrupted study (one record missing) runs only what is missing
    good_key = good[0]["key"]
    (tmp_path / "out" / "runs" / f"{good_key}.json").unlink()
    fixed = dataclasses.replace(bad, tp_s=(8.0,))
    resumed = op.run_study(
        fixed, tmp_path / "out", fmu_dir, op.StudyOptions(workers=1, show_progress=False)
    )
    assert (resumed.executed, resumed.skipped) == (1, 1) and not resumed.failed


def cli(argv: list[str]) -> int:
    from orchestrator.operability.cli import add_parser

    parser = argparse.ArgumentParser(prog="mtaps")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_prints_the_grid_and_exits_by_the_runs(study, capsys, fmu_dir):
    _, _, folder = study
    code = cli(["operability", str(folder / "tiny.toml"), "--out", str(folder / "out"),
                "--fmus", str(fmu_dir)])  # fmt: skip
    text = capsys.readouterr().out
    assert code == EXIT_OK
    assert "16 of 16 runs completed (0 run now, 16 finished before); 0 of 8 cells pass" in text
    assert "criterion 2: max(angles_inertial_deg.theta2.max_abs) <= 0.001" in text
    assert "Hs\\Tp" in text and "FAIL" in text and "operability_off.png" in text
    assert EXIT_CHECK_FAILED == 1


def test_a_bad_spec_names_every_problem(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "bad.toml").write_text(
        'base = "base.toml"\ncolour = 1\nduration_s = -5\ncontrollers = ["off", "fuzzy"]\n'
        "[grid]\nhs_m = [1.0, -2.0]\ntp_s = []\n[seeds]\ncount = 0\n"
        '[sea]\nspectrum = "jonswap"\nroll_deg_per_m = 1.0\n'
        '[[criteria]]\nmetric = "mpm_deg.theta9"\nstatistic = "p95"\n'
    )
    with pytest.raises(ops.OperabilityError) as err:
        ops.load_spec(tmp_path / "bad.toml")
    text = str(err.value)
    for expected in (
        "colour: unknown key",
        "duration_s: must be > 0",
        "controllers #2: mode: must be one of",
        "[grid].hs_m: every value must be >= 0, got -2",
        "[grid].tp_s: must be a list",
        "[grid].heading_deg: required for an irregular sea",
        "[seeds].count: must be an integer >= 1",
        "[sea].roll_deg_per_m: unknown key",
        "[[criteria]] #1: metric: 'mpm_deg.theta9' is not a per-run metric",
        "[[criteria]] #1: statistic: must be one of",
        "[[criteria]] #1: needs max and/or min",
    ):
        assert expected in text, expected
    assert all(line.startswith(str(tmp_path / "bad.toml")) for line in text.splitlines())
    with pytest.raises(UsageError, match="invalid operability spec"):
        cli(["operability", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "o")])


def test_each_run_states_its_sea_in_ship(tmp_path, fmu_dir):
    """spectrum = "jonswap": each run's [ship] is the sea state (the base's preset goes) and
    parses as a scenario; every run has its own record key."""
    from orchestrator.scenario.reader import parse_scenario

    spec_file = write_spec(tmp_path)
    text = spec_file.read_text().replace("heading_deg = 120.0\n", "gamma = 2.0\n")
    text = text.replace("tp_s = [8.0, 10.0]", "tp_s = [8.0, 10.0]\nheading_deg = [90.0, 180.0]")
    spec_file.write_text(text)
    spec = ops.load_spec(spec_file)
    runs = op.plan(spec)
    assert len(runs) == 2 * 2 * 2 * 2 * 2
    raw = op.scenario_for(spec, runs[-1])
    assert raw["ship"] == {
        "spectrum": "jonswap", "hs_m": 3.0, "tp_s": 10.0, "heading_deg": 180.0, "seed": 2,
        "gamma": 2.0,
    }  # fmt: skip
    assert raw["time"]["stop"] == 20.0 and raw["controller"]["mode"] == "tension_law"
    sc = parse_scenario(raw, spec.base, fmu_dir)
    assert sc.ship["hs"] == 3.0 and sc.ship["seed"] == 2 and sc.ship["gamma"] == 2.0
    keys = {op.run_key(spec, r) for r in runs}
    assert len(keys) == len(runs)  # every run its own record


def test_the_regular_stand_in_maps_hs_and_tp_to_the_regular_motion(tmp_path):
    spec_file = write_spec(tmp_path)
    spec_file.write_text(
        spec_file.read_text().replace(
            'spectrum = "jonswap"\nheading_deg = 120.0\n',
            'spectrum = "regular"\nroll_deg_per_m = 2.0\npitch_deg_per_m = 1.5\n'
            "pitch_period_ratio = 1.5\n",
        )
    )
    spec = ops.load_spec(spec_file)
    run = op.plan(spec)[-1]  # tension_law, Hs 3, Tp 10, seed 2
    ship = op.scenario_for(spec, run)["ship"]
    roll_phase, pitch_phase = op.regular_phases_deg(2)
    assert ship == {
        "preset": "rig_condition_1", "roll_amplitude_deg": 6.0, "roll_period": 10.0,
        "roll_phase_deg": roll_phase, "pitch_amplitude_deg": 4.5, "pitch_period": 15.0,
        "pitch_phase_deg": pitch_phase,
    }  # fmt: skip
    assert op.regular_phases_deg(1) != (roll_phase, pitch_phase)
