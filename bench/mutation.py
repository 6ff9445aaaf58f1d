"""Mutation score of the modules where a silent bug costs most (``make mutation``, not CI).

Tool: mutmut 3 (``mutmut==3.10.0``, the ``[mutation]`` extra). Chosen over cosmic-ray and
pytest-gremlins because it

- mutates a *copy* of the sources (``mutants/``), never the working tree: cosmic-ray rewrites
  the module in place, so a crash or a parallel test run sees mutated code;
- runs each mutant only against the tests that cover the mutated function (it records the
  mapping in one instrumented run) and forks a warm interpreter per mutant instead of starting
  pytest again: the whole score below takes minutes on 2 cores, not hours;
- is well kept (releases through 2026) and reports by function, which is how one reads a
  survivor.

Each group below pairs modules with a fast test selection; a group runs in its own staging copy
(``build/mutation/<group>``) with its own ``[tool.mutmut]`` table, so groups never share state and
the repository's pyproject carries no mutation settings. The score is *killed / all mutants*
(a timeout or crash counts as killed, "no tests" counts as survived): the raw figure, with no
mutant removed from the denominator. Survivors judged equivalent are listed with their reason
in ``bench/mutation_equivalent/<group>.toml`` and shown beside the score, never subtracted from it.

    .venv/bin/python bench/mutation.py                 # every group, report in build/mutation
    .venv/bin/python bench/mutation.py --group metrics --show-survivors
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENT_DIR = ROOT / "bench" / "mutation_equivalent"
COPIED = ("orchestrator", "gateway", "fmus", "exudyn_model", "tests", "scenarios", "bench")
IGNORED = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.fmu", ".hypothesis")
TARGET = 0.85


@dataclass(frozen=True)
class Group:
    """Modules mutated together and the tests that must kill their mutants."""

    name: str
    modules: tuple[str, ...]
    tests: tuple[str, ...]


GROUPS = (
    Group(
        "metrics",
        ("orchestrator/metrics.py",),
        ("tests/unit/test_metrics.py", "tests/unit/test_metrics_precision.py"),
    ),
    Group(
        "scenario",
        ("orchestrator/scenario/reader.py", "orchestrator/scenario/ports.py"),
        (
            # not test_scenario_properties.py: its hypothesis tests are 90 s of the 114 s and
            # rerun for every surviving mutant (a run of hours); the hand-written cases below
            # are the selection
            "tests/scenario/test_scenario_irregular.py",
            "tests/scenario/test_deg_conversions.py",
            "tests/scenario/test_default_wiring.py",
            "tests/scenario/test_scenario_values.py",
            "tests/scenario/test_scenario_messages.py",
        ),
    ),
    Group(
        "master",
        ("orchestrator/master.py",),
        (
            "tests/unit/test_master.py",
            "tests/unit/test_system.py",
            "tests/unit/test_component_misuse.py",
            "tests/unit/test_master_contract.py",
        ),
    ),
    Group(
        "sensors",
        ("orchestrator/sensors.py",),
        ("tests/unit/test_sensors_faults.py", "tests/unit/test_sensors_channel.py"),
    ),
    Group(
        "watchdog",
        ("gateway/watchdog.py", "gateway/loop.py"),
        # the loop in this process against a real Modbus server (test_loop_gateway): the
        # subprocess runs of tests/integration/test_gateway.py are invisible to mutmut's
        # per-function coverage and would only cost time
        ("tests/unit/test_watchdog.py", "tests/unit/test_loop_gateway.py"),
    ),
    Group(
        "codec",
        ("gateway/codec.py",),
        ("tests/unit/test_register_map.py", "tests/unit/test_codec_registers.py"),
    ),
    Group(
        "record",
        ("gateway/record.py",),
        ("tests/unit/test_record_schema.py", "tests/integration/test_record.py"),
    ),
)


def _status(code: int | None) -> str:
    """mutmut's exit-code -> status, folded to killed / survived / not checked."""
    from mutmut.stats import status_by_exit_code

    status = status_by_exit_code[code]
    if status in ("killed", "timeout", "segfault", "caught by type check"):
        return "killed"
    if status in ("survived", "no tests", "suspicious"):
        return "survived" if status != "no tests" else "no tests"
    return "not checked"


def _mutmut_table(group: Group) -> str:
    """The ``[tool.mutmut]`` table of a group's staging copy."""
    packages = sorted({m.split("/")[0] + "/" for m in group.modules})
    also = [f"{d}/" for d in COPIED if f"{d}/" not in packages and d != "tests"]

    def arr(xs: list[str] | tuple[str, ...]) -> str:
        return "[" + ", ".join(json.dumps(x) for x in xs) + "]"

    return (
        "\n[tool.mutmut]\n"
        f"source_paths = {arr(packages)}\n"
        f"only_mutate = {arr(group.modules)}\n"
        f"also_copy = {arr(also)}\n"
        f"pytest_add_cli_args_test_selection = {arr(group.tests)}\n"
        'pytest_add_cli_args = ["-m", "not slow", "-p", "no:cacheprovider"]\n'
        'mutants_dir = "mutants"\n'
        "use_git_change_detection = false\n"
        # a mutant's CPU-time limit is 2 x multiplier x (its tests' time + 1 s): mutmut's 15
        # let each of record's endless-read-loop mutants burn 6 min; 5 still allows 10 x
        "timeout_multiplier = 5.0\n"
    )


