"""The tracking table prepares a floor with the library calls that ``record synthetic`` and ``map build`` make."""

from __future__ import annotations

import inspect

import numpy as np

from groundmap.bench._tracking_table import prepare_map
from groundmap.cli import _synthetic
from groundmap.cli._main import main
from groundmap.datasets import write_session
from groundmap.datasets.synthetic import _dataset
from groundmap.methods import GroundMap
from support.surveys import make_survey


def test_a_floor_is_recorded_and_its_map_built_as_the_two_commands_do(tmp_path, monkeypatch):
    survey = make_survey(columns=2, stops=4, error_px=3, seed=5).session
    signature, asked = inspect.signature(_dataset.record_dataset), []

    def record(out, **options):   # a tiny survey in place of the floor's rendering; what was asked for, in full
        call = signature.bind(out, **options)
        call.apply_defaults()
        asked.append({k: v for k, v in call.arguments.items() if k not in ("out_dir", "progress")})
        out.mkdir(parents=True, exist_ok=True)
        write_session(survey, out / "survey.mcap", image_format="png")
        return {}

    monkeypatch.setattr(_dataset, "record_dataset", record)
    monkeypatch.setattr(_synthetic, "record_dataset", record)
    by_cli, by_table = tmp_path / "cli", tmp_path / "table"
    assert main(["record", "synthetic", "--floor", "terrazzo", "--floor-size-m", "2", "--queries", "1",
                 "--offmap", "0", "--out", str(by_cli / "grid"), "--quiet"]) == 0
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(by_cli / "grid" / "survey.mcap"),
                 "--out", str(by_cli / "floor.gmap"), "--quiet"]) == 0
    made = prepare_map({"floor": "terrazzo", "floor_size_mm": 2000.0}, by_table, quiet=True, method="i20_ratio")
    assert made == by_table / "floor.gmap" and (by_table / "floor.png").is_file()
    assert asked[0] == asked[1] and asked[1]["floor"] == "terrazzo" and asked[1]["floor_size_mm"] == 2000.0
    ours, theirs = GroundMap.load(made), GroundMap.load(by_cli / "floor.gmap")
    for field in ("features", "gray", "placements"):
        np.testing.assert_array_equal(np.asarray(getattr(ours, field)), np.asarray(getattr(theirs, field)))
    assert (by_table / "floor.png").read_bytes() == (by_cli / "floor.png").read_bytes()
    assert prepare_map({"floor": "terrazzo"}, by_table, quiet=True) == made and len(asked) == 2   # kept, not redone
