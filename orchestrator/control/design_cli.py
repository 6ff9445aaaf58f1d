"""`mtaps design-controller SCENARIO --out DIR`: MtapsPositioner parameters for a scenario."""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

from orchestrator.errors import EXIT_OK, UsageError
from orchestrator.signals import ANGLES, TAGLINES

DESCRIPTION = """\
Design the positioning controller (MtapsPositioner.fmu) for a scenario: its plant (config,
suspension, payload, [plant.params]), its regular sea ([ship]: the roll and pitch periods the
feedforward is designed at), its step ([time].step: the controller's sample_time) and its
tension bands (F_s, delta: the defaults the controllers get, or [controller.params]).

The design (orchestrator/control/design.py): the linear plant (exudyn_model/linear.py)
about an operating point whose DC tensions put the hoist rope at theta1 = psi1 = 0 (positioning,
within 0.25 deg); a zero-order-hold discretisation with the co-simulation's one step of delay;
a feedforward from the measured roll, pitch and their rates (the periodic optimum of the
average reduction inside the bands, by a linear programme, fitted over ship periods +-10 %);
an LQR with integral action on theta1/psi1 on the deviation from that periodic state; a
steady-state Kalman predictor from the measured angles, rates and tensions fed with the
clamped command (anti-windup). --set changes a rule, e.g. offset_tolerance_deg=20 designs
without positioning (what the bands could do for the swing alone).

Writes DIR/controller_params.toml (flat "name" = value: every MtapsPositioner parameter it
sets, with the bands F_s_j/delta_j it assumed; use it as [controller] params_file) and
DIR/design.json (weights, poles, the linear model's predicted reductions). A scenario's own
[controller] params_file is ignored (it is usually this command's previous output).
Exit 2 on a bad scenario or one the design cannot serve (calm sea, taglines detached).

--mpc designs MtapsMpc.fmu instead (orchestrator/control/mpc_design.py): the same operating
point; a Kalman predictor with the ship as harmonic oscillators at the design sea's roll and
pitch frequencies (predicted from the IMU alone) and integral action on theta1/psi1; a
condensed QP over a move-blocked horizon (horizon_periods periods of the slowest swing mode,
`blocks` blocks) with the bands as hard bounds and the winch's rate limit times its time constant as
the largest move, solved in the FMU by DAQP. --set then names an MpcSettings rule (e.g.
rho=0.01, blocks=12). The closed-loop check runs the built MtapsMpc.fmu from --fmus on the
linear model (skipped, with a note, when that FMU is not there). Writes the same two files.
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps design-controller`."""
    p = sub.add_parser(
        "design-controller",
        help="design MtapsPositioner's parameters for a scenario (LQR + Kalman + feedforward)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--fmus",
        default="build/fmus",
        metavar="DIR",
        help="where the built FMUs are, to check the scenario (default: build/fmus)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a design rule's value (DesignSettings in orchestrator/control/design.py), e.g. "
        "offset_tolerance_deg=10 (no positioning), band_reserve=0.1, target_damping=0.2",
    )
    p.add_argument(
        "--mpc",
        action="store_true",
        help="design MtapsMpc (model predictive control, DAQP) instead of MtapsPositioner",
    )
    p.add_argument(
        "--no-simulate",
        action="store_true",
        help="skip the closed-loop check on the linear model (design.json 'predicted')",
    )
    p.set_defaults(func=run, extra="sim")


def parse_settings(items: list[str], mpc: bool = False):  # noqa: ANN201
    """DesignSettings (MpcSettings with mpc) from NAME=VALUE strings; DesignError naming the
    bad one."""
    import dataclasses

    from orchestrator.control.design import DesignError, DesignSettings
    from orchestrator.control.mpc_design import MpcSettings

    kind = MpcSettings if mpc else DesignSettings
    fields = {f.name: f for f in dataclasses.fields(kind)}
    values = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in fields:
            raise DesignError(
                f"--set {item!r}: expected NAME=VALUE with NAME one of {sorted(fields)}"
            )
        try:
            value = float(text)
        except ValueError:
            raise DesignError(f"--set {item!r}: {text!r} is not a number") from None
        whole = ("polygon", "passes", "robust_points", "blocks", "iter_limit")
        if name in whole and value != int(value):
            raise DesignError(f"--set {item!r}: {name} must be a whole number")
        values[name] = int(value) if name in whole else value
    return kind(**values)


