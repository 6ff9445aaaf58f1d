"""ShipMotion's irregular mode: a JONSWAP sea through the vessel's RAOs.

The references here are written from the definitions in docs/design.md ("Ship motion") and
DNV-RP-C205 section 3.5.5, not from model.c: the JONSWAP density (checked at hand-computed
points), splitmix64 (its published algorithm), the component frequencies and phases, and the
parametric RAOs. The FMU must reproduce the wave elevation they give to rounding, its realised
spectrum must match the target (m0 = Hs^2/16 within 5 %, peak within one frequency bin), roll
must be |RAO|^2 times the wave spectrum (10 % over the energetic band), a table holding the
parametric RAO must give the parametric motion, rates must be the derivatives, and the seed,
the FMI 2.0 / 3.0 builds and the refusals must behave as documented.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from scipy.signal import welch

from fmus.build import FMI3_SUBDIR, FMUS_DIR, build_fmu, expected_guid

REPO = Path(__file__).resolve().parents[2]
G = 9.80665
MASK64 = (1 << 64) - 1
BAND = (0.5, 4.0)  # component band in units of the peak frequency (docs/design.md)
OUT = ("wave_elevation", "roll", "pitch", "heave")
RATES = (
    ("roll", "roll_dot", "roll_ddot"),
    ("pitch", "pitch_dot", "pitch_ddot"),
    ("heave", "heave_dot", "heave_ddot"),
)
DEFAULT_RAO = {  # the spec's start values (checked against the modelDescription below)
    "rao_roll_period": 13.0,
    "rao_roll_damping": 0.05,
    "rao_pitch_period": 7.0,
    "rao_pitch_damping": 0.4,
    "rao_heave_period": 7.0,
    "rao_heave_damping": 0.4,
    "rao_length": 130.0,
    "rao_beam": 30.0,
}


# ---- references, from the documented definitions ------------------------------------------


def jonswap_dnv(w: np.ndarray | float, hs: float, tp: float, gamma: float) -> np.ndarray:
    """DNV-RP-C205 3.5.5: S_J = A_gamma S_PM gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2))."""
    w = np.asarray(w, dtype=float)
    wp = 2.0 * math.pi / tp
    s_pm = 5.0 / 16.0 * hs**2 * wp**4 * w**-5.0 * np.exp(-5.0 / 4.0 * (w / wp) ** -4.0)
    sigma = np.where(w <= wp, 0.07, 0.09)
    a_gamma = 1.0 - 0.287 * math.log(gamma)
    return a_gamma * s_pm * gamma ** np.exp(-0.5 * ((w - wp) / (sigma * wp)) ** 2)


def splitmix64(seed: int, count: int) -> list[int]:
    """The first ``count`` outputs of splitmix64 started at state ``seed``."""
    state, out = seed & MASK64, []
    for _ in range(count):
        state = (state + 0x9E3779B97F4A7C15) & MASK64
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
        out.append(z ^ (z >> 31))
    return out


def components(seed: int, n: int, hs: float, tp: float, gamma: float):
    """(w_k, a_k, eps_k): one frequency inside each of n equal bins of the band, draws 2k and
    2k+1 of the seed (top 53 bits / 2^53), deterministic amplitudes sqrt(2 S dw)."""
    u = np.array([x >> 11 for x in splitmix64(seed, 2 * n)], dtype=float) / 2.0**53
    wp = 2.0 * math.pi / tp
    dw = (BAND[1] - BAND[0]) * wp / n
    w = BAND[0] * wp + (np.arange(n) + u[0::2]) * dw
    return w, np.sqrt(2.0 * jonswap_dnv(w, hs, tp, gamma) * dw), 2.0 * math.pi * u[1::2]


def parametric_rao(w: np.ndarray, heading: float, p: Mapping[str, float]) -> dict[str, np.ndarray]:
    """The default RAOs as docs/design.md states them: Froude-Krylov averaging over an L x B
    box waterplane (mean elevation sin(u)/u, mean slope 3 (sin u - u cos u)/u^3, u = k L/2),
    static transfers heave 1, pitch +i k cos(beta), roll -i k sin(beta), each through
    1 / (1 - r^2 + 2 i zeta r)."""
    k = w**2 / G

    def mean(u):
        return np.sinc(u / math.pi)

    def slope(u):
        u = np.where(np.abs(u) < 1e-6, 1e-6, u)
        return 3.0 * (np.sin(u) - u * np.cos(u)) / u**3

    ul = 0.5 * k * p["rao_length"] * math.cos(heading)
    ub = 0.5 * k * p["rao_beam"] * math.sin(heading)

    def osc(dof):
        r = w * p[f"rao_{dof}_period"] / (2.0 * math.pi)
        return 1.0 / (1.0 - r**2 + 2j * p[f"rao_{dof}_damping"] * r)

    return {
        "roll": -1j * k * math.sin(heading) * mean(ul) * slope(ub) * osc("roll"),
        "pitch": 1j * k * math.cos(heading) * slope(ul) * mean(ub) * osc("pitch"),
        "heave": mean(ul) * mean(ub) * osc("heave"),
    }


# ---- the FMUs --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ships(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """{"2.0": ShipMotion.fmu, "3.0": ...} built from the current sources ($MTAPS_FMU_DIR's
    when their GUIDs say they are current, or whatever they are with
    MTAPS_FMU_DIR_UNCHECKED=1: the C mutation runner's deliberately altered builds)."""
    model_dir = FMUS_DIR / "ship_motion"
    prebuilt = os.environ.get("MTAPS_FMU_DIR")
    if prebuilt:
        root = Path(prebuilt) if Path(prebuilt).is_absolute() else REPO / prebuilt
        paths = {"2.0": root / "ShipMotion.fmu", "3.0": root / FMI3_SUBDIR / "ShipMotion.fmu"}
        unchecked = os.environ.get("MTAPS_FMU_DIR_UNCHECKED") == "1"
        if all(
            p.is_file()
            and (unchecked or read_model_description(str(p)).guid == expected_guid(model_dir, v))
            for v, p in paths.items()
        ):
            return paths
    out = tmp_path_factory.mktemp("ship")
    return {
        "2.0": build_fmu(model_dir, out, "2.0").path,
        "3.0": build_fmu(model_dir, out / FMI3_SUBDIR, "3.0").path,
    }


def record(
    open_fmu,
    path: Path,
    params: Mapping[str, float],
    duration: float,
    h: float,
    names: Sequence[str] = OUT,
) -> np.ndarray:
    """Outputs at t = 0, h, 2h, ... (rows) for ``duration`` seconds."""
    fmu = open_fmu(path).initialize(params)
    vrs = [fmu.vr[n] for n in names]
    n = round(duration / h)
    out = np.empty((n, len(names)))
    for k in range(n):
        out[k] = fmu.slave.getReal(vrs)
        fmu.slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    return out


IRREGULAR = {"sea": 1}
HOURS3, H = 3 * 3600.0, 0.5


# ---- the reference JONSWAP and PRNG themselves -----------------------------------------------


def test_reference_jonswap_at_hand_computed_points():
    """Hs = 2 m, Tp = 8 s (wp = pi/4): S_PM(wp) = 5/16 Hs^2 / wp e^-1.25 = 0.455987 m2s;
    A_3.3 = 1 - 0.287 ln 3.3 = 0.657344, S_J(wp) = A gamma S_PM(wp) = 0.989142; at 2 wp
    S_PM = 5/16 Hs^2 / (32 wp) e^(-1.25/16) = 0.0459982 and the peak factor is gamma^e^-61.7
    = 1, so S_J = 0.0302367; gamma = 1 is S_PM (A = 1)."""
    wp = math.pi / 4
    assert jonswap_dnv(wp, 2.0, 8.0, 1.0) == pytest.approx(0.455987, rel=2e-6)
    assert jonswap_dnv(wp, 2.0, 8.0, 3.3) == pytest.approx(0.989142, rel=2e-6)
    assert jonswap_dnv(2 * wp, 2.0, 8.0, 1.0) == pytest.approx(0.0459982, rel=2e-6)
    assert jonswap_dnv(2 * wp, 2.0, 8.0, 3.3) == pytest.approx(0.0302367, rel=2e-6)
    # sigma switches at wp: 0.07 below, 0.09 above (0.9 wp and 1.1 wp differ)
    lo, hi = jonswap_dnv(np.array([0.9 * wp, 1.1 * wp]), 2.0, 8.0, 3.3) / jonswap_dnv(
        np.array([0.9 * wp, 1.1 * wp]), 2.0, 8.0, 1.0
    )
    assert lo == pytest.approx(0.657344 * 3.3 ** math.exp(-0.5 * (0.1 / 0.07) ** 2), rel=1e-5)
    assert hi == pytest.approx(0.657344 * 3.3 ** math.exp(-0.5 * (0.1 / 0.09) ** 2), rel=1e-5)
    # and it integrates to Hs^2/16 within the normalisation's accuracy (DNV: a few per cent)
    w = np.linspace(0.05, 20.0, 400001)
    for gamma in (1.0, 3.3, 7.0):
        assert np.trapezoid(jonswap_dnv(w, 2.0, 8.0, gamma), w) == pytest.approx(0.25, rel=0.03)


def test_reference_splitmix64_matches_the_published_sequence():
    # seed 1234567: the values of Rosetta Code's "Pseudo-random numbers/Splitmix64" task
    assert splitmix64(1234567, 3) == [
        6457827717110365317,
        3203168211198807973,
        9817491932198370423,
    ]


# ---- the FMU against the references ----------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"seed": 7, "hs": 3.5, "tp": 11.0, "gamma": 1.0, "n_components": 37},
        {"seed": 2**31 - 1, "tp": 5.0, "gamma": 10.0, "n_components": 1024},
    ],
)
def test_wave_elevation_is_the_documented_sum(ships, open_fmu, params):
    p = {"seed": 1, "hs": 2.0, "tp": 8.0, "gamma": 3.3, "n_components": 200} | params
    w, a, eps = components(p["seed"], p["n_components"], p["hs"], p["tp"], p["gamma"])
    got = record(open_fmu, ships["2.0"], IRREGULAR | params, 600.0, 0.7, ("wave_elevation",))
    t = 0.7 * np.arange(len(got))
    want = np.cos(np.outer(t, w) + eps) @ a
    assert np.max(np.abs(got[:, 0] - want)) <= 1e-12 * max(1.0, p["n_components"] ** 0.5)
    assert np.std(want) > 0.1 * p["hs"] / 4  # a real sea, not zeros


