"""The package's code stays readable in pieces: no module over 400 lines, no function over 60.

A function's length is its body's, from its first statement after the
docstring to its last line; the tree is read from the source (``ast``), every
module of the package, its command line and plumbing included.
"""

from __future__ import annotations

import ast

from support.paths import REPO

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
NOT_PACKAGE = {"tests", "docs", "results", "data", "data-own", "build"}


def package_modules():
    for path in sorted(REPO.rglob("*.py")):
        parts = path.relative_to(REPO).parts
        if parts[0] not in NOT_PACKAGE and not any(part.startswith(".") for part in parts):
            yield path


def function_lengths(tree: ast.AST):
    """``(name, line, body lines)`` of every function, its docstring left out."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                body = body[1:]
            if body:
                yield node.name, node.lineno, body[-1].end_lineno - body[0].lineno + 1


def test_function_lengths_count_the_body_without_its_docstring():
    tree = ast.parse('def f():\n    """Doc\n    string."""\n    a = 1\n    return a\n\n\ndef g():\n    """Only a docstring."""\n')
    assert list(function_lengths(tree)) == [("f", 1, 2)]


def test_no_module_over_400_lines_and_no_function_over_60():
    modules = list(package_modules())
    assert len(modules) > 100, "the package's modules were not found"
    long_modules, long_functions = [], []
    for path in modules:
        text = path.read_text(encoding="utf-8")
        where = path.relative_to(REPO)
        if len(text.splitlines()) > MAX_MODULE_LINES:
            long_modules.append(f"{where}: {len(text.splitlines())} lines")
        long_functions += [f"{where}:{line} {name}: {length} lines"
                           for name, line, length in function_lengths(ast.parse(text)) if length > MAX_FUNCTION_LINES]
    assert not long_modules, f"split these modules (at most {MAX_MODULE_LINES} lines): {long_modules}"
    assert not long_functions, f"split these functions (at most {MAX_FUNCTION_LINES} lines): {long_functions}"