def design_for_scenario(  # noqa: ANN201
    path: Path | str,
    fmu_dir: Path | str = "build/fmus",
    settings=None,  # noqa: ANN001
    mpc: bool = False,
):
    """(Design or MpcDesign, Scenario, CraneParams) for a scenario file; UsageError-ready
    ValueErrors."""
    from orchestrator.control.design import DesignError, design
    from orchestrator.control.mpc_design import mpc_design
    from orchestrator.scenario.reader import ScenarioError, parse_scenario
    from orchestrator.system import controller_params, plant_params

    path = Path(path)
    if not path.is_file():
        raise DesignError(f"{path}: file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DesignError(f"{path}: not valid TOML: {exc}") from exc
    ctrl = raw.get("controller")
    if isinstance(ctrl, dict):
        ctrl.pop("params_file", None)
        if mpc:
            ctrl.pop("fmu", None)  # the bands and step are checked against the positioner
    try:
        sc = parse_scenario(raw, path, fmu_dir)
    except ScenarioError as exc:
        raise DesignError(str(exc).replace("\n", "; ")) from exc
    if not sc.taglines:
        raise DesignError(
            f"{path}: [plant] taglines: the taglines are detached (or [controller] mode = "
            "'off'): there is nothing to design"
        )
    if sc.sea is not None:
        what = "MPC's ship oscillators are" if mpc else "positioner's feedforward is"
        raise DesignError(
            f"{path}: [ship] spectrum: the {what} designed for a regular "
            "sea; design it on a preset or the regular roll/pitch fields"
        )
    p = plant_params(sc)
    cp = controller_params(p, sc.controller_params)
    make = mpc_design if mpc else design
    try:
        d = make(
            p,
            sc.ship,
            sc.step,
            [cp[f"F_s_{j}"] for j in TAGLINES],
            [cp[f"delta_{j}"] for j in TAGLINES],
            settings,
        )
    except DesignError as exc:
        raise DesignError(f"{path}: {exc}") from exc
    d.info["scenario"] = str(path)
    return d, sc, p


def run(args: argparse.Namespace) -> int:
    from orchestrator.control.design import DesignError, simulate, write_design

    try:
        settings = parse_settings(args.set, args.mpc)
        d, sc, p = design_for_scenario(args.scenario, args.fmus, settings, args.mpc)
    except DesignError as exc:
        raise UsageError(str(exc)) from exc
    if args.mpc:
        from orchestrator.control.mpc_cli import finish_mpc

        return finish_mpc(d, sc, p, args)
    if not args.no_simulate:
        window = min(sc.window_s, sc.stop)
        unc = simulate(d, p, sc.ship, sc.step, sc.stop, window, taglines=False)
        ctl = simulate(d, p, sc.ship, sc.step, sc.stop, window)
        rows = [i for i, a in enumerate(ANGLES) if a in d.info["angles"]]
        red = [1.0 - ctl["amplitude_deg"][i] / unc["amplitude_deg"][i] for i in rows]
        d.info["predicted"] = {
            "note": "discrete linear model with the clamp, same start and window as the scenario",
            "uncontrolled": unc,
            "controlled": ctl,
            "reduction": dict(zip(d.info["angles"], red, strict=True)),
            "average_reduction": sum(red) / len(red),
        }
    header = (
        f"MtapsPositioner parameters for {sc.path} (written by `mtaps design-controller`).\n"
        "Flat name = value; use as [controller] params_file. The design: design.json."
    )
    toml, js = write_design(d, Path(args.out), header)
    avg = d.info.get("predicted", {}).get("average_reduction")
    extra = "" if avg is None else f"; predicted average reduction {100 * avg:.1f} %"
    print(
        f"{toml}\n{js}\n{d.info['nx']} states, u0 = {[round(u, 3) for u in d.info['u0']]} N{extra}"
    )
    json.dumps(d.info)  # design.json must stay serialisable
    return EXIT_OK