def test_motion_is_the_documented_rao_response(ships, open_fmu):
    """Roll, pitch and heave are sum Re(H(w_k) a_k e^{i(w_k t + eps_k)}) with the parametric
    H at a bow-quartering heading (every DOF moves)."""
    heading = 2.4
    w, a, eps = components(1, 200, 2.0, 8.0, 3.3)
    rao = parametric_rao(w, heading, DEFAULT_RAO)
    got = record(open_fmu, ships["2.0"], IRREGULAR | {"heading": heading}, 300.0, 0.5)
    t = 0.5 * np.arange(len(got))
    phasor = np.exp(1j * (np.outer(t, w) + eps)) * a
    for j, dof in enumerate(("roll", "pitch", "heave"), 1):
        want = np.real(phasor @ rao[dof])
        assert np.max(np.abs(got[:, j] - want)) <= 1e-9 * np.std(want), dof
        assert np.std(want) > 0


# ---- realised spectra --------------------------------------------------------------------------


@pytest.mark.parametrize(("gamma", "seed"), [(3.3, 1), (3.3, 5), (1.0, 2)])
def test_realised_spectrum_matches_jonswap(ships, open_fmu, gamma, seed):
    """3 h at 0.5 s: m0 = Hs^2/16 within 5 %, and the peak of the Welch estimate (128 s
    segments, bins of 1/128 Hz) within one bin of 1/Tp."""
    hs, tp = 2.0, 8.0
    eta = record(
        open_fmu,
        ships["2.0"],
        IRREGULAR | {"gamma": gamma, "seed": seed},
        HOURS3,
        H,
        ("wave_elevation",),
    )[:, 0]
    m0 = float(np.var(eta))
    assert abs(m0 / (hs**2 / 16) - 1) <= 0.05, m0
    f, s = welch(eta, fs=1 / H, nperseg=256)
    assert abs(f[np.argmax(s)] - 1 / tp) <= f[1] - f[0]
    # the shape too: the one-sided density per rad/s against S_J over the energetic band
    w, s_w = 2 * np.pi * f, s / (2 * np.pi)
    target = jonswap_dnv(np.maximum(w, 1e-3), hs, tp, gamma)
    band = target >= 0.2 * target.max()
    assert np.median(np.abs(s_w[band] / target[band] - 1)) <= 0.15


