"""``groundmap bench`` and ``groundmap compare``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..datasets._outputs import same_file
from ..errors import UserError
from ._options import (
    SESSION_HELP,
    add_force_option,
    add_methods_and_crops_options,
    add_mm_per_px_option,
    add_out_option,
    add_queries_option,
    add_quiet_option,
    add_scheduler_option,
    add_settings_option,
    add_survey_option,
    count,
    names,
    positive,
)


def register(subparsers) -> None:
    """Add the ``bench`` and ``compare`` sub-commands."""
    p = subparsers.add_parser(
        "bench", help="run every method over the benchmark matrix and write the thesis's tables",
        description="Build each method's map once per dataset, locate every query crop and part in it, "
                    "and write DIR/trials.csv, DIR/tables.md (Tables 5.1-5.4 beside the thesis's), "
                    "DIR/summary.json and DIR/figures/. Finished (dataset, method) groups are kept "
                    "unless --force. Defaults come from the matrix file (see docs/benchmark.md).",
        epilog="example:\n  groundmap bench --suite bench/suite.toml --out results/suite   # the suite and its "
               "leaderboard; plain `groundmap bench` runs the thesis matrix")
    p.add_argument("--suite", type=Path, metavar="FILE",
                   help="run a suite of floors, each with normal, hard and off-map queries, and write a "
                        "leaderboard (e.g. bench/suite.toml; default --out results/suite; see docs/benchmark.md)")
    p.add_argument("--matrix", type=Path, metavar="FILE",
                   help="matrix TOML file with the defaults and datasets (default: the packaged "
                        "bench/matrix.toml)")
    add_survey_option(p, help=f"survey session, {SESSION_HELP}; with --queries replaces the matrix's "
                                           "datasets (default: data/default/, recorded when missing)")
    add_queries_option(p, help="query session with true poses")
    p.add_argument("--offmap", type=Path, metavar="SESSION", help="off-map query session for false-location rates "
                   "(default: the matrix dataset's, data/default/offmap.mcap)")
    p.add_argument("--datasets", type=names, metavar="A,B",
                   help="only these matrix datasets, or with --suite these floors (default: all)")
    add_methods_and_crops_options(p, methods_help="comma-separated registered methods (default: the matrix's)",
                                  crops_help="centred test areas (default: the matrix's 200x300,120x160,60x120)")
    p.add_argument("--parts", type=names, metavar="P,...",
                   help="any of full,top,middle,bottom; full runs the crops (default: all four)")
    add_mm_per_px_option(p, metavar="X", help="scale of sessions that do not record it")
    add_settings_option(p, metavar="FIELD=VALUE",
                        help="a config variant: set FIELD of every method of the run that has it (repeatable; VALUE "
                             "as in a matrix file: 24, 0.5, true, [1, 2], 'text'); its rows are labelled "
                             "method[FIELD=VALUE]")
    p.add_argument("--tolerance-mm", type=positive, metavar="MM",
                   help="a location is correct within this map-relative distance (default: the matrix's 10)")
    add_out_option(p, required=False, metavar="DIR",
                   help="output folder (default: results/default, with --suite results/suite)")
    p.add_argument("--workers", type=count, metavar="N", help="local worker processes (default: CPU count)")
    add_scheduler_option(p, help="run on a Dask cluster, e.g. tcp://HOST:PORT (workers must see the same paths)")
    add_force_option(p, help="redo finished groups and rebuild their maps")
    p.add_argument("--no-figures", action="store_true", help="skip the pictures")
    add_quiet_option(p)
    p.set_defaults(func=bench_command)

    c = subparsers.add_parser(
        "compare", help="per-cell differences between two benchmark runs",
        description="Print markdown tables of RUN_A -> RUN_B (+/- percentage points) for Tables 5.1-5.4, "
                    "the median error and the off-map false-location rate, from each run's summary.json.")
    c.add_argument("run_a", type=Path, metavar="RUN_A", help="first run folder (e.g. results/default)")
    c.add_argument("run_b", type=Path, metavar="RUN_B", help="second run folder")
    c.set_defaults(func=compare_command)


def suite_command(args) -> int:
    """``groundmap bench --suite FILE``: the suite's runs, leaderboard, tables and figures."""
    from ..bench._matrix import with_overrides
    from ..bench._suite import load_suite, run_suite, with_suite_overrides
    from ..bench._tables import error_warnings

    clashing = [f"--{name.replace('_', '-')}" for name in ("matrix", "survey", "queries", "offmap", "parts")
                if getattr(args, name) is not None]
    if clashing:
        raise UserError(f"{', '.join(clashing)}: not with --suite (the suite file names its floors and sets)")
    suite = load_suite(args.suite)
    matrix = with_overrides(suite.matrix, methods=args.methods, crops=args.crops, tolerance_mm=args.tolerance_mm,
                            datasets=args.datasets, mm_per_px=args.mm_per_px)
    suite = with_suite_overrides(suite, with_settings(matrix, args.settings))
    out = args.out or Path("results/suite")
    summary = run_suite(suite, out, workers=args.workers, scheduler=args.scheduler, force=args.force,
                        progress=not args.quiet, figures=not args.no_figures)
    for floor, errors in summary["trial_errors"].items():
        for line in error_warnings(errors, floor):
            print(line, file=sys.stderr)
    failed = f", {len(summary['failures'])} failed group(s)" if summary["failures"] else ""
    print(f"suite: {len(summary['floors'])} floors x {len(summary['methods'])} methods{failed} -> "
          f"{out}/leaderboard.md, summary.json, <floor>/tables.md", file=sys.stderr)
    return 0


