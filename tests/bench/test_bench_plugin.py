"""A third-party method, installed through the `groundmap.methods` entry point, benchmarked."""

from pathlib import Path

import pandas as pd

from support.bench import PLUGIN_DIR, TINY_ARGS, dataset_args, groundmap, make_dataset, use_plugin
from support.paths import REPO

DOC = REPO / "docs" / "adding-a-method.md"


def _bench_one(tmp_path, method: str):
    """``groundmap bench`` of one method on a tiny dataset: every within-column query correct."""
    paths = make_dataset(tmp_path / "data")
    out = tmp_path / "out"
    assert groundmap(["bench", *dataset_args(paths), *TINY_ARGS, "--methods", method,
                      "--workers", "1", "--out", str(out), "--quiet", "--no-figures"]) == 0
    trials = pd.read_csv(out / "trials.csv")
    assert set(trials["method"]) == {method} and len(trials) == 30
    assert trials.loc[trials["split"] == "within", "correct"].all()
    return out


def test_installed_plugin_is_discovered_and_benchmarked(tmp_path, monkeypatch, capsys):
    use_plugin(monkeypatch, tmp_path)
    from groundmap import methods

    cls = methods.available()["example_mean"]
    assert cls.__module__ == "example_plugin" and cls.name == "example_mean"
    out = _bench_one(tmp_path, "example_mean")
    assert "| example_mean |" in (out / "tables.md").read_text()


def test_unknown_method_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    use_plugin(monkeypatch, tmp_path)
    paths = make_dataset(tmp_path / "data")
    assert groundmap(["bench", *dataset_args(paths), "--methods", "example_mena", "--out",
                      str(tmp_path / "out"), "--quiet"]) == 2
    assert "unknown method 'example_mena'" in capsys.readouterr().err
    assert not (tmp_path / "out" / "groups").exists()


def test_the_documented_example_is_the_tested_package():
    assert (PLUGIN_DIR / "example_plugin.py").read_text() in DOC.read_text()
    assert 'example_mean = "example_plugin:MeanMosaicNCC"' in (PLUGIN_DIR / "pyproject.toml").read_text()


def test_a_config_and_features_make_a_method_that_runs_through_the_bench(tmp_path, monkeypatch):
    """The short plugin that opens docs/adding-a-method.md: the feature-method base does the rest."""
    use_plugin(monkeypatch, tmp_path)
    source = (PLUGIN_DIR / "gradient_plugin.py").read_text()
    assert len(source.splitlines()) <= 15
    first_block = DOC.read_text().split("```python\n", 1)[1].split("```", 1)[0]
    assert first_block == source
    _bench_one(tmp_path, "example_gradient")


def test_a_broken_plugin_is_one_warning_however_many_workers_load_it(tmp_path, monkeypatch, capfd):
    entries = use_plugin(monkeypatch, tmp_path)
    site = Path(entries[1])
    broken = site / "broken_plugin-0.1.dist-info"
    broken.mkdir()
    (broken / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (broken / "entry_points.txt").write_text("[groundmap.methods]\nbroken = no_such_module_for_groundmap:M\n")
    paths = make_dataset(tmp_path / "data")
    assert groundmap(["bench", *dataset_args(paths), "--crops", "24x32", "--parts", "full", "--methods",
                      "example_mean", "--workers", "2", "--out", str(tmp_path / "out"), "--quiet",
                      "--no-figures"]) == 0
    err = capfd.readouterr().err
    assert err.count("skipping method plugin broken") == 1 and "Warning" not in err, err