def test_roll_spectrum_is_rao_squared_times_the_wave_spectrum(ships, open_fmu):
    """Beam-ish seas (heading 70 deg) with Tp near the roll resonance: per Welch bin (1024 s
    segments, so the 0.048 rad/s wide resonance spans 8 bins) of the energetic band (roll
    density >= 10 % of its peak) S_roll = |H_roll|^2 S_wave within 10 %."""
    heading, tp = math.radians(70.0), 11.0
    params = IRREGULAR | {"heading": heading, "tp": tp, "n_components": 1024}
    x = record(open_fmu, ships["2.0"], params, HOURS3, H, ("wave_elevation", "roll"))
    f, s_wave = welch(x[:, 0], fs=1 / H, nperseg=2048)
    _, s_roll = welch(x[:, 1], fs=1 / H, nperseg=2048)
    h2 = np.abs(parametric_rao(2 * np.pi * f, heading, DEFAULT_RAO)["roll"]) ** 2
    band = s_roll >= 0.1 * s_roll.max()
    assert band.sum() >= 10
    error = np.abs(s_roll[band] / (h2[band] * s_wave[band]) - 1)
    assert error.max() <= 0.10, error.max()
    # and the roll variance is the integral of |H|^2 S_J (the continuous target)
    w = np.linspace(BAND[0], BAND[1], 20001) * 2 * np.pi / tp
    target = np.trapezoid(
        np.abs(parametric_rao(w, heading, DEFAULT_RAO)["roll"]) ** 2 * jonswap_dnv(w, 2.0, tp, 3.3),
        w,
    )
    assert np.var(x[:, 1]) == pytest.approx(target, rel=0.10)


