"""No import circle among the package's modules, lazy imports inside functions included.

The graph is read from the source (``ast``), not by importing, so a circle that
only works because of an import order or a function-level import still shows.
An import edge goes to the most specific module named (``from a.b import c``
is an edge to ``a.b.c`` when that is a module, else to ``a.b``); imports under
``if TYPE_CHECKING:`` do not run and are not edges. Circles that are known and
still to be broken are listed in ``KNOWN_CIRCLES``; the test prints the ones it
still finds, and fails on any other circle (a new one, or two known ones that
have grown into one).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "groundmap"
ROOT = Path(__file__).resolve().parent.parent        # the repository root is the package
SKIP = {"tests", "docs", "results", "data", "data-own", "build"}

# Each entry: the modules of one known circle (a strongly connected part of the import graph).
# Remove an entry when its circle is broken; the list should shrink to empty.
KNOWN_CIRCLES: list[frozenset[str]] = []


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Every module of the package by dotted name (``groundmap.methods._base``), packages by their ``__init__``."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).parts
        if parts[0] in SKIP or any(part.startswith(".") for part in parts):
            continue
        names = list(parts[:-1]) + ([] if path.name == "__init__.py" else [path.stem])
        found[".".join([PACKAGE, *names])] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST):
    """Every import statement that can run (function bodies included, ``TYPE_CHECKING`` blocks not)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _base(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    parts = parts[:len(parts) - (node.level - 1)]
    return ".".join(parts + ([node.module] if node.module else []))


def import_graph(files: dict[str, Path] | None = None) -> dict[str, set[str]]:
    """Module → the package modules it imports."""
    files = module_files() if files is None else files
    graph: dict[str, set[str]] = {name: set() for name in files}
    for module, path in files.items():
        is_package = path.name == "__init__.py"
        for node in _imports(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = _base(module, is_package, node)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            for target in targets:
                while target and target not in files:      # `import a.b.c` where c is a name
                    target = target.rpartition(".")[0]
                if target and target != module:
                    graph[module].add(target)
    return graph


def circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected parts with more than one module (Tarjan's algorithm, iterative)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                part = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    part.add(member)
                    if member == node:
                        break
                if len(part) > 1:
                    found.append(frozenset(part))
    return found


def _show(part: frozenset[str]) -> str:
    return " ↔ ".join(sorted(name.removeprefix(PACKAGE + ".") for name in part))


def test_the_graph_sees_relative_absolute_and_lazy_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .a import thing\n")
    (pkg / "sub" / "a.py").write_text("from ..b import f\nthing = 1\n")
    (pkg / "b.py").write_text("def f():\n    from groundmap.sub import a\n    return a\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import f\n")
    (pkg / "d.py").write_text("import groundmap.c as c\n")
    graph = import_graph(module_files(pkg))
    assert graph["groundmap.sub.a"] == {"groundmap.b"}
    assert graph["groundmap.b"] == {"groundmap.sub.a"}                # lazy, inside a function
    assert graph["groundmap.c"] == set()                              # TYPE_CHECKING only
    assert graph["groundmap.d"] == {"groundmap.c"}
    assert circles(graph) == [frozenset({"groundmap.sub.a", "groundmap.b"})]


def test_no_import_circle_beyond_the_known_ones():
    found = circles(import_graph())
    known = [part for part in found if any(part <= allowed for allowed in KNOWN_CIRCLES)]
    print(f"\nknown import circles still present ({len(known)} of {len(KNOWN_CIRCLES)} listed):")
    for part in known:
        print("  " + _show(part))
    new = [part for part in found if part not in known]
    assert not new, "import circle(s) not in KNOWN_CIRCLES: " + "; ".join(_show(part) for part in new)
