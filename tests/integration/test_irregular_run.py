"""`mtaps run` of an irregular sea end to end: 20 s rig runs with ShipMotion's
default RAO and with the example raos.csv; the same seed gives the same ship motion bit for
bit, another seed another motion; the tabulated default RAO moves the ship as the default
does; the manifest records the sea as stated and the raos.csv's sha256."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.cli import main

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "scenarios" / "raos" / "example_crane_vessel.csv"
SHIP = ["ship.roll", "ship.roll_dot", "ship.roll_ddot", "ship.pitch", "ship.pitch_dot",
        "ship.pitch_ddot", "ship.heave", "ship.heave_dot", "ship.heave_ddot"]  # fmt: skip

SCENARIO = """name = "{name}"
[time]
stop = 20.0
step = 0.01
[evaluation]
window_s = 10.0
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[ship]
spectrum = "jonswap"
hs_m = 2.5
tp_s = 10.0
heading_deg = 120.0
seed = {seed}
{extra}
[controller]
mode = "tension_law"
"""


def _run(tmp_path: Path, fmu_dir: Path, name: str, seed: int, extra: str = "") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(SCENARIO.format(name=name, seed=seed, extra=extra))
    out = tmp_path / "out" / name
    code = main(["run", str(path), "--out", str(out), "--fmus", str(fmu_dir), "--quiet"])
    assert code == 0
    return out


def _ship(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "timeseries.csv")[SHIP]


def _manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def _example_table() -> str:
    """scenarios/raos/make_example.py's table for the current ShipMotion spec (what
    example_crane_vessel.csv holds when it is up to date)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_example", EXAMPLE.with_name("make_example.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.table_text()


@pytest.fixture(scope="module")
def runs(tmp_path_factory, fmu_dir) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("irregular")
    (tmp / "vessel.csv").write_text(_example_table())
    return {
        "seed1": _run(tmp, fmu_dir, "seed1", 1),
        "seed1_again": _run(tmp, fmu_dir, "seed1_again", 1),
        "seed2": _run(tmp, fmu_dir, "seed2", 2),
        "table": _run(tmp, fmu_dir, "table", 1, 'raos = "vessel.csv"'),
    }


def test_the_runs_complete_with_the_ship_moving(runs):
    for name, out in runs.items():
        m = _manifest(out)
        assert m["completed"] and m["steps_done"] == 2000, name
        ship = _ship(out)
        assert len(ship) == 2001 and np.isfinite(ship.to_numpy()).all()
        # an irregular sea of Hs 2.5 m moves the ship (0.5-2 deg rms roll over a 20 s record)
        assert np.degrees(ship["ship.roll"].std()) > 0.2, name
        assert ship["ship.heave"].std() > 0.05, name
        assert (out / "metrics.json").is_file()


def test_the_same_seed_gives_the_same_motion_bit_for_bit_and_another_seed_another(runs):
    a, again, b = (_ship(runs[k]) for k in ("seed1", "seed1_again", "seed2"))
    pd.testing.assert_frame_equal(a, again, check_exact=True)
    for column in SHIP:
        assert not np.allclose(a[column], b[column]), column


def test_the_tabulated_default_rao_moves_the_ship_as_the_default_does(runs):
    """make_example.py's table is the default RAO tabulated (at heading 120 deg exactly):
    driven by it, ShipMotion gives the default's motion up to the table's linear
    interpolation in frequency (measured on this record: roll 2.8 %, pitch 0.9 %, heave 1.5 %
    of the rms; 1.5, 0.8 and 1.4 % over 20 min)."""
    default, table = _ship(runs["seed1"]), _ship(runs["table"])
    for column in ("ship.roll", "ship.pitch", "ship.heave"):
        rms = float(np.sqrt(np.mean(default[column] ** 2)))
        diff = float(np.sqrt(np.mean((default[column] - table[column]) ** 2)))
        assert diff < 0.05 * rms, (column, diff / rms)


def test_the_manifest_records_the_sea_and_the_raos_sha256(runs, ship_fmu):
    from fmpy import read_model_description

    n = next(
        int(v.start)
        for v in read_model_description(str(ship_fmu)).modelVariables
        if v.name == "n_components"
    )
    m = _manifest(runs["seed2"])
    assert m["sea"] == {
        "spectrum": "jonswap",
        "hs_m": 2.5,
        "tp_s": 10.0,
        "gamma": 1.0,
        "gamma_from": "DNV-RP-C205 3.5.5.5",
        "heading_deg": 120.0,
        "seed": 2,
        "n_components": n,
        "raos": None,
    }
    table = _manifest(runs["table"])["sea"]["raos"]
    assert table["sha256"] == hashlib.sha256(Path(table["path"]).read_bytes()).hexdigest()
    assert table["sha256"] == hashlib.sha256(_example_table().encode()).hexdigest()
    assert Path(table["path"]).name == "vessel.csv" and Path(table["path"]).is_absolute()
    assert (
        _manifest(runs["table"])["scenario_sha256"] != _manifest(runs["seed1"])["scenario_sha256"]
    )


def test_a_regular_run_records_no_sea(tmp_path, fmu_dir):
    path = tmp_path / "regular.toml"
    text = SCENARIO.format(name="regular", seed=0, extra="")
    ship = text[text.index("[ship]") : text.index("[controller]")]
    path.write_text(text.replace(ship, '[ship]\npreset = "rig_condition_1"\n').replace(
        "stop = 20.0", "stop = 1.0").replace("window_s = 10.0", "window_s = 1.0"))  # fmt: skip
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--fmus", str(fmu_dir), "--quiet"]) == 0
    assert _manifest(out)["sea"] is None
    assert float(pd.read_csv(out / "timeseries.csv")["ship.heave"].abs().max()) == 0.0
