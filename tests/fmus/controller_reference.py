"""A Python restatement of the controller: geometry (Eqs. 10-17), and the C code's decisions.

The geometry (``anchors``, ``directions``: the jib points of Eqs. 12-16, the hook of Eq. 10,
the tagline directions of Eq. 17) is physics the tests may lean on. ``tension_law`` and
``nftsmc`` restate what fmus/controller/model.c decides (the sign departure, the Eq. 51
branch rule "theta1_dot <= 0: tagline 1 active", the allocation F_s +- dF / c, NFTSMC's
re-derived hook model): a comparison with them is a TRANSCRIPTION check (does the C do what
its header says), not a check of the design: test_controller.py's *_matches_reference tests
and test_controller_properties.py's one labelled transcription test. The design is checked by
hand-computed cases (test_controller.py, test_controller_cases.py) and physical properties
(band, rest, dissipation, mirror symmetry, fail-safe: test_controller_properties.py; energy:
test_dissipation.py, which uses tension_law only as the printed-Eq. 51 plant).
"""

from __future__ import annotations

import math

import numpy as np

# A geometry whose directions are 3-4-5 triangles at theta = psi = 0, so hand computation is
# easy: horizontal main jib (luff 0), D = (3, 0, 0), hook 4 m below D, anchors 3 m away
# horizontally -> every tagline direction cosine along its axis is 0.6, vertical part 0.8.
EASY_GEOMETRY = {
    "luff": 0.0,
    "L_O2D": 3.0,
    "L_O2E": 3.0,
    "L_EF": 3.0,
    "beta1": 0.0,
    "L_O2H": 3.0,
    "L_HM": 0.0,
    "L_MN": 3.0,
    "beta2": 0.0,
    "L_O2K": 0.0,
}
RIG_DEFAULTS = {
    "luff": math.radians(60),
    "L_O2D": 1.9,
    "L_O2E": 2.1,
    "L_EF": 2.1,
    "beta1": 0.0,
    "L_O2H": 1.8,
    "L_HM": 0.0,
    "L_MN": 1.0,
    "beta2": 0.0,
    "L_O2K": 1.4,
    "F_s": (30.0, 25.0, 25.0, 30.0),
    "delta": (15.0, 12.0, 12.0, 15.0),
    "m1": 6.0,
    "m2": 10.0,
    "L2": 0.5,
    "g": 9.81,
    "K": 0.0,
    "B": 480.94,
    "nftsmc_alpha": 2.0,
    "nftsmc_beta": 5.0 / 3.0,
    "nftsmc_k1": 0.2,
    "nftsmc_k2": 0.5,
    "nftsmc_k": 20.0,
    "nftsmc_eta": 4.0,
}
C_MIN = 1e-3


