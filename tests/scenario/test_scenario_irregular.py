"""[ship] spectrum = ...: an irregular sea in a scenario file becomes ShipMotion's parameters
(SI), its relations with the regular sea are refused, a raos.csv is read relative to the
scenario, and the regular sea is exactly what it was before."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.scenario.checks import dnv_gamma
from orchestrator.scenario.reader import ScenarioError, load_scenario
from tests.scenario.test_scenario_properties import VALUES, toml_value

DEG = math.pi / 180.0
REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "scenarios" / "raos" / "example_crane_vessel.csv"

RIG = """
[time]
stop = 1.0
step = 0.01
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[controller]
mode = "tension_law"
[ship]
{ship}
"""
SEA = 'spectrum = "jonswap"\nhs_m = 2.0\ntp_s = 8.0\nheading_deg = 90.0\n'


def load(tmp_path: Path, fmu_dir: Path, ship: str):
    path = tmp_path / "s.toml"
    path.write_text(RIG.format(ship=ship))
    return load_scenario(path, fmu_dir)


def problems(tmp_path: Path, fmu_dir: Path, ship: str) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        load(tmp_path, fmu_dir, ship)
    return err.value.problems


# ---- the regular sea is unchanged ---------------------------------------------------------

#: The paper's regular motions (sections 4 and 5.2) as (roll deg, roll period s, pitch deg,
#: pitch period s), written out here rather than read from system.SHIP_PRESETS.
PAPER_MOTIONS = {
    "calm": (0.0, 10.0, 0.0, 10.0),
    "sea_state_4": (6.0, 13.0, 1.5, 6.0),
    "sea_state_5": (9.0, 14.0, 2.5, 6.0),
    "rig_condition_1": (4.0, 6.0, 3.0, 10.0),
    "rig_condition_2": (6.0, 8.0, 4.0, 12.0),
}


def _regular(preset: str) -> dict[str, float]:
    roll, roll_t, pitch, pitch_t = PAPER_MOTIONS[preset]
    return {
        "roll_amplitude": roll * (math.pi / 180.0),
        "roll_period": roll_t,
        "pitch_amplitude": pitch * (math.pi / 180.0),
        "pitch_period": pitch_t,
    }


def test_every_shipped_regular_scenario_gives_the_ship_it_gave_before(fmu_dir):
    """The same ShipMotion parameters as before the irregular sea existed (no sea, heave or RAO
    key), and the same scenario digest (the canonical JSON of its tables, as before)."""
    paths = sorted((REPO / "scenarios" / "paper").glob("*.toml"))
    paths += sorted((REPO / "scenarios" / "rig").glob("*.toml"))
    assert len(paths) >= 20
    for path in paths:
        raw = tomllib.loads(path.read_text())
        sc = load_scenario(path, fmu_dir)
        assert sc.ship == _regular(raw["ship"]["preset"]), path.name
        assert sc.sea is None
        content = raw
        if "params_file" in raw.get("controller", {}):
            design = tomllib.loads((path.parent / raw["controller"]["params_file"]).read_text())
            content = {"scenario": raw, "params_file": {k: float(v) for k, v in design.items()}}
        digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode())
        assert sc.digest() == digest.hexdigest(), path.name


def test_regular_fields_over_a_preset_are_as_before(tmp_path, fmu_dir):
    sc = load(
        tmp_path, fmu_dir, 'preset = "sea_state_5"\nroll_phase_deg = 30.0\npitch_period = 7.0'
    )
    assert sc.ship == {**_regular("sea_state_5"), "roll_phase": 30.0 * (math.pi / 180.0),
                       "pitch_period": 7.0}  # fmt: skip
    assert load(tmp_path, fmu_dir, "").ship == _regular("calm")


# ---- the irregular sea --------------------------------------------------------------------


def test_dnv_gamma():
    """DNV-RP-C205 3.5.5.5 (the rule as netsse's JONSWAP_DNV and the jonswap crate apply it:
    Hs 2.5 m, Tp 7 s gives 1.932)."""
    assert dnv_gamma(2.5, 7.0) == pytest.approx(1.932, abs=5e-4)
    assert dnv_gamma(4.0, 7.2) == 5.0  # Tp / sqrt(Hs) = 3.6
    assert dnv_gamma(4.0, 7.0) == 5.0
    assert dnv_gamma(4.0, 10.0) == 1.0  # = 5
    assert dnv_gamma(4.0, 9.999999) == pytest.approx(1.0, abs=1e-5)  # continuous at 5
    assert dnv_gamma(4.0, 7.2000001) == pytest.approx(math.exp(5.75 - 1.15 * 3.6))
    assert dnv_gamma(0.0, 8.0) == 1.0  # a flat sea


def test_an_irregular_sea_gives_shipmotions_parameters_in_si(tmp_path, fmu_dir, ship_fmu):
    from fmpy import read_model_description

    sc = load(tmp_path, fmu_dir, 'spectrum = "jonswap"\nhs_m = 2.5\ntp_s = 7.0\n'
              "heading_deg = 135.0\nseed = 42\nn_components = 300\n")  # fmt: skip
    assert sc.ship == {
        "sea": 1,
        "hs": 2.5,
        "tp": 7.0,
        "gamma": pytest.approx(1.932, abs=5e-4),
        "heading": 135.0 * math.pi / 180.0,
        "seed": 42,
        "n_components": 300,
        "rao_n": 0,
    }
    assert sc.sea == {
        "spectrum": "jonswap", "hs_m": 2.5, "tp_s": 7.0, "gamma": sc.ship["gamma"],
        "gamma_from": "DNV-RP-C205 3.5.5.5", "heading_deg": 135.0, "seed": 42,
        "n_components": 300, "raos": None,
    }  # fmt: skip
    md = read_model_description(str(ship_fmu))
    types = {v.name: v.type for v in md.modelVariables if v.causality == "parameter"}
    assert set(sc.ship) <= set(types)
    assert {k for k, t in types.items() if t == "Integer"} >= {"sea", "seed", "n_components",
                                                               "rao_n"}  # fmt: skip


def test_left_out_seed_and_components_are_the_fmus_defaults_made_explicit(
    tmp_path, fmu_dir, ship_fmu
):
    from fmpy import read_model_description

    starts = {v.name: v.start for v in read_model_description(str(ship_fmu)).modelVariables}
    sc = load(tmp_path, fmu_dir, SEA)
    assert sc.ship["seed"] == int(starts["seed"]) == sc.sea["seed"]
    assert sc.ship["n_components"] == int(starts["n_components"]) == sc.sea["n_components"]


def _with_starts(src: Path, dst: Path, starts: dict[str, str]) -> Path:
    """A copy of the ShipMotion FMU whose modelDescription declares other start values: a
    user's own build with other defaults (the binary is the shipped one)."""
    import re
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for name, start in starts.items():
                    pattern = rf'(name="{name}".*?start=")[^"]*(")'
                    text, n = re.subn(pattern, rf"\g<1>{start}\g<2>", text, count=1, flags=re.S)
                    assert n == 1, name
                data = text.encode()
            zout.writestr(item, data)
    return dst


