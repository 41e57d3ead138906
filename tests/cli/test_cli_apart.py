"""The command line lives in ``cli/`` alone: no library module imports it or parses arguments."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

from groundmap.cli._main import CLI_MODULES

PACKAGE = Path(__file__).resolve().parents[2]


def library_modules():
    """``(path, tree)`` of every module of the package outside ``cli/`` (and the tests)."""
    for path in sorted(PACKAGE.rglob("*.py")):
        where = path.relative_to(PACKAGE).parts
        if where[0] in ("cli", "tests", "build", "docs") or any(part.startswith(".") for part in where):
            continue
        yield path.relative_to(PACKAGE).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


def imported(tree: ast.AST, module: str) -> set[str]:
    """The absolute names ``tree`` (the module at ``module``, a path) imports, relative imports resolved."""
    package = ["groundmap", *Path(module).parent.parts]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            parent = ".".join([*base, *([node.module] if node.module else [])])
            names |= {parent, *(f"{parent}.{alias.name}" for alias in node.names)}   # `from groundmap import cli`
    return names


def test_no_library_module_imports_the_command_line_or_argparse():
    offending = {}
    modules = list(library_modules())
    assert len(modules) > 100, "the package's modules were not found"
    for module, tree in modules:
        names = imported(tree, module)
        bad = sorted(n for n in names if n == "argparse" or n == "groundmap.cli" or n.startswith("groundmap.cli."))
        if bad:
            offending[module] = bad
    assert offending == {}


def test_the_parser_is_built_from_cli_modules_only():
    assert CLI_MODULES and all(name.startswith("groundmap.cli._") for name in CLI_MODULES)
    assert all(callable(importlib.import_module(name).register) for name in CLI_MODULES)