# ---- tabulated RAOs ----------------------------------------------------------------------------


def rao_table(heading: float, omegas: np.ndarray, p: Mapping[str, float]) -> dict[str, float]:
    """rao_n, rao_omega, rao_amp, rao_phase holding the parametric RAO at ``omegas``."""
    rao = parametric_rao(omegas, heading, p)
    table: dict[str, float] = {"rao_n": len(omegas)}
    for j, w in enumerate(omegas, 1):
        table[f"rao_omega[{j}]"] = float(w)
    for d, dof in enumerate(("roll", "pitch", "heave"), 1):
        for j, value in enumerate(rao[dof], 1):
            table[f"rao_amp[{d},{j}]"] = float(abs(value))
            table[f"rao_phase[{d},{j}]"] = float(np.angle(value))  # wrapped: shorter arc
    return table


def interpolated_rao(omegas: np.ndarray, rao: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The documented table semantics: amplitude and (unwrapped) phase linear in frequency,
    the end rows held outside."""
    amp = np.interp(w, omegas, np.abs(rao))
    phase = np.interp(w, omegas, np.unwrap(np.angle(rao)))
    return amp * np.exp(1j * phase)


def test_table_of_the_parametric_rao_gives_the_parametric_motion(ships, open_fmu):
    """64 equally spaced rows over the component band (wrapped phases): the motion is the
    response through the linearly interpolated table (to rounding), so it differs from the
    parametric motion by the interpolation error's response: rms under 1 % of the motion for
    pitch and heave, 5 % for roll (the 0.048 rad/s wide resonance spans one row spacing)."""
    heading, tp = 2.0, 8.0
    wp = 2 * np.pi / tp
    omegas = np.linspace(BAND[0] * wp, BAND[1] * wp, 64)
    base = IRREGULAR | {"heading": heading, "tp": tp}
    parametric = record(open_fmu, ships["2.0"], base, 600.0, 0.5)
    table = rao_table(heading, omegas, DEFAULT_RAO)
    tabulated = record(open_fmu, ships["2.0"], base | table, 600.0, 0.5)
    assert np.array_equal(parametric[:, 0], tabulated[:, 0])  # the sea itself is the same
    w, a, eps = components(1, 200, 2.0, tp, 3.3)
    phasor = np.exp(1j * (np.outer(0.5 * np.arange(len(tabulated)), w) + eps)) * a
    exact = parametric_rao(w, heading, DEFAULT_RAO)
    rows = parametric_rao(omegas, heading, DEFAULT_RAO)
    for j, dof in enumerate(("roll", "pitch", "heave"), 1):
        h_table = interpolated_rao(omegas, rows[dof], w)
        scale = np.std(parametric[:, j])
        assert np.max(np.abs(tabulated[:, j] - np.real(phasor @ h_table))) <= 1e-9 * scale, dof
        assert np.max(np.abs(parametric[:, j] - np.real(phasor @ exact[dof]))) <= 1e-9 * scale
        error = np.std(tabulated[:, j] - parametric[:, j]) / scale
        assert error <= (0.05 if dof == "roll" else 0.01), (dof, error)
    # a table that differs is seen: the heave amplitudes doubled
    doubled = dict(table)
    for j in range(1, 65):
        doubled[f"rao_amp[3,{j}]"] *= 2
    other = record(open_fmu, ships["2.0"], base | doubled, 600.0, 0.5)
    assert np.allclose(other[:, 3], 2 * tabulated[:, 3], rtol=0, atol=1e-12)


def test_table_is_held_constant_outside_its_rows(ships, open_fmu):
    """Two rows, both below the band: every component takes the last row's value (a constant
    RAO: heave = 0.5 x the wave, phase pi/2 = a quarter period ahead)."""
    table = {"rao_n": 2, "rao_omega[1]": 0.1, "rao_omega[2]": 0.2}
    table |= {"rao_amp[3,1]": 0.9, "rao_amp[3,2]": 0.5, "rao_phase[3,2]": math.pi / 2}
    x = record(open_fmu, ships["2.0"], IRREGULAR | table, 200.0, 0.5)
    w, a, eps = components(1, 200, 2.0, 8.0, 3.3)
    t = 0.5 * np.arange(len(x))
    want = 0.5 * (np.cos(np.outer(t, w) + eps + math.pi / 2) @ a)
    assert np.max(np.abs(x[:, 3] - want)) <= 1e-12
    assert np.max(np.abs(x[:, 1])) == 0.0  # roll and pitch rows are zero
    assert np.max(np.abs(x[:, 2])) == 0.0


# ---- conventions, derivatives, seeds, builds ---------------------------------------------------


def test_heading_convention(ships, open_fmu):
    """pi = head seas and 0 = following seas: no roll; pi/2 = beam seas: no pitch, and the
    most roll; mirrored headings (beta, pi - beta) move alike (the slope responses are odd in
    cos or sin of beta, their variances even). The signs are those of
    test_motion_is_the_documented_rao_response."""
    std = {}
    for deg in (0, 45, 90, 135, 180):
        x = record(open_fmu, ships["2.0"], IRREGULAR | {"heading": math.radians(deg)}, 600, 0.5)
        std[deg] = np.std(x, axis=0)
    assert std[180][1] < 1e-12 and std[0][1] < 1e-12 and std[90][2] < 1e-12
    assert min(std[deg][1] for deg in (45, 90, 135)) > 1e-3
    assert max(std, key=lambda d: std[d][1]) == 90
    assert std[0] == pytest.approx(std[180], rel=1e-9, abs=1e-15)
    assert std[45] == pytest.approx(std[135], rel=1e-9)


@pytest.mark.parametrize("table", [False, True])
def test_rates_are_the_derivatives(ships, open_fmu, table):
    """Central differences (h = 1 ms) of each angle and heave reproduce the rate, and of the
    rate the acceleration, to 1e-5 of the signal's scale."""
    heading = 2.4
    params = IRREGULAR | {"heading": heading, "tp": 6.0}
    if table:
        omegas = np.linspace(0.4, 4.5, 64)
        params |= rao_table(heading, omegas, DEFAULT_RAO)
    h = 1e-3
    names = [n for triple in RATES for n in triple]
    x = record(open_fmu, ships["2.0"], params, 20.0, h, names)
    for j in range(0, len(names), 3):
        pos, vel, acc = x[:, j], x[:, j + 1], x[:, j + 2]
        d1 = (pos[2:] - pos[:-2]) / (2 * h)
        d2 = (vel[2:] - vel[:-2]) / (2 * h)
        assert np.std(vel) > 0
        assert np.max(np.abs(d1 - vel[1:-1])) <= 1e-5 * np.max(np.abs(vel)), names[j]
        assert np.max(np.abs(d2 - acc[1:-1])) <= 1e-5 * np.max(np.abs(acc)), names[j]


