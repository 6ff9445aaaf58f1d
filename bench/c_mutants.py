"""Hand-written C mutants of the FMUs (tests/fmus/c_mutants.py): build each, run its tests.

    .venv/bin/python bench/c_mutants.py --out build/mutation/c_mutants.json \
        [--fmus build/fmus] [--work DIR] [NAME ...]

``--fmus`` is a complete FMU folder built from the current sources (`mtaps build-fmus`); it
is only read. Without it (or when it is not current) the real FMUs are built into the work
folder first. Controls run before the mutants: the real FMUs through the union of all
selections, and null mutants (a comment added to model_core.c, so every C GUID changes and
nothing else; one added to Crane.fmu's status_shim.c) through the union of the selections of
the mutants that rebuild the same FMUs: all must pass, so a kill means the mutated
behaviour, not the harness or the GUID. Each mutant then runs ``pytest -x -q`` on its
selection in a subprocess with MTAPS_FMU_DIR at its folder. Prints a table (killed/survived,
the killing test), writes JSON to --out, exits 1 if a mutant survives, fails to build, or a
control fails.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmus.build import FMI3_SUBDIR, build_all, expected_guid, model_dirs  # noqa: E402
from tests.fmus.c_mutants import ALL_BUILDS, CATALOGUE, CMutant, build_mutant  # noqa: E402

NULLS = (
    CMutant(
        "null_guid_only",
        "common/model_core.c",
        {
            "#define STATE_MAGIC": (
                "/* null mutant: a new GUID, the same code */\n#define STATE_MAGIC"
            )
        },
        tuple(sorted({b for m in CATALOGUE for b in m.builds if b != "Crane.fmu"})),
        (),
        "control: only the GUIDs change",
    ),
    CMutant(
        "null_crane_shim",
        "crane/status_shim.c",
        {"#define INNER_NAME": "/* null mutant: a new GUID, the same code */\n#define INNER_NAME"},
        ("Crane.fmu",),
        (),
        "control: only Crane.fmu's GUID changes",
    ),
)
_FAILED = re.compile(r"^(FAILED|ERROR) (\S+)")


def _current(folder: Path) -> bool:
    from fmpy import read_model_description

    from fmus.spec import load_spec

    if not all((folder / rel).is_file() for rel in ALL_BUILDS):
        return False
    for model_dir in model_dirs():
        name = load_spec(model_dir / "variables.toml").name
        for version, sub in (("2.0", folder), ("3.0", folder / FMI3_SUBDIR)):
            if read_model_description(str(sub / f"{name}.fmu")).guid != expected_guid(
                model_dir, version
            ):
                return False
    return True


def _real_fmus(given: Path | None, work: Path) -> Path:
    if given is not None and _current(given):
        return given
    from fmus.crane.build import build_crane_fmu

    out = work / "real"
    print(f"building the real FMUs into {out} ({given} missing or not current)", flush=True)
    build_all(out)
    build_crane_fmu(out)
    return out


def run_tests(fmu_dir: Path, tests: tuple[str, ...], extra: tuple[str, ...] = ()) -> dict:
    """pytest -x -q on ``tests`` against ``fmu_dir``: {"passed": bool, "failed": node, ...}."""
    env = {
        **os.environ,
        "MTAPS_FMU_DIR": str(fmu_dir),
        "MTAPS_FMU_DIR_UNCHECKED": "1",
        "PYTHONPATH": str(REPO),
    }
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-rfE", "-p", "no:cacheprovider"]
    cmd += ["-W", "ignore::DeprecationWarning", *extra, *dict.fromkeys(tests)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    failed = [m.group(2) for line in proc.stdout.splitlines() if (m := _FAILED.match(line))]
    tail = proc.stdout.strip().splitlines()[-1:] or [proc.stderr.strip()[-300:]]
    return {
        "passed": proc.returncode == 0,
        "returncode": proc.returncode,
        "failed": failed[0] if failed else None,
        "summary": tail[0],
        "seconds": round(seconds, 1),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    ap.add_argument("--out", type=Path, required=True, help="JSON report")
    ap.add_argument("--fmus", type=Path, default=None, help="FMU folder of the real sources")
    ap.add_argument("--work", type=Path, default=None, help="build folder (default: a temp dir)")
    ap.add_argument("--keep", action="store_true", help="keep each mutant's FMU folder")
    args = ap.parse_args()
    chosen = [m for m in CATALOGUE if not args.names or m.name in args.names]
    unknown = set(args.names) - {m.name for m in CATALOGUE}
    if unknown:
        ap.error(f"no such mutant: {', '.join(sorted(unknown))}")
    work = args.work or Path(tempfile.mkdtemp(prefix="mtaps-c-mutants-"))
    work.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    real = _real_fmus(args.fmus.resolve() if args.fmus else None, work)
    every_test = tuple(dict.fromkeys(t for m in chosen for t in m.tests))

    def selection(null: CMutant) -> tuple[str, ...]:
        """The tests of the chosen mutants that rebuild one of the null mutant's FMUs."""
        return tuple(
            dict.fromkeys(t for m in chosen if set(m.builds) & set(null.builds) for t in m.tests)
        )

    controls = {}
    runs = [("real", lambda: real, every_test)]
    for null in NULLS:
        if selection(null):  # a null for every kind of build the chosen mutants make
            runs.append(
                (null.name, lambda n=null: build_mutant(n, real, work / n.name), selection(null))
            )
    for label, folder, tests in runs:
        result = run_tests(folder(), tests)
        controls[label] = result
        print(
            f"control {label:15s} {'ok' if result['passed'] else 'FAILED'}  {result['summary']}",
            flush=True,
        )

    rows = []
    for m in chosen:
        t0 = time.perf_counter()
        try:
            fmu_dir = build_mutant(m, real, work / m.name)
        except Exception as exc:  # a stale edit or a compile error: the catalogue is broken
            rows.append({"name": m.name, "status": "build error", "error": str(exc)[:2000]})
            print(f"{m.name:36s} BUILD ERROR  {str(exc).splitlines()[0][:100]}", flush=True)
            continue
        build_s = time.perf_counter() - t0
        result = run_tests(fmu_dir, m.tests, m.extra)
        status = "survived" if result["passed"] else "killed"
        if not result["passed"] and result["failed"] is None:
            if result["returncode"] < 0:  # the test process died (the FMU crashed it)
                result["failed"] = f"crash (signal {-result['returncode']})"
            else:
                status = "error"  # pytest itself failed (usage, collection): not a kill
        rows.append(
            {
                "name": m.name,
                "source": m.source,
                "bug": m.bug,
                "builds": list(m.builds),
                "status": status,
                "killed_by": result["failed"],
                "build_s": round(build_s, 1),
                "test_s": result["seconds"],
                "summary": result["summary"],
            }
        )
        print(f"{m.name:36s} {status:8s} {result['failed'] or ''}", flush=True)
        if not args.keep:
            shutil.rmtree(work / m.name, ignore_errors=True)

    wall = time.perf_counter() - t_start
    killed = sum(r["status"] == "killed" for r in rows)
    print(f"\n{'mutant':36s} {'status':8s} killing test")
    for r in rows:
        print(f"{r['name']:36s} {r['status']:8s} {r.get('killed_by') or r.get('error', '')[:80]}")
    print(f"\n{killed}/{len(rows)} C mutants killed, wall {wall:.0f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "killed": killed,
                "total": len(rows),
                "wall_s": round(wall, 1),
                "controls": controls,
                "mutants": rows,
            },
            indent=2,
        )
        + "\n"
    )
    ok = killed == len(rows) and all(c["passed"] for c in controls.values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
