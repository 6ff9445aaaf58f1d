"""The `--mpc` end of `mtaps design-controller`: check, write and report an MtapsMpc design."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.errors import EXIT_OK
from orchestrator.signals import ANGLES

MPC_FMU = "MtapsMpc.fmu"
#: the design's Integer parameters (written as integers)
INTEGERS = ("nx", "nb", "iter_limit")


def params_toml(params: dict[str, float], header: str) -> str:
    """Flat "name" = value TOML, integers as integers (repr floats read back the same)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for key, value in params.items():
        whole = key in INTEGERS or key.startswith("block_len[")
        lines.append(f'"{key}" = {int(value)}' if whole else f'"{key}" = {float(value)!r}')
    return "\n".join(lines) + "\n"


def predicted(d: Any, sc: Any, p: Any, fmu: Path) -> dict[str, Any]:
    """The closed loop of the built FMU (with this design) on the linear model against the
    uncontrolled linear model, over the scenario's window."""
    from orchestrator.control.design import Design, simulate
    from orchestrator.control.mpc_sim import closed_loop, summary

    window = min(sc.window_s, sc.stop)
    unc = simulate(Design(d.params), p, sc.ship, sc.step, sc.stop, window, taglines=False)
    res = closed_loop(fmu, d.params, p, sc.ship, sc.stop)
    F_s = np.array([d.params[f"F_s_{j}"] for j in range(1, 5)])
    delta = np.array([d.params[f"delta_{j}"] for j in range(1, 5)])
    ctl = summary(res, window, (F_s, delta))
    rows = [i for i, a in enumerate(ANGLES) if a in d.info["angles"]]
    red = [1.0 - ctl["amplitude_deg"][i] / unc["amplitude_deg"][i] for i in rows]
    return {
        "note": f"{fmu.name} (the C code, this design) on the discrete linear model, same "
        "start and window as the scenario",
        "uncontrolled": unc,
        "controlled": ctl,
        "reduction": dict(zip(d.info["angles"], red, strict=True)),
        "average_reduction": sum(red) / len(red),
    }


def finish_mpc(d: Any, sc: Any, p: Any, args: argparse.Namespace) -> int:
    """Write DIR/controller_params.toml and DIR/design.json; print what was made."""
    fmu = Path(args.fmus) / MPC_FMU
    if args.no_simulate:
        d.info["predicted"] = {"note": "skipped (--no-simulate)"}
    elif not fmu.is_file():
        d.info["predicted"] = {"note": f"skipped: {fmu} not found (mtaps build-fmus)"}
    else:
        d.info["predicted"] = predicted(d, sc, p, fmu)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = (
        f"MtapsMpc parameters for {sc.path} (written by `mtaps design-controller --mpc`).\n"
        "Flat name = value; use as [controller] params_file with MtapsMpc.fmu."
    )
    toml = out / "controller_params.toml"
    toml.write_text(params_toml(d.params, header))
    js = out / "design.json"
    js.write_text(json.dumps(d.info, indent=2))
    avg = d.info["predicted"].get("average_reduction")
    extra = "" if avg is None else f"; predicted average reduction {100 * avg:.1f} %"
    note = "" if avg is not None else f" ({d.info['predicted']['note']})"
    print(
        f"{toml}\n{js}\n{d.info['nx']} states, {d.params['nb']:.0f} blocks over "
        f"{d.info['horizon_s']:.2f} s, u0 = {[round(u, 3) for u in d.info['u0']]} N{extra}{note}"
    )
    return EXIT_OK
