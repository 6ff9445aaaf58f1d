"""The shape of our Python code, measured by ast: how many functions, their length (lines from
`def` to the last line of the body, decorators left out), and which are long or take many
parameters. A maintainer's figure, not a test: read it before and after a refactor.

    .venv/bin/python bench/code_shape.py                  # summary and the worst offenders
    .venv/bin/python bench/code_shape.py --long 60 --params 8 --all
"""

from __future__ import annotations

import argparse
import ast
import statistics
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("orchestrator", "gateway", "exudyn_model", "fmus")


@dataclass(frozen=True)
class Function:
    where: str  # file:line
    name: str  # Class.method or function
    lines: int
    params: int  # positional, keyword-only and *args/**kwargs; self/cls left out


def functions(path: Path) -> list[Function]:
    """Every function and method of one file (nested ones included, each counted alone)."""
    tree = ast.parse(path.read_text(), str(path))
    out: list[Function] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                a = child.args
                names = [*a.posonlyargs, *a.args, *a.kwonlyargs]
                n = len(names) + (a.vararg is not None) + (a.kwarg is not None)
                if names and names[0].arg in ("self", "cls"):
                    n -= 1
                rel = path.relative_to(ROOT)
                out.append(
                    Function(
                        f"{rel}:{child.lineno}",
                        prefix + child.name,
                        child.end_lineno - child.lineno + 1,
                        n,
                    )
                )
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def measure() -> list[Function]:
    found: list[Function] = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found += functions(path)
    return found


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--long", type=int, default=60, help="a long function has more lines")
    p.add_argument("--params", type=int, default=8, help="many parameters: more than this")
    p.add_argument("--all", action="store_true", help="list every long or many-parameter one")
    args = p.parse_args(argv)
    fs = measure()
    lengths = [f.lines for f in fs]
    long = sorted((f for f in fs if f.lines > args.long), key=lambda f: -f.lines)
    many = sorted((f for f in fs if f.params > args.params), key=lambda f: -f.params)
    print(
        f"{len(fs)} functions in {', '.join(PACKAGES)}: median {statistics.median(lengths):g} "
        f"lines, {len(long)} over {args.long} lines, {len(many)} with more than "
        f"{args.params} parameters"
    )
    shown = long if args.all else long[:10]
    print(f"\nlongest ({len(shown)} of {len(long)}):")
    for f in shown:
        print(f"  {f.lines:4d} lines  {f.name}  ({f.where})")
    print(f"\nmost parameters ({len(many)}):")
    for f in many:
        print(f"  {f.params:4d} params {f.name}  ({f.where})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