def test_a_left_out_seed_is_the_named_ship_fmus_own_default(tmp_path, fmu_dir, ship_fmu):
    """A scenario naming a ShipMotion FMU whose seed start is not the shipped 1 gets that
    FMU's seed, recorded for the manifest, not a value of the reader's own."""
    _with_starts(ship_fmu, tmp_path / "OtherSeed.fmu", {"seed": "7", "n_components": "64"})
    sc = load(tmp_path, fmu_dir, SEA + 'fmu = "OtherSeed.fmu"\n')
    assert sc.ship["seed"] == 7 == sc.sea["seed"]
    assert sc.ship["n_components"] == 64 == sc.sea["n_components"]


def test_pierson_moskowitz_is_gamma_1_and_a_given_gamma_is_kept(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, SEA.replace("jonswap", "pierson_moskowitz"))
    assert sc.ship["gamma"] == 1.0 and sc.sea["gamma_from"] == "pierson_moskowitz"
    sc = load(tmp_path, fmu_dir, SEA + "gamma = 3.3\n")
    assert sc.ship["gamma"] == 3.3 and sc.sea["gamma_from"] == "given"
    # a steep sea, where DNV's rule would give more than 1 (Tp / sqrt(Hs) = 4: exp(5.75 - 4.6)
    # = 3.158): Pierson-Moskowitz is still 1, JONSWAP takes the rule
    steep = SEA.replace("hs_m = 2.0", "hs_m = 4.0")
    sc = load(tmp_path, fmu_dir, steep.replace("jonswap", "pierson_moskowitz"))
    assert sc.ship["gamma"] == 1.0
    sc = load(tmp_path, fmu_dir, steep)
    assert sc.ship["gamma"] == pytest.approx(math.exp(5.75 - 1.15 * 4.0), rel=1e-12)
    assert sc.sea["gamma_from"] == "DNV-RP-C205 3.5.5.5"


