"""Native step time of MtapsMpc.fmu (deployed design) against MtapsPositioner.fmu's, one process.

The measurement both FMUs get is the one MtapsMpc saw in closed loop on the rig's linear model
(orchestrator/control/mpc_sim.py, 120 s of condition 1 at the 10 ms step, the bands ridden: the
QP's constraints come and go as they do in a run), replayed end to end until --steps. A small C
host (written and compiled here, into a temporary folder) dlopens both FMU binaries and times
every step, fmi2SetReal of the 16 inputs + fmi2DoStep + fmi2GetReal of the commands +
fmi2GetInteger, on two clocks: CLOCK_MONOTONIC (wall: what a control loop waits, with every
preemption of this shared machine in it) and CLOCK_THREAD_CPUTIME_ID (the CPU time the step
itself took: its compute, which a real-time core would see). First the positioner (the
baseline), then the MPC, then the positioner again (so a machine that slows down shows as two
baselines apart). Printed: median, p99.9 and max in microseconds per clock, and the MPC's as
ratios to the positioner's; the MPC's share of steps solved (qp_status 1) and its DAQP
iterations (median, max).

The issue's gate is a worst-case native step <= 1 ms at 100 Hz on the rig's controller; this
machine is shared and busy, so the max is an upper bound of what a quiet machine sees.

    python bench/mpc_step.py [--fmus build/fmus] [--steps 100000]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

HOST = r"""
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e, (void)n, (void)s, (void)c, (void)m; }

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 3
/* usage: host LIB GUID STEPS H INPUTS_FILE ROWS NIN VR... NOUT VR... NINT VR... OUT_FILE */
int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vin[32], vout[32], vint[32];
    fmi2Real out[32];
    fmi2Integer iout[32];
    int a = 1, nin, nout, nint, j;
    long steps, rows, k;
    double h, *data, *ns, *cpu;
    int *status, *iters;
    FILE *f;
    void *lib;
    const char *guid;
    fmi2Component c;
    struct timespec t0, t1, c0, c1;
    if (argc < 8) return 2;
    lib = dlopen(argv[a++], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    guid = argv[a++];
    steps = atol(argv[a++]);
    h = atof(argv[a++]);
    f = fopen(argv[a++], "rb");
    rows = atol(argv[a++]);
    nin = atoi(argv[a++]);
    for (j = 0; j < nin; ++j) vin[j] = (fmi2ValueReference)atoi(argv[a++]);
    nout = atoi(argv[a++]);
    for (j = 0; j < nout; ++j) vout[j] = (fmi2ValueReference)atoi(argv[a++]);
    nint = atoi(argv[a++]);
    for (j = 0; j < nint; ++j) vint[j] = (fmi2ValueReference)atoi(argv[a++]);
    if (!f || nin > 32 || nout > 32 || nint > 32) return 2;
    data = malloc(sizeof(double) * (size_t)(rows * nin));
    ns = malloc(sizeof(double) * (size_t)steps);
    cpu = malloc(sizeof(double) * (size_t)steps);
    status = calloc((size_t)steps, sizeof(int));
    iters = calloc((size_t)steps, sizeof(int));
    if (!data || !ns || !cpu || !status || !iters) return 8;
    if (fread(data, sizeof(double), (size_t)(rows * nin), f) != (size_t)(rows * nin)) return 8;
    fclose(f);
    {
        LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
        LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal);
        LOAD(fmi2GetInteger); LOAD(fmi2DoStep); LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
        c = fmi2Instantiate("bench", fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
        if (!c) return 4;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 5;
        if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK)
            return 6;
        for (k = 0; k < steps; ++k) {
            const double *y = data + (k % rows) * nin;
            clock_gettime(CLOCK_MONOTONIC, &t0);
            clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
            fmi2SetReal(c, vin, (size_t)nin, y);
            if (fmi2DoStep(c, (double)k * h, h, fmi2True) != fmi2OK) return 7;
            fmi2GetReal(c, vout, (size_t)nout, out);
            fmi2GetInteger(c, vint, (size_t)nint, iout);
            clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            cpu[k] = (double)(c1.tv_sec - c0.tv_sec) * 1e9 + (double)(c1.tv_nsec - c0.tv_nsec);
            ns[k] = (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
            status[k] = nint > 0 ? iout[0] : 1;
            iters[k] = nint > 1 ? iout[1] : 0;
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    f = fopen(argv[a], "wb");
    if (!f) return 8;
    for (k = 0; k < steps; ++k) fprintf(f, "%.1f %.1f %d %d\n", ns[k], cpu[k], status[k], iters[k]);
    fclose(f);
    return 0;
}
"""


def _compile(tmp: Path) -> Path:
    src = tmp / "host.c"
    src.write_text(HOST)
    exe = tmp / "host"
    include = REPO / "fmus" / "common" / "fmi2"
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("no C compiler (cc/gcc) on PATH")
    subprocess.run([cc, "-O2", f"-I{include}", str(src), "-o", str(exe), "-ldl"], check=True)
    return exe


def _library(fmu: Path, tmp: Path) -> tuple[Path, object]:
    from fmpy import extract, platform, read_model_description

    md = read_model_description(str(fmu))
    unzip = Path(extract(str(fmu), str(tmp / md.modelName)))
    lib = unzip / "binaries" / platform / f"{md.coSimulation.modelIdentifier}.so"
    return lib, md


def _measurements(mpc: Path) -> np.ndarray:
    """The MPC's closed-loop measurement on the rig's linear model (see the docstring)."""
    from exudyn_model.configs import CONFIGS
    from orchestrator.control.mpc_sim import closed_loop
    from orchestrator.system import SHIP_PRESETS

    params = tomllib.loads((REPO / "fmus" / "mpc" / "defaults.toml").read_text())
    res = closed_loop(mpc, params, CONFIGS["rig"]("aspd", "sbp"), SHIP_PRESETS["rig_condition_1"])
    return res.measurements[:-1]


def _time(exe: Path, fmu: Path, tmp: Path, data: Path, rows: int, steps: int) -> np.ndarray:
    from fmus.spec import packaged_spec

    lib, md = _library(fmu, tmp)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    spec = packaged_spec("mpc")
    ins = [vr[n] for n in spec.vector("y")]
    outs = [vr[n] for n in spec.vector("u")]
    ints = [vr[n] for n in ("qp_status", "qp_iterations") if n in vr] or [vr["fault"]]
    out = tmp / f"{md.modelName}.txt"
    args = [str(exe), str(lib), md.guid, str(steps), "0.01", str(data), str(rows)]
    for group in (ins, outs, ints):
        args += [str(len(group)), *map(str, group)]
    subprocess.run([*args, str(out)], check=True)
    return np.loadtxt(out)


def _stats(ns: np.ndarray) -> tuple[float, float, float]:
    us = ns / 1e3
    return float(np.median(us)), float(np.quantile(us, 0.999)), float(us.max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", default=str(REPO / "build" / "fmus"), help="built FMUs folder")
    ap.add_argument("--steps", type=int, default=100_000, help="timed steps per FMU (>= 1e5)")
    args = ap.parse_args(argv)
    fmus = Path(args.fmus)
    mpc, pos = fmus / "MtapsMpc.fmu", fmus / "MtapsPositioner.fmu"
    for path in (mpc, pos):
        if not path.is_file():
            raise SystemExit(f"{path} not found: mtaps build-fmus --out {fmus}")
    with tempfile.TemporaryDirectory(prefix="mtaps-mpc-bench-") as tmp_name:
        tmp = Path(tmp_name)
        exe = _compile(tmp)
        y = _measurements(mpc)
        data = tmp / "y.bin"
        y.astype("<f8").tofile(data)
        order = (("positioner", pos), ("mpc", mpc), ("positioner (again)", pos))
        runs = [(name, _time(exe, fmu, tmp, data, len(y), args.steps)) for name, fmu in order]
    print(f"{args.steps} steps each, the MPC's closed-loop measurement replayed ({len(y)} rows)")
    for col, clock in ((0, "wall (CLOCK_MONOTONIC)"), (1, "CPU (CLOCK_THREAD_CPUTIME_ID)")):
        _report(runs, col, clock)
    status, iters = runs[1][1][:, 2], runs[1][1][:, 3]
    print(
        f"MPC: solved {100 * np.mean(status == 1):.2f} % of steps; DAQP iterations median "
        f"{np.median(iters):.0f}, p99.9 {np.quantile(iters, 0.999):.0f}, max {iters.max():.0f}"
    )
    return 0


def _report(runs: list, col: int, clock: str) -> None:
    base = _stats(runs[0][1][:, col])
    print(f"{clock}:\n  {'FMU':<20} {'median us':>10} {'p99.9 us':>10} {'max us':>10}")
    for name, res in runs:
        med, p999, mx = _stats(res[:, col])
        print(f"  {name:<20} {med:>10.2f} {p999:>10.2f} {mx:>10.2f}")
    med, p999, mx = _stats(runs[1][1][:, col])
    print(
        f"  MPC / positioner: median {med / base[0]:.1f}x, p99.9 {p999 / base[1]:.1f}x, "
        f"max {mx / base[2]:.1f}x"
    )


if __name__ == "__main__":
    raise SystemExit(main())