def test_same_seed_is_bit_identical_and_another_seed_differs(ships, open_fmu):
    params = IRREGULAR | {"heading": 2.4}
    names = [*OUT, *(n for triple in RATES for n in triple[1:])]
    a = record(open_fmu, ships["2.0"], params, 300.0, 0.1, names)
    b = record(open_fmu, ships["2.0"], params, 300.0, 0.1, names)
    c = record(open_fmu, ships["2.0"], params | {"seed": 2}, 300.0, 0.1, names)
    assert a.tobytes() == b.tobytes()
    assert np.all(np.max(np.abs(a - c), axis=0) > 0.1 * np.std(a, axis=0))


def test_fmi2_and_fmi3_builds_are_bit_identical(ships):
    from tests.fmus.test_fmi3 import Slave

    params = IRREGULAR | {"heading": 2.4, "seed": 11, "n_components": 300}
    names = [*OUT, *(n for triple in RATES for n in triple[1:])]
    rows = {}
    for version, path in ships.items():
        fmu = Slave(path).initialize(params)
        try:
            snaps = [fmu.snapshot(names)]
            for k in range(2000):
                fmu.step(k * 0.05, 0.05)
                snaps.append(fmu.snapshot(names))
        finally:
            fmu.close()
        rows[version] = b"".join(snaps)
    assert rows["2.0"] == rows["3.0"]