@pytest.mark.parametrize(
    "ship,key,message",
    [
        (SEA + 'preset = "sea_state_4"\n', "preset", "a preset is a regular sea"),
        (SEA + "pitch_amplitude_deg = 1.0\n", "pitch_amplitude_deg", "a regular-sea field"),
        ("seed = 3\n", "seed", "belongs to an irregular sea"),
        ('raos = "x.csv"\n', "raos", "belongs to an irregular sea"),
        (SEA.replace("2.0", "-0.5"), "hs_m", "must be >= 0"),
        (SEA.replace("8.0", "0.0"), "tp_s", "must be > 0"),
        (SEA.replace("8.0", "50.0"), "tp_s", "50 is outside [1, 40] (ShipMotion's range)"),
        (SEA + "gamma = 0.5\n", "gamma", "must be in [1, 10], got 0.5"),
        (SEA + 'gamma = "high"\n', "gamma", "must be a number"),
        (SEA.replace("90.0", "-10.0"), "heading_deg", "must be in [0, 360) deg"),
        (SEA.replace("heading_deg = 90.0\n", ""), "heading_deg", "required"),
        (SEA.replace("hs_m = 2.0\n", ""), "hs_m", "required"),
        (SEA + "seed = -1\n", "seed", "must be an integer >= 0"),
        (
            SEA + "seed = 2147483648\n",
            "seed",
            "2147483648 is outside [0, 2147483647] (ShipMotion's",
        ),
        (SEA + "n_components = 0\n", "n_components", "must be an integer >= 1"),
        (SEA + "n_components = 1025\n", "n_components", "[1, 1024]"),
        (SEA + 'raos = ""\n', "raos", "must name a raos.csv file"),
        (SEA + "whatever = 1\n", "whatever", "unknown key"),
    ],
)
def test_a_bad_irregular_field_is_one_problem_naming_its_key(tmp_path, fmu_dir, ship, key, message):
    [problem] = problems(tmp_path, fmu_dir, ship)
    assert problem.startswith(f"[ship].{key}: ") and message in problem, problem


def test_every_problem_of_the_sea_at_once(tmp_path, fmu_dir):
    found = problems(
        tmp_path, fmu_dir,
        'spectrum = "jonswap"\npreset = "calm"\nhs_m = -1.0\ntp_s = 0.0\nheading_deg = 400.0\n'
        "gamma = 20.0\nseed = 0.5\n",
    )  # fmt: skip
    keys = [p.split(":")[0] for p in found]
    assert keys == [f"[ship].{k}" for k in
                    ("preset", "hs_m", "tp_s", "heading_deg", "gamma", "seed")]  # fmt: skip


# ---- raos.csv --------------------------------------------------------------------------------


def test_a_raos_csv_relative_to_the_scenario_gives_the_tabulated_rao(tmp_path, fmu_dir):
    from orchestrator.scenario.raos import read_raos

    (tmp_path / "vessel").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "vessel" / "raos.csv")
    sc = load(tmp_path, fmu_dir, SEA.replace("90.0", "135.0") + 'raos = "vessel/raos.csv"\n')
    table = read_raos(EXAMPLE)
    assert sc.ship["rao_n"] == table.n_frequencies
    assert {k: v for k, v in sc.ship.items() if k.startswith("rao_")} == table.fmu_parameters(
        135.0 * DEG
    )
    assert sc.sea["raos"] == {
        "path": str(tmp_path / "vessel" / "raos.csv"),
        "sha256": hashlib.sha256(EXAMPLE.read_bytes()).hexdigest(),
    }
    # the table's content is part of the scenario's digest
    before = sc.digest()
    text = (tmp_path / "vessel" / "raos.csv").read_text()
    (tmp_path / "vessel" / "raos.csv").write_text(
        text.replace("0.1500,roll,0,0,", "0.1500,roll,0,1e-9,")
    )
    assert (
        load(
            tmp_path, fmu_dir, SEA.replace("90.0", "135.0") + 'raos = "vessel/raos.csv"\n'
        ).digest()
        != before
    )


