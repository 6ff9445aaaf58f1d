"""The import structure of our packages: no import circle between our modules, and no module
takes a private name (`_x`) out of another of our modules.

Every import counts, at module level or inside a function (a lazy import only hides a circle
until the function runs), and so does `__import__("x")` / `importlib.import_module("x")` with
a literal name. Run as a script (`python tests/unit/test_imports.py`) it prints the graph's
size, every circle and every private import.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("orchestrator", "gateway", "exudyn_model", "fmus")

# Import circles and private names taken across modules that are known and accepted: none
# today. The test fails on any that is not listed here; an entry that no longer occurs is
# reported, to be removed.
KNOWN_CIRCLES: set[tuple[str, ...]] = set()
KNOWN_PRIVATE: set[str] = set()


def _unlined(entry: str) -> str:
    """ "file:line: text" -> "file: text" (lines move; the import is what is known)."""
    file, _, rest = entry.partition(":")
    return f"{file}:{rest.partition(':')[2]}"


def our_modules() -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of our packages."""
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of a dotted name that is one of our modules."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, str, int]]:
    """(imported module, imported name or "", line) for every import of one of our modules."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _resolve(alias.name, modules)
                if target:
                    out.append((target, "", node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:  # `from gateway import loop`: the module gateway.loop
                    out.append((sub, "", node.lineno))
                else:
                    target = _resolve(base, modules)
                    if target:
                        out.append((target, alias.name, node.lineno))
        elif (
            isinstance(node, ast.Call)
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and (
                (isinstance(node.func, ast.Name) and node.func.id == "__import__")
                or (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
            )
        ):
            target = _resolve(node.args[0].value, modules)
            if target:
                out.append((target, "", node.lineno))
    return out


def private_attributes(
    module: str, path: Path, modules: dict[str, Path]
) -> list[tuple[str, str, int]]:
    """(our module, private name, line) for every `m._name` where `m` is bound to another of
    our modules (`import orchestrator.scenario.reader as m`, `from orchestrator.scenario
    import reader`) or spelled out (`orchestrator.scenario.reader._name`): a private name
    taken by attribute, which `from m import _name` would have shown."""
    tree = ast.parse(path.read_text(), str(path))
    bound: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name in modules:
                    bound[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                if sub in modules:
                    bound[alias.asname or alias.name] = sub
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        if not node.attr.startswith("_") or node.attr.startswith("__"):
            continue
        target = _dotted(node.value)
        target = bound.get(target, target) if target else None
        if target in modules and target != module:
            out.append((target, node.attr, node.lineno))
    return out


def _dotted(node: ast.AST) -> str | None:
    """ "a.b.c" for the expression a.b.c, None for anything else."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def import_graph() -> tuple[dict[str, set[str]], list[str]]:
    """module -> the modules it imports (itself and its own packages left out), and every
    `from <our module> import _private` of another module as "file:line: ..."."""
    modules = our_modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    private = []
    for module, path in modules.items():
        for target, name, line in imports_of(module, path, modules):
            if target == module or module.startswith(target + "."):
                continue  # a package's own __init__ runs first anyway
            graph[module].add(target)
            if name.startswith("_") and not name.startswith("__"):
                rel = path.relative_to(REPO)
                private.append(f"{rel}:{line}: from {target} import {name}")
        for target, name, line in private_attributes(module, path, modules):
            private.append(f"{path.relative_to(REPO)}:{line}: {target}.{name}")
    return graph, private


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_no_import_circle():
    graph, _ = import_graph()
    assert len(graph) > 50  # the walk found our modules
    new = [c for c in cycles(graph) if tuple(c) not in KNOWN_CIRCLES]
    assert not new, "import circles:\n" + "\n".join(" <-> ".join(c) for c in new)


def test_no_private_name_imported_from_another_module():
    _, private = import_graph()
    new = [p for p in private if _unlined(p) not in KNOWN_PRIVATE]
    assert not new, "private names imported across modules:\n" + "\n".join(new)


def test_the_checker_sees_a_lazy_import_and_a_circle(tmp_path):
    """The check bites: a function-level import is an edge, a two-module loop is found."""
    graph = {"a": {"b"}, "b": {"a"}, "c": {"a"}}
    assert cycles(graph) == [["a", "b"]]
    modules = {"orchestrator.x": tmp_path / "x.py", "orchestrator.y": tmp_path / "y.py"}
    modules["orchestrator.x"].write_text("def f():\n    from orchestrator.y import _g\n")
    assert imports_of("orchestrator.x", modules["orchestrator.x"], modules) == [
        ("orchestrator.y", "_g", 2)
    ]


def test_the_checker_sees_a_private_name_taken_by_attribute(tmp_path):
    """`m._name` of another of our modules counts as a private import, however `m` is bound;
    a module's own `self._x` or an outside module's `argparse._X` does not."""
    modules = {"orchestrator.x": tmp_path / "x.py", "orchestrator.y": tmp_path / "y.py"}
    modules["orchestrator.y"].write_text("")
    modules["orchestrator.x"].write_text(
        "import argparse\nimport orchestrator.y as why\nfrom orchestrator import y\n"
        "import orchestrator.y\n\n\ndef f(self):\n"
        "    return why._a, y._b, orchestrator.y._c, self._d, argparse._SubParsersAction\n"
    )
    found = private_attributes("orchestrator.x", modules["orchestrator.x"], modules)
    assert sorted(found) == [("orchestrator.y", n, 8) for n in ("_a", "_b", "_c")]


if __name__ == "__main__":
    graph, private = import_graph()
    found = cycles(graph)
    edges = sum(len(v) for v in graph.values())
    print(f"{len(graph)} modules, {edges} import edges in {', '.join(PACKAGES)}")
    print(f"import circles: {len(found)}")
    for c in found:
        print("  " + " <-> ".join(c) + ("  (known)" if tuple(c) in KNOWN_CIRCLES else ""))
    print(f"private names imported across modules: {len(private)}")
    for p in private:
        print("  " + p + ("  (known)" if _unlined(p) in KNOWN_PRIVATE else ""))
    gone = KNOWN_CIRCLES - {tuple(c) for c in found}
    gone_private = KNOWN_PRIVATE - {_unlined(p) for p in private}
    for entry in sorted(gone) + sorted(gone_private):
        print(f"fixed, remove from the known list: {entry}")
    sys.exit(1 if found or private else 0)
