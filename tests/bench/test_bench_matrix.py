"""The matrix file: defaults, expansion into frozen definitions, and clear errors."""

import dataclasses

import numpy as np
import pytest

from groundmap.bench._crops import cuts_for
from groundmap.bench._matrix import RunGroup, load_matrix, parse_matrix, with_overrides
from groundmap.datasets import UserError

BASE = {"tolerance_mm": 10, "crops": ["20x30"], "parts": ["full"], "methods": ["gray9"],
        "datasets": {"d": {"survey": "s.mcap", "queries": "q.mcap"}}}


def test_default_matrix_holds_the_seven_methods_the_variants_and_the_default_dataset():
    matrix = load_matrix()
    assert [m.label for m in matrix.methods] == ["gray9", "gray17", "log", "i20_angle", "i20_ratio",
                                                 "i20_ratio_global", "log_global", "phase_corr", "orb"]
    assert matrix.crops == ("200x300", "120x160", "60x120") and matrix.tolerance_mm == 10.0
    (dataset,) = matrix.datasets
    assert dataset.offmap == "data/default/offmap.mcap" and dataset.recipe() == {"floor": "parquet", "seed": 0}
    for spec in matrix.methods:
        spec.instantiate()


def test_groups_expand_into_frozen_trials():
    matrix = parse_matrix({**BASE, "methods": ["gray9", {"label": "log2", "method": "log", "config": {}}],
                           "parts": ["full", "top", "middle", "bottom"]})
    groups = matrix.groups()
    assert [g.name for g in groups] == ["d__gray9", "d__log2"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        groups[0].crops = ()
    full, parts = cuts_for(matrix.crops, matrix.parts, (48, 60))
    splits = np.array(["within", "between", "within"], dtype=object)
    trials = groups[0].trials(splits, 2, full, parts)
    # every query × crop, within queries × 3 parts, off-map × crop
    assert len(trials) == 3 + 2 * 3 + 2
    assert {t.query for t in trials if t.cut.part == "top"} == {0, 2}
    assert hash(trials) == hash(groups[0].trials(splits, 2, full, parts))


def test_identity_changes_with_config_but_not_with_label_order():
    a = parse_matrix({**BASE, "methods": [{"method": "gray9", "config": {"a": 1, "b": 2}}]}).groups()[0]
    b = parse_matrix({**BASE, "methods": [{"method": "gray9", "config": {"b": 2, "a": 1}}]}).groups()[0]
    c = parse_matrix({**BASE, "methods": [{"method": "gray9", "config": {"a": 2, "b": 2}}]}).groups()[0]
    assert isinstance(a, RunGroup) and a.identity() == b.identity() != c.identity()


@pytest.mark.parametrize("change, message", [
    ({"colour": 1}, "unknown key"),
    ({"crops": ["20y30"]}, "HxW"),
    ({"parts": ["left"]}, "choose one or more"),
    ({"methods": ["gray9", "gray9"]}, "unique"),
    ({"methods": [{"label": "x"}]}, "needs 'method'"),
    ({"tolerance_mm": -1}, "positive"),
    ({"datasets": {"d": {"survey": "s"}}}, "lacks 'queries'"),
    ({"datasets": {"d": {"survey": "s", "queries": "q", "scale": 2}}}, "unknown key"),
])
def test_bad_matrix_is_a_user_error(change, message):
    with pytest.raises(UserError, match=message):
        parse_matrix({**BASE, **change}, "m.toml")


def test_bad_toml_file_names_the_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("crops = [")
    with pytest.raises(UserError, match="m.toml: not valid TOML"):
        load_matrix(path)


def test_command_line_overrides(tmp_path):
    matrix = with_overrides(load_matrix(), methods=["log"], crops=["10x10"], survey=tmp_path / "x" / "s.mcap",
                            queries=tmp_path / "x" / "q.mcap", mm_per_px=2.0, tolerance_mm=5)
    (dataset,) = matrix.datasets
    assert dataset.name == "x" and dataset.offmap is None and dataset.mm_per_px == 2.0
    assert [m.label for m in matrix.methods] == ["log"] and matrix.tolerance_mm == 5.0
    with pytest.raises(UserError, match="go together"):
        with_overrides(load_matrix(), survey="s.mcap")
    with pytest.raises(UserError, match="not in the matrix"):
        with_overrides(load_matrix(), datasets=["nope"])


def test_default_matrix_is_found_from_the_installed_package(tmp_path):
    """Outside the repository (no top-level ``bench`` on the path) the default matrix still loads."""
    import subprocess
    import sys

    code = "from groundmap.bench._matrix import load_matrix; print(len(load_matrix().methods))"
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) == 9


def test_relative_paths_of_a_users_matrix_start_from_its_folder(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "m.toml").write_text('tolerance_mm = 10\ncrops = ["20x30"]\nparts = ["full"]\nmethods = ["gray9"]\n'
                                   '[datasets.d]\nsurvey = "rec/s.mcap"\nqueries = "rec/q.mcap"\n'
                                   f'offmap = "{tmp_path / "abs" / "o.mcap"}"\n')
    monkeypatch.chdir(tmp_path)                     # run from elsewhere: the file's own folder counts
    (dataset,) = load_matrix("study/m.toml").datasets
    assert dataset.survey == str(folder / "rec" / "s.mcap") and dataset.queries == str(folder / "rec" / "q.mcap")
    assert dataset.offmap == str(tmp_path / "abs" / "o.mcap") and dataset.hard is None   # absolute: as given


def test_the_shipped_matrix_names_its_data_from_the_working_directory():
    (dataset,) = [d for d in load_matrix().datasets if d.name == "default"]
    assert dataset.survey == "data/default/survey.mcap"      # where `make bench` records it
