"""The benchmark matrix: a TOML file expanded into frozen run definitions.

As in ann-benchmarks, the matrix is data; it expands into frozen
definitions — one :class:`RunGroup` per (dataset, method), each of which
builds its map once and runs a fixed tuple of :class:`Trial` (query × cut)
against it. Definitions are what is stored, skipped when finished and sent to
workers, so they carry no live objects.

The file (default: ``bench/matrix.toml``, shipped with the package)::

    tolerance_mm = 10
    crops = ["200x300", "120x160", "60x120"]
    parts = ["full", "top", "middle", "bottom"]
    methods = ["gray9", "log", { label = "log_s05", method = "log", config = { log_sigma = 0.5 } }]

    [datasets.default]
    survey = "data/default/survey.mcap"
    queries = "data/default/queries.mcap"
    offmap = "data/default/offmap.mcap"          # optional
    hard = "data/default/hard.mcap"              # optional: a second on-map query set
    mm_per_px = 1.25                             # optional: only when the files do not say
    synthetic = { floor = "parquet", seed = 0 }  # optional: record the files when missing

Relative paths are relative to the current directory.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from ..errors import UserError
from ._crops import Cut, check_parts, parse_crop
from ._truth import WITHIN

QUERIES, HARD_SET, OFFMAP_SET = "queries", "hard", "offmap"
_TOP_KEYS = {"tolerance_mm", "crops", "parts", "methods", "datasets"}
_DATASET_KEYS = {"survey", "queries", "offmap", "hard", "mm_per_px", "synthetic"}
_METHOD_KEYS = {"label", "method", "config"}


def _frozen(table: dict) -> str:
    """A TOML table as canonical JSON: immutable, hashable and ready to store."""
    return json.dumps(table, sort_keys=True)


@dataclass(frozen=True)
class DatasetSpec:
    """A survey/queries pair (plus optional off-map and hard queries) and its scale."""

    name: str
    survey: str
    queries: str
    offmap: str | None = None
    mm_per_px: float | None = None
    synthetic: str = "{}"
    hard: str | None = None

    def recipe(self) -> dict:
        """Keyword arguments for ``record_dataset`` when the files are missing (empty: never record)."""
        return json.loads(self.synthetic)

    def paths(self) -> list[Path]:
        return [Path(p) for p in (self.survey, self.queries, self.offmap, self.hard) if p]

    def set_paths(self) -> dict[str, str]:
        """The query sessions by set name (those the dataset has)."""
        return {name: path for name, path in ((QUERIES, self.queries), (HARD_SET, self.hard),
                                              (OFFMAP_SET, self.offmap)) if path}


@dataclass(frozen=True)
class MethodSpec:
    """A registered method under a row label, with config overrides."""

    label: str
    method: str
    config: str = "{}"

    def config_dict(self) -> dict:
        return json.loads(self.config)

    def instantiate(self):
        """The configured :class:`methods.Method` (a UserError for unknown names or keys)."""
        from .. import methods

        return methods.get(self.method, **self.config_dict())


@dataclass(frozen=True)
class Trial:
    """One locate call: a cut of one query of one set."""

    set: str
    query: int
    cut: Cut


@dataclass(frozen=True)
class RunGroup:
    """One (dataset, method): build the map once, run every trial against it."""

    dataset: DatasetSpec
    method: MethodSpec
    crops: tuple[str, ...]
    parts: tuple[str, ...]

    @property
    def name(self) -> str:
        return f"{self.dataset.name}__{self.method.label}"

    def trials(self, splits, n_offmap: int, full: tuple[Cut, ...], partial: tuple[Cut, ...], *,
               n_hard: int = 0) -> tuple[Trial, ...]:
        """Expand into trials: every query × full crop, within-column queries × parts
        (Table 5.4 is within columns only), every hard query × full crop, every off-map query × full crop."""
        out = [Trial(QUERIES, q, cut) for cut in full for q in range(len(splits))]
        out += [Trial(QUERIES, q, cut) for cut in partial for q, s in enumerate(splits) if s == WITHIN]
        out += [Trial(HARD_SET, q, cut) for cut in full for q in range(n_hard)]
        out += [Trial(OFFMAP_SET, q, cut) for cut in full for q in range(n_offmap)]
        return tuple(out)

    def identity(self) -> str:
        """A JSON string that changes whenever the group's raw results would."""
        return json.dumps({"dataset": self.dataset.name, "method": self.method.method,
                           "config": self.method.config_dict(), "crops": self.crops,
                           "parts": self.parts, "mm_per_px": self.dataset.mm_per_px,
                           "files": self._files()}, sort_keys=True)

    def map_identity(self) -> str:
        """A JSON string that changes whenever the group's map would: the dataset, the method and its
        build-time config only, so that every locate variant of a method shares one map."""
        return json.dumps({"dataset": self.dataset.name, "mm_per_px": self.dataset.mm_per_px,
                           "files": self._files(), "map": self.method.instantiate().map_identity()},
                          sort_keys=True)

    def _files(self) -> dict:
        files = {}
        for path in self.dataset.paths():
            stat = path.stat() if path.exists() else None
            files[str(path)] = [stat.st_size, stat.st_mtime_ns] if stat else None
        return files