def stage(group: Group, work: Path) -> Path:
    """A fresh copy of the repository's sources for ``group`` with its mutmut settings."""
    stage_dir = work / group.name
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    stage_dir.mkdir(parents=True)
    for name in COPIED:
        shutil.copytree(ROOT / name, stage_dir / name, ignore=IGNORED)
    text = (ROOT / "pyproject.toml").read_text()
    (stage_dir / "pyproject.toml").write_text(text + _mutmut_table(group))
    return stage_dir


def results(stage_dir: Path, group: Group) -> dict[str, str]:
    """Mutant name -> status, read from mutmut's per-module ``.meta`` files."""
    out: dict[str, str] = {}
    for module in group.modules:
        meta = stage_dir / "mutants" / (module + ".meta")
        if not meta.exists():
            continue
        for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            out[name] = _status(code)
    return out


def show(stage_dir: Path, name: str) -> str:
    """mutmut's diff of one mutant."""
    done = subprocess.run(
        [sys.executable, "-m", "mutmut", "show", name],
        cwd=stage_dir,
        capture_output=True,
        text=True,
    )
    return done.stdout.strip() or done.stderr.strip()


def run_group(
    group: Group, work: Path, children: int, fmu_dir: Path
) -> tuple[dict[str, str], float]:
    """Stage ``group``, run mutmut over it and return its statuses and wall time (s)."""
    stage_dir = stage(group, work)
    env = dict(
        os.environ,
        MTAPS_FMU_DIR=str(fmu_dir.resolve()),
        PYTHONDONTWRITEBYTECODE="1",
        # tests/conftest.py then runs each mutant's tests fastest first (-x stops at the kill)
        MTAPS_MUTATION_STATS=str((stage_dir / "mutants" / "mutmut-stats.json").resolve()),
    )
    start = time.perf_counter()
    with open(stage_dir / "mutmut.log", "w") as log:
        subprocess.run(
            [sys.executable, "-m", "mutmut", "run", "--max-children", str(children)],
            cwd=stage_dir,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    return results(stage_dir, group), time.perf_counter() - start


def load_equivalent() -> dict[str, str]:
    """Survivors judged equivalent: mutant name -> reason."""
    out: dict[str, str] = {}
    for path in sorted(EQUIVALENT_DIR.glob("*.toml")):
        for entry in tomllib.loads(path.read_text()).get("equivalent", []):
            out[entry["mutant"]] = entry["reason"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--group", action="append", choices=[g.name for g in GROUPS], help="only these groups"
    )
    p.add_argument(
        "--out", type=Path, default=ROOT / "build" / "mutation", help="work and report directory"
    )
    p.add_argument(
        "--fmus", type=Path, default=ROOT / "build" / "fmus", help="built FMUs the tests load"
    )
    p.add_argument("--children", type=int, default=os.cpu_count() or 2, help="parallel mutants")
    p.add_argument(
        "--tests",
        action="append",
        metavar="FILE",
        help="replace the test selection (with one --group only), e.g. to try a new test file",
    )
    p.add_argument("--show-survivors", action="store_true", help="print each survivor's diff")
    args = p.parse_args(argv)
    if not (args.fmus / "MtapsController.fmu").exists():
        print(f"mutation: no built FMUs in {args.fmus}: run `make setup` first", file=sys.stderr)
        return 2
    groups = [g for g in GROUPS if not args.group or g.name in args.group]
    if args.tests:
        if len(groups) != 1:
            print("mutation: --tests needs exactly one --group", file=sys.stderr)
            return 2
        groups = [Group(groups[0].name, groups[0].modules, tuple(args.tests))]
    equivalent = load_equivalent()
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict[str, dict] = {}
    total = killed = 0
    print(
        f"{'group':10} {'module':26} {'mutants':>7} {'killed':>6} {'surv.':>5} {'no test':>7} "
        f"{'score':>6} {'equiv.':>6} {'time':>6}"
    )
    for group in groups:
        statuses, wall = run_group(group, args.out, args.children, args.fmus)
        for module in group.modules:
            prefix = module[:-3].replace("/", ".") + "."
            mine = {n: s for n, s in statuses.items() if n.startswith(prefix)}
            n = len(mine)
            k = sum(s == "killed" for s in mine.values())
            left = sorted(name for name, s in mine.items() if s != "killed")
            eq = [name for name in left if name in equivalent]
            total += n
            killed += k
            score = k / n if n else float("nan")
            print(
                f"{group.name:10} {module:26} {n:7d} {k:6d} "
                f"{sum(s == 'survived' for s in mine.values()):5d} "
                f"{sum(s == 'no tests' for s in mine.values()):7d} "
                f"{score:6.1%} {len(eq):6d} {wall:5.0f}s"
            )
            report[module] = {
                "group": group.name,
                "tests": list(group.tests),
                "mutants": n,
                "killed": k,
                "score": score,
                "survivors": {
                    name: {"status": mine[name], "equivalent": equivalent.get(name)}
                    for name in left
                },
                "wall_s": wall,
            }
            if args.show_survivors:
                stage_dir = args.out / group.name
                for name in left:
                    why = equivalent.get(name)
                    print(f"\n--- {name} ({mine[name]}{'; equivalent: ' + why if why else ''})")
                    print(show(stage_dir, name))
    overall = killed / total if total else float("nan")
    print(f"\nall: {killed}/{total} mutants killed = {overall:.1%} (target {TARGET:.0%})")
    (args.out / "report.json").write_text(
        json.dumps({"score": overall, "modules": report}, indent=2)
    )
    print(f"report: {args.out / 'report.json'}")
    return 0 if overall >= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