def anchors(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Jib head D and anchors F, S, N, K (Eqs. 12-16) in the crane frame."""
    cl, sl = math.cos(p["luff"]), math.sin(p["luff"])
    d = np.array([p["L_O2D"] * cl, 0.0, p["L_O2D"] * sl])
    lat_x = p["L_O2H"] + p["L_MN"] * math.sin(p["beta2"])
    lat_y = p["L_HM"] + p["L_MN"] * math.cos(p["beta2"])
    a = np.array(
        [
            [
                p["L_O2E"] * cl + p["L_EF"] * math.cos(p["beta1"]),
                0.0,
                p["L_O2E"] * sl - p["L_EF"] * math.sin(p["beta1"]),
            ],
            [lat_x * cl, lat_y, lat_x * sl],
            [lat_x * cl, -lat_y, lat_x * sl],
            [p["L_O2K"] * cl, 0.0, p["L_O2K"] * sl],
        ]
    )
    return d, a


def directions(p: dict, theta1: float, psi1: float, hoist: float) -> np.ndarray:
    d, a = anchors(p)
    p1 = d + hoist * np.array(
        [math.cos(psi1) * math.sin(theta1), -math.sin(psi1), -math.cos(psi1) * math.cos(theta1)]
    )
    r = a - p1
    return r / np.linalg.norm(r, axis=1)[:, None]


def allocate(
    fs, dF: float, c_pos: float, c_neg: float, pos_active: bool, pos: int, neg: int, t: list[float]
) -> None:
    t[pos], t[neg] = fs[pos], fs[neg]
    if pos_active and c_pos > C_MIN:
        t[pos] = fs[pos] + dF / c_pos
    if not pos_active and c_neg > C_MIN:
        t[neg] = fs[neg] - dF / c_neg


def clamp_all(p: dict, t: list[float]) -> list[float]:
    return [min(max(x, f - dl), f + dl) for x, f, dl in zip(t, p["F_s"], p["delta"], strict=True)]


def tension_law(p: dict, s: dict) -> list[float]:
    u = directions(p, s["theta1"], s["psi1"], s["hoist_length"])
    dfx = -(p["K"] * s["theta1"] + p["B"] * s["theta1_dot"])
    dfy = p["K"] * s["psi1"] + p["B"] * s["psi1_dot"]
    t = list(p["F_s"])
    allocate(p["F_s"], dfx, u[0, 0], -u[3, 0], not s["theta1_dot"] > 0, 0, 3, t)
    allocate(p["F_s"], dfy, u[1, 1], -u[2, 1], s["psi1_dot"] > 0, 1, 2, t)
    return clamp_all(p, t)


def _sgn(x: float) -> float:
    return float((x > 0) - (x < 0))


def _nftsmc_axis(p: dict, e: float, ed: float, b: float, g: float) -> float:
    a, be, k1, k2 = p["nftsmc_alpha"], p["nftsmc_beta"], p["nftsmc_k1"], p["nftsmc_k2"]
    sigma = e + k1 * abs(e) ** a * _sgn(e) + k2 * abs(ed) ** be * _sgn(ed)
    eq = abs(ed) ** (2 - be) * (1 + a * k1 * abs(e) ** (a - 1)) * _sgn(ed) / (be * k2)
    return (-b - eq - p["nftsmc_k"] * sigma - p["nftsmc_eta"] * _sgn(sigma)) / g


def nftsmc(p: dict, s: dict) -> list[float]:
    th, ps, thd, psd = s["theta1"], s["psi1"], s["theta1_dot"], s["psi1_dot"]
    th2, ps2, th2d, ps2d = s["theta2"], s["psi2"], s["theta2_dot"], s["psi2_dot"]
    m1, L1, g = p["m1"], s["hoist_length"], p["g"]
    u = directions(p, th, ps, L1)
    meas = np.array(s["tension_meas"])
    f_meas = meas @ u
    f0 = np.array(p["F_s"]) @ u
    e_th = np.array([math.cos(th), 0.0, math.sin(th)])
    e_ps = np.array([-math.sin(ps) * math.sin(th), -math.cos(ps), math.sin(ps) * math.cos(th)])
    n2 = np.array([math.cos(ps2) * math.sin(th2), -math.sin(ps2), -math.cos(ps2) * math.cos(th2)])
    fe = (
        p["m2"]
        * (g * math.cos(th2) * math.cos(ps2) + p["L2"] * (math.cos(ps2) ** 2 * th2d**2 + ps2d**2))
        * n2
    )
    gravity = np.array([0.0, 0.0, -m1 * g])
    # Everything except the controlled component, projected on the tangent basis.
    ext_th = np.array([0.0, 0.0, f_meas[2]]) + fe + gravity
    ext_ps = np.array([f_meas[0], 0.0, f_meas[2]]) + fe + gravity
    b_th = ext_th @ e_th / (m1 * L1 * math.cos(ps)) + 2 * math.tan(ps) * thd * psd
    b_ps = ext_ps @ e_ps / (m1 * L1) - math.sin(ps) * math.cos(ps) * thd**2
    g_th = math.cos(th) / (m1 * L1 * math.cos(ps))
    g_ps = -math.cos(ps) / (m1 * L1)
    fx = _nftsmc_axis(p, th, thd, b_th, g_th)
    fy = _nftsmc_axis(p, ps, psd, b_ps, g_ps)
    t = list(p["F_s"])
    allocate(p["F_s"], fx - f0[0], u[0, 0], -u[3, 0], fx - f0[0] > 0, 0, 3, t)
    allocate(p["F_s"], fy - f0[1], u[1, 1], -u[2, 1], fy - f0[1] > 0, 1, 2, t)
    return clamp_all(p, t)


def fmu_params(p: dict) -> dict[str, float]:
    """The reference parameter dict as FMU parameter names."""
    out = {k: v for k, v in p.items() if k not in ("F_s", "delta")}
    for j in range(4):
        out[f"F_s_{j + 1}"] = p["F_s"][j]
        out[f"delta_{j + 1}"] = p["delta"][j]
    return out