@dataclass(frozen=True)
class Matrix:
    """The whole benchmark: datasets × methods, with the cuts and the tolerance."""

    datasets: tuple[DatasetSpec, ...]
    methods: tuple[MethodSpec, ...]
    crops: tuple[str, ...]
    parts: tuple[str, ...]
    tolerance_mm: float

    def groups(self) -> tuple[RunGroup, ...]:
        """All run groups, dataset by dataset."""
        return tuple(RunGroup(d, m, self.crops, self.parts) for d in self.datasets for m in self.methods)


def default_matrix_path():
    """The matrix shipped with the package."""
    return resources.files("groundmap.bench") / "matrix.toml"


def _method_spec(entry, where: str) -> MethodSpec:
    if isinstance(entry, str):
        return MethodSpec(entry.strip(), entry.strip())
    if isinstance(entry, dict):
        unknown = set(entry) - _METHOD_KEYS
        if unknown or "method" not in entry:
            raise UserError(f"{where}: a method table needs 'method' and may have 'label', 'config'; "
                            f"got {sorted(entry)}")
        config = entry.get("config", {})
        if not isinstance(config, dict):
            raise UserError(f"{where}: 'config' of {entry['method']!r} must be a table")
        return MethodSpec(str(entry.get("label", entry["method"])), str(entry["method"]), _frozen(config))
    raise UserError(f"{where}: a method is a name or a table {{label, method, config}}, got {entry!r}")


def files_folder(source) -> Path | None:
    """The folder that relative paths of the matrix or suite file ``source`` start from.

    A user's file names its recordings relative to itself, so it runs from
    any working directory; the files shipped with groundmap (``bench/*.toml``)
    name folders relative to the working directory (``None``), where
    ``make bench`` records its data.
    """
    folder = Path(str(source)).resolve().parent
    shipped = Path(str(resources.files("groundmap.bench"))).resolve()
    return None if folder == shipped else folder


def relative_to(folder: Path | None, path) -> str:
    """``path`` as given when absolute or ``folder`` is None, else inside ``folder``."""
    if path is None or folder is None or Path(str(path)).is_absolute():
        return path if path is None else str(path)
    return str(folder / str(path))


def _positive_number(value, what: str) -> float:
    """``value`` as a float when it is a finite number > 0 (not a bool, nan or inf), else a UserError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise UserError(f"{what} = {value!r}: must be a finite positive number")
    return float(value)


def check_table(table, known: set, where: str, label: str) -> None:
    """A UserError unless ``table`` (the TOML table ``label`` of ``where``) is a table of ``known`` keys only."""
    if not isinstance(table, dict):
        raise UserError(f"{where}: {label} must be a table")
    unknown = set(table) - known
    if unknown:
        raise UserError(f"{where}: {label} has unknown key(s) {sorted(unknown)}; known: {sorted(known)}")


def _dataset_spec(name: str, table, where: str, folder: Path | None = None) -> DatasetSpec:
    check_table(table, _DATASET_KEYS, where, f"[datasets.{name}]")
    for key in ("survey", "queries"):
        if key not in table:
            raise UserError(f"{where}: [datasets.{name}] lacks {key!r}")
    scale = table.get("mm_per_px")
    if scale is not None:
        _positive_number(scale, f"{where}: [datasets.{name}] mm_per_px")
    return DatasetSpec(name, relative_to(folder, table["survey"]), relative_to(folder, table["queries"]),
                       relative_to(folder, table.get("offmap")), None if scale is None else float(scale),
                       _frozen(table.get("synthetic", {})), relative_to(folder, table.get("hard")))


def parse_matrix(data: dict, where: str = "matrix", folder: Path | None = None) -> Matrix:
    """Build a :class:`Matrix` from the parsed TOML ``data``; ``where`` names the source in errors,
    relative dataset paths start from ``folder`` (:func:`files_folder`; None: the working directory)."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise UserError(f"{where}: unknown key(s) {sorted(unknown)}; known: {sorted(_TOP_KEYS)}")
    missing = _TOP_KEYS - set(data)
    if missing:
        raise UserError(f"{where}: missing key(s) {sorted(missing)}")
    crops = tuple(str(c) for c in data["crops"])
    for crop in crops:
        parse_crop(crop)
    methods = tuple(_method_spec(m, where) for m in data["methods"])
    labels = [m.label for m in methods]
    if len(set(labels)) != len(labels):
        raise UserError(f"{where}: method labels must be unique, got {labels}")
    datasets = data["datasets"]
    if not isinstance(datasets, dict) or not datasets:
        raise UserError(f"{where}: [datasets] must hold at least one [datasets.NAME] table")
    tolerance = _positive_number(data["tolerance_mm"], f"{where}: tolerance_mm")
    return Matrix(tuple(_dataset_spec(n, t, where, folder) for n, t in datasets.items()), methods, crops,
                  check_parts(data["parts"]), float(tolerance))