def test_regular_mode_outputs_no_sea(ships, open_fmu):
    """The default (sea = 0) is the paper's motion: heave and the wave elevation stay 0."""
    x = record(open_fmu, ships["2.0"], {}, 30.0, 0.1, ("heave", "heave_dot", "wave_elevation"))
    assert not np.any(x)


def test_state_restore_continues_the_same_sea(ships, open_fmu):
    fmu = open_fmu(ships["2.0"]).initialize(IRREGULAR | {"heading": 2.4})
    for k in range(100):
        fmu.slave.doStep(k * 0.1, 0.1)
    state = fmu.slave.getFMUstate()
    after = []
    for _ in range(2):
        fmu.slave.setFMUstate(state)
        rows = []
        for k in range(100, 150):
            fmu.slave.doStep(k * 0.1, 0.1)
            rows.append(fmu.get(*OUT))
        after.append(rows)
    fmu.slave.freeFMUstate(state)
    assert after[0] == after[1]


def test_default_parameters(ships):
    md = read_model_description(str(ships["2.0"]))
    start = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert {k: float(start[k]) for k in DEFAULT_RAO} == DEFAULT_RAO
    assert int(start["sea"]) == 0 and int(start["n_components"]) == 200
    assert float(start["heading"]) == pytest.approx(math.pi)
    assert float(start["gamma"]) == 3.3 and int(start["rao_n"]) == 0


