"""Cost of one co-simulation step of our FMUs, three ways, in one run.

A step is: set every input (one fmi2SetReal), fmi2DoStep, read every output (fmi2GetReal and
fmi2GetInteger). Measured through fmpy's FMU2Slave methods, through fmpy's cached ctypes
functions with preallocated arrays (what orchestrator/fmu.py will use), and through a tiny
native C host that dlopens the FMU binary (bench/harness.c, 1e6 steps). Figures are printed
as microseconds per step and as ratios to the native host measured in the same run.

MtapsPositioner runs at its largest size, nx = 32 with every entry of Ac (32x32), Bc (32x20)
and Cc (4x32) non-zero (a stable, deterministic set), its sample_time set to the bench's 1 ms
step; its native step time is also printed as a ratio to MtapsController's (mode 1).

    python bench/fmu_step.py [--fmus build/fmus] [--steps 1000000]
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

from orchestrator.fmu_archive import FmuArchive

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def io_lists(md) -> tuple[list, list, list]:
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    inputs.sort(key=lambda v: v.name == "hoist_length")  # hoist last (the harness sets 1.2)
    reals = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    ints = [v for v in md.modelVariables if v.causality == "output" and v.type == "Integer"]
    return inputs, reals, ints


H = 1e-3  # the bench's communication step


def positioner_params(nx: int = 32) -> dict[str, float]:
    """Every matrix entry of an nx-state positioner in use; spectral radius of Ac < 1."""
    params: dict[str, float] = {"nx": nx, "sample_time": H}
    for i in range(1, nx + 1):
        for j in range(1, nx + 1):
            params[f"Ac[{i},{j}]"] = (0.5 if i == j else 0.0) + 0.01 * (
                ((i * 7 + j * 3) % 11) - 5
            ) / nx
        for j in range(1, 21):
            params[f"Bc[{i},{j}]"] = 0.01 * (((i * j) % 7) - 3) + 0.001
        for j in range(1, 5):
            params[f"Cc[{j},{i}]"] = 0.1 * (((i + j) % 5) - 2) + 0.01
    return params


#: ShipMotion's irregular sea for the bench: the default JONSWAP sea and RAOs, oblique
#: waves (every DOF's RAO evaluated in full), N = 200 components
SHIP_IRREGULAR = {"sea": 1, "n_components": 200, "heading": 2.356194490192345}


def bench_params(md) -> dict[str, float]:
    return positioner_params() if md.modelName == "MtapsPositioner" else {}


def input_values(k: int, n: int) -> list[float]:
    vals = [0.01 * ((k + j) % 37) - 0.18 for j in range(n)]
    if n:
        vals[-1] = 1.2
    return vals


def open_slave(path: Path) -> tuple[FMU2Slave, object, FmuArchive]:
    """An initialised FMU2Slave loaded through the vetted loader (close the archive after)."""
    arc = FmuArchive.open(path, name="bench")
    md = arc.model_description
    unzip = arc.extract()
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(unzip),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
        libraryPath=str(arc.library_path(unzip)),
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    vrs = {v.name: v for v in md.modelVariables}
    for name, value in bench_params(md).items():
        if vrs[name].type == "Integer":
            slave.setInteger([vrs[name].valueReference], [int(value)])
        else:
            slave.setReal([vrs[name].valueReference], [float(value)])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, md, arc


def bench_fmu2slave(path: Path, steps: int) -> float:
    slave, md, arc = open_slave(path)
    inputs, reals, ints = io_lists(md)
    vin = [v.valueReference for v in inputs]
    vout = [v.valueReference for v in reals]
    vint = [v.valueReference for v in ints]
    values = [input_values(k, len(vin)) for k in range(64)]
    t0 = time.perf_counter()
    for k in range(steps):
        if vin:
            slave.setReal(vin, values[k % 64])
        slave.doStep(k * H, H)
        slave.getReal(vout)
        if vint:
            slave.getInteger(vint)
    dt = time.perf_counter() - t0
    slave.terminate()
    slave.freeInstance()
    arc.close()
    return dt / steps * 1e6


def bench_ctypes(path: Path, steps: int) -> float:
    slave, md, arc = open_slave(path)
    inputs, reals, ints = io_lists(md)
    dll, comp = slave.dll, slave.component
    set_real, do_step = dll.fmi2SetReal, dll.fmi2DoStep
    get_real, get_int = dll.fmi2GetReal, dll.fmi2GetInteger
    set_real.argtypes = get_real.argtypes = get_int.argtypes = None  # raw calls, no conversion
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    n_in, n_out, n_int = len(inputs), len(reals), len(ints)
    vin = (ctypes.c_uint * max(n_in, 1))(*[v.valueReference for v in inputs])
    vout = (ctypes.c_uint * n_out)(*[v.valueReference for v in reals])
    vint = (ctypes.c_uint * max(n_int, 1))(*[v.valueReference for v in ints])
    buf_in = [(ctypes.c_double * max(n_in, 1))(*input_values(k, n_in)) for k in range(64)]
    buf_out = (ctypes.c_double * n_out)()
    buf_int = (ctypes.c_int * max(n_int, 1))()
    c = ctypes.c_void_p(comp)
    size_in, size_out, size_int = (
        ctypes.c_size_t(n_in),
        ctypes.c_size_t(n_out),
        ctypes.c_size_t(n_int),
    )
    t0 = time.perf_counter()
    for k in range(steps):
        if n_in:
            set_real(c, vin, size_in, buf_in[k % 64])
        if do_step(c, k * H, H, 1) != 0:
            raise RuntimeError("doStep failed")
        get_real(c, vout, size_out, buf_out)
        if n_int:
            get_int(c, vint, size_int, buf_int)
    dt = time.perf_counter() - t0
    slave.terminate()
    slave.freeInstance()
    arc.close()
    return dt / steps * 1e6


def bench_native(
    path: Path, steps: int, workdir: Path, params: dict[str, float] | None = None
) -> float:
    """Native host: ns per step -> us; refuses a run in which the FMU faulted. ``params``
    replaces the FMU's bench parameters (bench_params)."""
    exe = workdir / "harness"
    if not exe.exists():
        cc = shutil.which("cc") or shutil.which("gcc")
        subprocess.run(
            [
                cc,
                "-O2",
                "-std=c99",
                "-Wall",
                "-Werror",
                "-I",
                str(REPO / "fmus/common/fmi2"),
                str(HERE / "harness.c"),
                "-o",
                str(exe),
                "-ldl",
            ],
            check=True,
        )
    arc = FmuArchive.open(path, name="bench")
    md = arc.model_description
    so = arc.library_path(arc.extract())
    inputs, reals, ints = io_lists(md)
    args = [
        str(exe),
        str(so),
        md.guid,
        str(steps),
        str(len(inputs)),
        *[str(v.valueReference) for v in inputs],
        str(len(reals)),
        *[str(v.valueReference) for v in reals],
        str(len(ints)),
        *[str(v.valueReference) for v in ints],
    ]
    params = bench_params(md) if params is None else params
    if params:
        vrs = {v.name: v for v in md.modelVariables}
        reals = [(vrs[n].valueReference, v) for n, v in params.items() if vrs[n].type == "Real"]
        ints_p = [(vrs[n].valueReference, v) for n, v in params.items() if vrs[n].type != "Real"]
        args += [repr(H), str(len(reals))]
        args += [x for vr, v in reals for x in (str(vr), repr(float(v)))]
        args += [str(len(ints_p))] + [x for vr, v in ints_p for x in (str(vr), str(int(v)))]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout.split()
    arc.close()
    if int(out[2]) != 0:
        raise RuntimeError(f"{md.modelName} faulted in {out[2]} bench steps: not a valid timing")
    return float(out[0]) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default=str(REPO / "build/fmus"))
    parser.add_argument("--steps", type=int, default=1_000_000, help="native host steps")
    parser.add_argument("--python-steps", type=int, default=100_000)
    args = parser.parse_args()
    fmus = Path(args.fmus)
    print(
        f"python {sys.version.split()[0]}; native steps {args.steps:,}, "
        f"python steps {args.python_steps:,}"
    )
    print(f"{'FMU':16s} {'FMU2Slave':>12s} {'ctypes':>12s} {'native C':>12s}   ratios to native")
    native_of: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("MtapsController", "MtapsPositioner", "ShipMotion"):
            path = fmus / f"{name}.fmu"
            native = bench_native(path, args.steps, Path(tmp))
            native_of[name] = native
            slave = bench_fmu2slave(path, args.python_steps)
            raw = bench_ctypes(path, args.python_steps)
            print(
                f"{name:16s} {slave:10.3f}us {raw:10.3f}us {native:10.4f}us   "
                f"FMU2Slave {slave / native:6.0f}x, ctypes {raw / native:5.0f}x; "
                f"FMU2Slave/ctypes {slave / raw:.1f}x"
            )
    print("target: controller step under 1 us in the native host")
    with tempfile.TemporaryDirectory() as tmp:  # the irregular sea, N = 200 components
        sea = bench_native(
            fmus / "ShipMotion.fmu", max(args.steps // 20, 1000), Path(tmp), SHIP_IRREGULAR
        )
    print(
        f"ShipMotion irregular (sea = 1, n_components = 200, heading 135 deg) native step "
        f"{sea:.3f} us = {sea / native_of['ShipMotion']:.0f}x the regular mode's "
        f"{native_of['ShipMotion']:.3f} us"
    )
    ratio = native_of["MtapsPositioner"] / native_of["MtapsController"]
    print(
        f"MtapsPositioner (nx = 32) native step {native_of['MtapsPositioner']:.3f} us "
        f"= {ratio:.2f}x MtapsController's {native_of['MtapsController']:.3f} us "
        "(target: under 2 us)"
    )


if __name__ == "__main__":
    main()