def check_runnable(matrix: Matrix) -> None:
    """Refuse unknown methods, config fields and synthetic recipes before any work is done.

    Raises
    ------
    UserError
        Naming the method label or dataset and the bad name or value.
    """
    import inspect

    from ..datasets.synthetic._dataset import FLOORS, record_dataset

    for spec in matrix.methods:
        spec.instantiate()
    parameters = inspect.signature(record_dataset).parameters
    open_ended = any(p.kind is p.VAR_KEYWORD for p in parameters.values())
    allowed = set(parameters) - {"out_dir", "progress", "camera", "lighting", "plan"}
    for spec in matrix.datasets:
        recipe = spec.recipe()
        unknown = [] if open_ended else sorted(set(recipe) - allowed)
        if unknown:
            raise UserError(f"[datasets.{spec.name}] synthetic: unknown key(s) {unknown}; known: {sorted(allowed)}")
        odd = [key for key, value in recipe.items() if isinstance(value, float) and not math.isfinite(value)]
        if odd:
            raise UserError(f"[datasets.{spec.name}] synthetic: {odd[0]} = {recipe[odd[0]]!r}: must be a finite number")
        if recipe and recipe.get("floor", "parquet") not in FLOORS:
            raise UserError(f"[datasets.{spec.name}] synthetic: floor {recipe['floor']!r} is not one of "
                            f"{', '.join(FLOORS)}")


def read_toml(source, kind: str) -> dict:
    """The parsed TOML file ``source``; a UserError naming the ``kind`` of file when it is missing or bad."""
    try:
        return tomllib.loads(source.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise UserError(f"{source}: no such {kind} file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source}: not valid TOML ({exc})") from exc


def load_matrix(path=None) -> Matrix:
    """Read a matrix file (default: the packaged ``bench/matrix.toml``)."""
    source = default_matrix_path() if path is None else Path(path)
    return parse_matrix(read_toml(source, "matrix"), str(source), files_folder(source))


def with_overrides(matrix: Matrix, *, methods=None, crops=None, parts=None, tolerance_mm=None,
                   datasets=None, survey=None, queries=None, offmap=None, mm_per_px=None) -> Matrix:
    """The matrix with command-line choices applied (``None`` keeps the file's value).

    ``survey``/``queries`` replace the matrix's datasets with one dataset named
    after the survey's folder; ``datasets`` keeps only the named ones.
    """
    if methods is not None:
        matrix = replace(matrix, methods=tuple(_method_spec(m, "--methods") for m in methods))
    if crops is not None:
        for crop in crops:
            parse_crop(crop)
        matrix = replace(matrix, crops=tuple(crops))
    if parts is not None:
        matrix = replace(matrix, parts=check_parts(parts))
    if tolerance_mm is not None:
        if tolerance_mm <= 0:
            raise UserError(f"--tolerance-mm {tolerance_mm}: must be > 0")
        matrix = replace(matrix, tolerance_mm=float(tolerance_mm))
    if (survey is None) != (queries is None):
        raise UserError("--survey and --queries go together; give both or neither")
    if survey is not None:
        name = Path(survey).resolve().parent.name or "custom"
        matrix = replace(matrix, datasets=(DatasetSpec(name, str(survey), str(queries), offmap),))
    elif offmap is not None:
        matrix = replace(matrix, datasets=tuple(replace(d, offmap=str(offmap)) for d in matrix.datasets))
    if datasets is not None:
        known = {d.name: d for d in matrix.datasets}
        unknown = [n for n in datasets if n not in known]
        if unknown:
            raise UserError(f"--datasets {unknown}: not in the matrix; known: {', '.join(known)}")
        matrix = replace(matrix, datasets=tuple(known[n] for n in datasets))
    if mm_per_px is not None:
        if mm_per_px <= 0:
            raise UserError(f"--mm-per-px {mm_per_px}: must be > 0")
        matrix = replace(matrix, datasets=tuple(replace(d, mm_per_px=float(mm_per_px)) for d in matrix.datasets))
    return matrix