# ---- refusals ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "value", "line"),
    [
        ("hs", -1.0, "parameter 'hs' = -1 is outside [0, 30]; value not set"),
        ("tp", 0.0, "parameter 'tp' = 0 is outside [1, 40]; value not set"),
        ("gamma", 0.5, "parameter 'gamma' = 0.5 is outside [1, 10]; value not set"),
        ("gamma", 12.0, "parameter 'gamma' = 12 is outside [1, 10]; value not set"),
        ("n_components", 0, "parameter 'n_components' = 0 is outside [1, 1024]; value not set"),
        ("n_components", 1025, "parameter 'n_components' = 1025 is outside [1, 1024]"),
        ("sea", 2, "parameter 'sea' = 2 is outside [0, 1]; value not set"),
        ("rao_n", 65, "parameter 'rao_n' = 65 is outside [0, 64]; value not set"),
        ("rao_amp[2,3]", -0.1, "parameter 'rao_amp[2,3]' = -0.1 is outside [0, 1000]"),
    ],
)
def test_out_of_range_parameters_are_refused_when_set(ships, open_fmu, name, value, line):
    fmu = open_fmu(ships["2.0"]).instantiate()
    fmu.slave.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        fmu.set(**{name: value})
    assert line in fmu.messages()


@pytest.mark.parametrize(
    ("params", "line"),
    [
        (
            {"rao_n": 3, "rao_omega[1]": 0.5, "rao_omega[2]": 0.4, "rao_omega[3]": 0.9},
            "parameter 'rao_omega' must be strictly ascending in rows 1..rao_n",
        ),
        (
            {"rao_n": 2, "rao_omega[1]": 0.5, "rao_omega[2]": 0.5},
            "parameter 'rao_omega' must be strictly ascending in rows 1..rao_n",
        ),
        ({"rao_n": 2}, "parameter 'rao_omega' must be strictly ascending in rows 1..rao_n"),
        ({"heave_period": 0.0}, "parameter 'heave_period' = 0 is outside"),
    ],
)
def test_inconsistent_parameters_are_refused_at_initialization(ships, open_fmu, params, line):
    fmu = open_fmu(ships["2.0"]).instantiate()
    fmu.slave.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        fmu.set(**params)
        fmu.slave.enterInitializationMode()
        fmu.slave.exitInitializationMode()
    assert line in fmu.messages()


def test_rows_beyond_rao_n_are_ignored(ships, open_fmu):
    """A descending tail beyond rao_n is not part of the table: accepted."""
    table = {"rao_n": 2, "rao_omega[1]": 0.5, "rao_omega[2]": 1.0, "rao_omega[3]": 0.1}
    x = record(open_fmu, ships["2.0"], IRREGULAR | table, 1.0, 0.5, ("heave",))
    assert np.all(np.isfinite(x))
