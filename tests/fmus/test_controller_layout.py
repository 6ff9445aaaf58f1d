"""The controllers' input/output layout has one source, each FMU's variables.toml [[vectors]]:
the built FMUs index their inputs and outputs in that order, and every consumer (the design,
the bound, the validator's timing check) uses the same order and sizes.

The FMU side is judged by behaviour, not by reading the generated header: a positioner whose
one state integrates one measurement position moves its command only when the input of that
name moves, so a C table that disagrees with the order the design writes Bc in fails here
(and `layout_mismatches` is shown to catch a swapped order). The controller's per-tagline
tables are judged the same way: mode 0 commands F_s_j on tension_cmd_j, the clamp uses
delta_j.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description

from fmus.spec import packaged_spec

POS = packaged_spec("positioner")
CTRL = packaged_spec("controller")
TS = 0.01


def _positioner_base() -> dict[str, float]:
    """No state in use, zero matrices, u0 = F_s, wide credibility limits."""
    base: dict[str, float] = {"nx": 0, "sample_time": TS, "transfer_s": 0.0}
    for a in POS.arrays:
        if a.causality == "parameter":
            base.update(dict.fromkeys(a.element_names(), 0.0))
    for j, (fs, dl) in enumerate(zip(POS.vector("F_s"), POS.vector("delta"), strict=True)):
        base[fs], base[dl] = 100.0, 50.0
        base[f"u0[{j + 1}]"] = 100.0
    base.update({"angle_max": 1.0, "rate_max": 10.0})
    base.update({"tension_meas_min": -10.0, "tension_meas_max": 1.0e6})
    return base


def layout_mismatches(open_positioner, y_order: tuple[str, ...], u_order: tuple[str, ...]):
    """Where the FMU's law disagrees with y_order / u_order (the order a consumer writes Bc's
    columns and Cc's rows in): one state x1 = the measurement in column k, u_j = u0_j + x1 on
    row j; moving the input named y_order[k] by 0.01 must move command u_order[j] by 0.01
    and no other command. `open_positioner(params)` gives an initialised FMU. Returns one
    line per disagreement."""
    problems = []
    for k, name in enumerate(y_order):
        j = k % len(u_order)
        params = {**_positioner_base(), "nx": 1, f"Bc[1,{k + 1}]": 1.0, f"Cc[{j + 1},1]": 1.0}
        fmu = open_positioner(params)
        fmu.set(**{name: 0.01})
        fmu.slave.doStep(0.0, TS)
        moved = {u: fmu.get(u)[0] - 100.0 for u in u_order}
        fmu.close()
        expected = {u: (0.01 if u == u_order[j] else 0.0) for u in u_order}
        if any(not math.isclose(moved[u], expected[u], abs_tol=1e-12) for u in u_order):
            problems.append(f"y[{k}] = {name} with u {u_order[j]}: commands moved {moved}")
    return problems


@pytest.fixture
def positioner(fmu_dir: Path, open_fmu):
    """Factory: an initialised MtapsPositioner with the given parameters."""
    return lambda params: open_fmu(fmu_dir / "MtapsPositioner.fmu").initialize(params)


def test_the_positioner_indexes_y_and_u_in_the_designs_order(positioner):
    from orchestrator.control import design

    assert layout_mismatches(positioner, design.Y_FMU, design.U_FMU) == []


def test_a_swapped_order_is_caught(positioner):
    """The check bites: the design's order with roll and tension_meas_1 swapped (a deployed
    controller that would read roll as a tension) disagrees with the FMU at both places."""
    y = list(POS.vector("y"))
    a, b = y.index("roll"), y.index("tension_meas_1")
    y[a], y[b] = y[b], y[a]
    found = layout_mismatches(positioner, tuple(y), POS.vector("u"))
    assert len(found) == 2, found
    assert found[0].startswith(f"y[{a}] = tension_meas_1") and found[1].startswith(f"y[{b}] = roll")


def test_the_built_descriptions_hold_every_vector(fmu_dir):
    """Every [[vectors]] name is a variable of the built FMU, of the causality its role needs,
    and the arrays the law sizes by them have those sizes."""
    for spec, fmu in ((POS, "MtapsPositioner.fmu"), (CTRL, "MtapsController.fmu")):
        md = read_model_description(str(fmu_dir / fmu))
        causality = {v.name: v.causality for v in md.modelVariables}
        for vec in spec.vectors:
            assert all(n in causality for n in vec.variables), (fmu, vec.name)
    ny, nu = len(POS.vector("y")), len(POS.vector("u"))
    assert {causality_of(POS, n) for n in POS.vector("y")} == {"input"}
    assert {causality_of(POS, n) for n in POS.vector("u")} == {"output"}
    assert POS.array("y0").shape == (ny,) and POS.array("u0").shape == (nu,)
    assert POS.array("Bc").shape[1] == ny + nu and POS.array("Cc").shape[0] == nu
    assert [n for n in POS.vector("y") if n in POS.vector("y_tensions")] == list(
        POS.vector("y_tensions")
    )


def causality_of(spec, name: str) -> str:
    return spec.variable(name).causality


def test_every_consumer_takes_the_positioners_order_and_sizes():
    from exudyn_model.linear import D_NAMES, U_NAMES, Y_NAMES
    from gateway.validation import timing
    from orchestrator.control import design
    from orchestrator.signals import TENSION_CMDS

    y = POS.vector("y")
    assert design.Y_FMU == y and design.U_FMU == POS.vector("u")
    assert (design.NY, design.NU, design.NE) == (len(y), 4, len(y) + 4)
    # the design fills every measurement from the plant or the ship, by name
    assert set(y) == set(Y_NAMES) | set(D_NAMES[:4])
    assert [y[c] for c in design.PLANT_TO_FMU] == list(Y_NAMES)
    assert [y[c] for c in design.SHIP_FMU] == list(D_NAMES[:4])
    # Bc's u columns take the plant's B columns as they are: the same tagline order
    assert design.U_FMU == U_NAMES == TENSION_CMDS
    assert design.F_S_FMU == tuple(f"F_s_{j}" for j in range(1, 5))
    assert design.DELTA_FMU == tuple(f"delta_{j}" for j in range(1, 5))
    assert design.NX_MAX == timing.NX_MAX == POS.array("x").shape[0]
    assert (timing.NE, timing.NU) == (design.NE, design.NU)
    params = timing.synthetic_design(1, nx=2)
    assert f"Bc[2,{design.NE}]" in params and f"Bc[2,{design.NE + 1}]" not in params
    assert f"Cc[{design.NU},2]" in params and f"Cc[{design.NU + 1},2]" not in params


def test_the_bound_reads_the_plants_tension_rows():
    """solve_periodic takes the tensions' rows from the linear plant's output names."""
    import inspect

    from exudyn_model.linear import Y_NAMES
    from orchestrator.control import bound
    from orchestrator.signals import TENSIONS

    assert [Y_NAMES.index(t) for t in TENSIONS] == [8, 9, 10, 11]
    assert "tension_rows = tuple(Y_NAMES.index(name) for name in TENSIONS)" in inspect.getsource(
        bound.solve_periodic
    )


def test_the_controller_commands_and_bands_follow_its_tagline_order(fmu_dir, open_fmu):
    """Mode 0 commands F_s_j on tension_cmd_j; mode 1 at a large swing saturates each command
    at F_s_j +- delta_j: distinct values per tagline show which table feeds which output."""
    cmd, fs, dl = CTRL.vector("cmd"), CTRL.vector("F_s"), CTRL.vector("delta")
    assert cmd == tuple(f"tension_cmd_{j}" for j in range(1, 5))
    assert CTRL.vector("meas") == tuple(f"tension_meas_{j}" for j in range(1, 5))
    bands = {
        **{n: v for n, v in zip(fs, (31.0, 26.0, 27.0, 33.0), strict=True)},
        **{n: v for n, v in zip(dl, (3.0, 5.0, 7.0, 11.0), strict=True)},
    }
    off = open_fmu(fmu_dir / "MtapsController.fmu").initialize({**bands, "mode": 0})
    off.slave.doStep(0.0, TS)
    assert off.get(*cmd) == [bands[n] for n in fs]
    # the active tagline of each pair adds to its pretension (design.md section 4): a swing
    # one way saturates S and K at F_s + delta, the other way F and N
    top = dict.fromkeys(cmd, -math.inf)
    for k, sign in enumerate((1.0, -1.0)):
        law = open_fmu(fmu_dir / "MtapsController.fmu", f"law{k}").initialize({**bands, "mode": 1})
        law.set(theta1=0.3 * sign, psi1=0.3 * sign, theta1_dot=sign, psi1_dot=sign)
        law.slave.doStep(0.0, TS)
        for c, f, value in zip(cmd, fs, law.get(*cmd), strict=True):
            assert bands[f] - 1e-9 <= value  # never below its own pretension here
            top[c] = max(top[c], value - bands[f])
    assert [top[c] for c in cmd] == [bands[w] for w in dl]
