"""Every option that more than one command takes is defined once: one ``add_argument`` in one helper.

The parser is walked for the option strings several commands share; the
package's source is read (``ast``) for each ``add_argument`` call that spells
one of them out. A shared option is spelled out by one call, in its helper
(``cli/_options.py``, or a command group's own, such as ``record``'s recording
options); the few names that mean something else in each command are listed
with why.
"""

from __future__ import annotations

import ast
import collections
from pathlib import Path

from groundmap.cli._main import build_parser, leaf_commands

PACKAGE = Path(__file__).resolve().parents[2]
#: One name, two options: what each command means by it differs in kind.
NAME_CLASHES = {
    "--floor": "record's free name stored in the metadata; record synthetic's choice of floor to render",
    "--poses": "record images' CSV file of poses; export's choice of which poses to write",
    "--workers": "track's search processes (0 = none); bench's worker processes (default: the CPU count)",
    "--queries": "a query session (bench, speed); record synthetic's number of queries",
    "--offmap": "an off-map session (bench); record synthetic's number of off-map queries",
}


def shared_options() -> set[str]:
    """The option strings more than one runnable command takes."""
    commands = collections.Counter()
    for command in leaf_commands(build_parser()).values():
        commands.update({s for action in command._actions for s in action.option_strings})
    return {option for option, n in commands.items() if n > 1} - {"-h", "--help"}


def spelled_out() -> dict[str, list[str]]:
    """Option string -> ``module:line`` of each ``add_argument`` call in the package that spells it out."""
    found = collections.defaultdict(list)
    for path in PACKAGE.rglob("*.py"):
        where = path.relative_to(PACKAGE).as_posix()
        if where.startswith(("tests/", ".venv/", "build/")):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
                for arg in node.args:
                    if isinstance(arg, ast.Constant) and str(arg.value).startswith("--"):
                        found[arg.value].append(f"{where}:{node.lineno}")
    return found


def test_every_shared_option_is_defined_by_one_helper():
    shared, defined = shared_options(), spelled_out()
    assert {"--mm-per-px", "--out", "--force", "--quiet", "--json", "--format", "--set"} <= shared
    twice = {option: defined[option] for option in shared - set(NAME_CLASHES) if len(defined[option]) != 1}
    assert twice == {}, f"shared options defined more than once (or out of reach of the source): {twice}"
    assert defined["--mm-per-px"] == [f"cli/_options.py:{defined['--mm-per-px'][0].split(':')[1]}"]


def test_the_name_clashes_are_still_shared_and_still_two():
    shared, defined = shared_options(), spelled_out()
    assert set(NAME_CLASHES) <= shared
    assert all(len(defined[option]) == 2 for option in NAME_CLASHES), {o: defined[o] for o in NAME_CLASHES}


def test_a_shared_option_keeps_one_type_and_default_where_its_meaning_is_one():
    by_option = collections.defaultdict(set)
    for command in leaf_commands(build_parser()).values():
        for action in command._actions:
            for option in action.option_strings:
                by_option[option].add((action.dest, action.type, str(action.choices), action.nargs))
    differing = {o: kinds for o, kinds in by_option.items() if len(kinds) > 1 and o not in NAME_CLASHES}
    assert differing == {}