def _setting(item: str) -> tuple[str, object]:
    """``FIELD=VALUE`` with VALUE read as a TOML value, as a matrix file's ``config`` table reads it."""
    import tomllib

    key, sep, text = item.partition("=")
    key, text = key.strip(), text.strip()
    if not sep or not key or not text:
        raise UserError(f"--set {item!r}: write FIELD=VALUE, e.g. --set stop_search_px=24")
    try:
        return key, tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return key, text          # a bare word is text, as on `map build --set`


def with_settings(matrix, settings: list[str]):
    """The matrix with ``--set FIELD=VALUE`` applied to every method that has FIELD, each typed by the
    field (:func:`methods._config.typed_value`) and labelled ``label[FIELD=VALUE]``.

    Raises
    ------
    UserError
        A FIELD no method of the run has, or a VALUE of the wrong type.
    """
    import json
    from dataclasses import replace

    from .. import methods
    from ..methods._config import flat_fields, typed_value

    if not settings:
        return matrix
    pairs = [_setting(item) for item in settings]
    specs, used = [], set()
    for spec in matrix.methods:
        fields = {name: field for name, (_, field, _) in flat_fields(methods.get(spec.method).Config).items()}
        try:
            mine = {key: typed_value(fields[key], value) for key, value in pairs if key in fields}
        except UserError as exc:
            raise UserError(f"--set {exc}") from None
        used |= set(mine)
        if mine:
            label = spec.label + "[" + ",".join(f"{k}={v}" for k, v in mine.items()) + "]"
            spec = replace(spec, label=label, config=json.dumps({**spec.config_dict(), **mine}, sort_keys=True))
        specs.append(spec)
    unused = [key for key, _ in pairs if key not in used]
    if unused:
        raise UserError(f"--set {unused[0]}: no method of this run ({', '.join(m.label for m in matrix.methods)}) "
                        f"has a config field {unused[0]!r}; see `groundmap methods`")
    return replace(matrix, methods=tuple(specs))


def bench_command(args) -> int:
    from ..bench._matrix import load_matrix, with_overrides
    from ..bench._offmap_check import check_offmap_set
    from ..bench._plots import write_figures
    from ..bench._provenance import provenance
    from ..bench._runner import run_matrix
    from ..bench._tables import error_warnings, write_tables

    if args.suite is not None:
        return suite_command(args)
    args.out = args.out or Path("results/default")
    if args.survey is not None and args.queries is not None and same_file(args.survey, args.queries):
        raise UserError(f"--queries {args.queries}: is the survey; locating the survey's own pictures measures "
                        "nothing, give queries taken on another pass (a session recorded with --role queries)")
    matrix = with_overrides(load_matrix(args.matrix), methods=args.methods, crops=args.crops,
                            parts=args.parts, tolerance_mm=args.tolerance_mm, datasets=args.datasets,
                            survey=args.survey, queries=args.queries, offmap=args.offmap,
                            mm_per_px=args.mm_per_px)
    matrix = with_settings(matrix, args.settings)
    if args.offmap is not None:
        surveys = [Path(d.survey) for d in matrix.datasets if Path(d.survey).exists()]
        check_offmap_set(args.offmap, surveys, mm_per_px=args.mm_per_px)
    for run, trials in run_matrix(matrix, args.out, workers=args.workers, scheduler=args.scheduler,
                                  force=args.force, progress=not args.quiet):
        summary = write_tables(run.folder, trials, matrix.tolerance_mm, failures=run.failures,
                               free_path=run.free_path, provenance=provenance(matrix))
        if not args.no_figures:
            write_figures(run.folder, trials, summary, {g.method.label: run.map_file(g) for g in matrix.groups()
                                                        if g.dataset.name == run.spec.name})
        for line in error_warnings(summary["trial_errors"], run.spec.name):
            print(line, file=sys.stderr)
        print(f"{run.spec.name}: {len(trials)} trials -> {run.folder}/tables.md, trials.csv, summary.json"
              f"{'' if args.no_figures else ', figures/'}", file=sys.stderr)
    return 0


def compare_command(args) -> int:
    from ..bench._compare import compare_runs

    for run in (args.run_a, args.run_b):
        if not run.is_dir():
            raise UserError(f"{run}: no such run folder")
    print(compare_runs(args.run_a, args.run_b))
    return 0
