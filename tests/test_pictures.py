"""Pictures written one way: a legend strip's lines in their colours, PNG files whole and readable."""

import cv2
import numpy as np
import pytest

from groundmap._pictures import GREEN, LEGEND_GRAY, RED, legend_strip, save_figure, save_png


def test_a_legend_strip_has_a_band_per_line_drawn_in_its_colour():
    strip = legend_strip(300, [("right", GREEN), ("missed", RED)], line_px=22)
    assert strip.shape == (22 * 2 + 12, 300, 3) and strip.dtype == np.uint8
    assert (strip[:, -20:] == LEGEND_GRAY).all()                 # nothing written past the text
    for k, colour in enumerate((GREEN, RED)):
        band = strip[22 * k + 4:22 * k + 28].reshape(-1, 3)
        assert (band == colour).all(axis=1).any()                # the line's text, in its own colour
        other = (RED, GREEN)[k]
        assert not (band == other).all(axis=1).any()


def test_save_png_writes_the_picture_whole(tmp_path):
    image = np.random.default_rng(0).integers(0, 256, (40, 60, 3), dtype=np.uint8)
    path = save_png(image, tmp_path / "p.png")
    assert np.array_equal(cv2.imread(str(path)), image)
    assert [p.name for p in tmp_path.iterdir()] == ["p.png"]     # no temporary file left


def test_save_figure_writes_a_png_and_closes_the_figure(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    save_figure(fig, tmp_path / "f.png", dpi=50)
    assert cv2.imread(str(tmp_path / "f.png")).shape[:2] == (50, 100)
    assert not plt.fignum_exists(fig.number)