def test_a_bad_raos_csv_is_named_under_raos_with_its_file_and_line(tmp_path, fmu_dir):
    text = EXAMPLE.read_text().replace("0.2000,pitch,0,", "0.2000,pitch,0,-", 1)
    line = next(n for n, t in enumerate(text.splitlines(), 1) if "0.2000,pitch,0,-" in t)
    (tmp_path / "raos.csv").write_text(text)
    [problem] = problems(tmp_path, fmu_dir, SEA + 'raos = "raos.csv"\n')
    assert problem.startswith(f"[ship].raos: {tmp_path / 'raos.csv'}:{line}: amplitude_deg_per_m")


def test_a_raos_csv_must_cover_the_sea(tmp_path, fmu_dir):
    shutil.copy(EXAMPLE, tmp_path / "raos.csv")  # 0.15-2.94 rad/s
    load(tmp_path, fmu_dir, SEA.replace("8.0", "6.5") + 'raos = "raos.csv"\n')  # 3 wp = 2.90
    [problem] = problems(tmp_path, fmu_dir, SEA.replace("8.0", "6.0") + 'raos = "raos.csv"\n')
    assert problem == (  # 0.5 and 3 x 2 pi / 6 s
        f"[ship].raos: {tmp_path / 'raos.csv'}: its frequencies 0.15-2.94 rad/s do not cover the "
        "sea's band (0.5-3 x 2 pi / tp_s) 0.5236-3.142 rad/s (add rows up to 3.142 rad/s)"
    )


def test_gamma_beside_pierson_moskowitz_is_one_problem_whatever_its_value(tmp_path, fmu_dir):
    """gamma is refused beside Pierson-Moskowitz and not read further: an out-of-range gamma
    there is the same one problem, not a second one about its range."""
    pm = SEA.replace("jonswap", "pierson_moskowitz")
    for gamma in ("3.3", "0.5"):
        assert problems(tmp_path, fmu_dir, pm + f"gamma = {gamma}\n") == [
            "[ship].gamma: Pierson-Moskowitz is JONSWAP with gamma = 1: remove gamma, or use "
            "spectrum = 'jonswap'"
        ]


# ---- wide inputs: accepted and set up by the FMU, or named ---------------------------------

SEA_FIELDS = ["spectrum", "hs_m", "tp_s", "gamma", "heading_deg", "seed", "n_components", "raos"]
SEA_VALUES = VALUES | st.sampled_from(
    ["jonswap", "pierson_moskowitz", "raos.csv", 0, 1, 359.99, 360, 1024, 1025, 2**31, 1.0, 10.0]
)
SHIP_DEFAULTS = {"spectrum": '"jonswap"', "hs_m": "2.0", "tp_s": "8.0", "heading_deg": "90.0"}


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    values=st.dictionaries(st.sampled_from(SEA_FIELDS), SEA_VALUES, min_size=1, max_size=3),
    drop=st.sets(st.sampled_from(sorted(SHIP_DEFAULTS)), max_size=1),
)
def test_any_sea_field_values_are_set_up_by_the_fmu_or_named(tmp_path, fmu_dir, values, drop):
    """Up to three [ship] sea fields at once over a valid sea (one of its required fields
    perhaps left out): either every problem names a [ship] key that was given or left out, or
    the real ShipMotion FMU sets up with the parameters and steps to finite motion."""
    from orchestrator.fmu import FmuComponent

    shutil.copy(EXAMPLE, tmp_path / "raos.csv")
    ship = {k: v for k, v in SHIP_DEFAULTS.items() if k not in drop}
    ship.update({k: toml_value(v) for k, v in values.items()})
    try:
        sc = load(tmp_path, fmu_dir, "\n".join(f"{k} = {v}" for k, v in ship.items()))
    except ScenarioError as err:
        named = {f"[ship].{k}" for k in (*values, *drop)}
        if "spectrum" in drop:  # then every sea field given is a stray one
            named |= {f"[ship].{k}" for k in ship}
        for problem in err.problems:
            key = problem.split(":")[0]
            assert key in named or "not valid TOML" in problem, (problem, values, drop)
        return
    assert sc.sea is not None and sc.ship["sea"] == 1
    assert all(math.isfinite(v) for v in sc.ship.values())
    assert 1.0 <= sc.ship["gamma"] <= 10.0 and 0.0 <= sc.ship["heading"] < 2 * math.pi
    fmu = FmuComponent(sc.ship_fmu, "ship")
    try:
        fmu.setup(0.0, sc.ship)
        fmu.do_step(0.0, 0.5)
        assert all(math.isfinite(v) for v in fmu.get_outputs().values())
    finally:
        fmu.terminate()
