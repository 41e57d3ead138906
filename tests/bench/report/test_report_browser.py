"""The results site in a real browser: headless Chromium opens the committed site's index and a page
of each kind from the file system and finds no console error, no empty plot, no broken link or picture.

Chromium is the system's (``make browser``). Without it the test is skipped
with its reason, except in CI (``CI=true``), where a skip would hide a
broken site: there it fails.
"""

from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from groundmap.bench.report._chromium import find_chromium
from support.report import RESULTS

SITE = RESULTS / "site"
#: Clicks a column's header of the index's floors x methods table twice; the column's sort keys after each.
SORT = """(() => {
  const table = document.getElementById('floors-methods');
  const heads = Array.from(table.tHead.rows[0].cells);
  const keys = column => Array.from(table.tBodies[0].rows, row => row.cells[column].dataset.sort);
  const order = name => { const k = heads.findIndex(h => h.textContent === name); heads[k].click();
                          const up = keys(k); heads[k].click(); return [up, keys(k)]; };
  return JSON.stringify({method: order('i20_ratio_global'), floor: order('floor')});
})()"""
PAGES = ["index.html", "floor-default-default.html", "floor-suite-laminate.html", "method-i20_ratio_global.html",
         "tracking-tracking-asphalt.html"]


@pytest.fixture(scope="module")
def visited(tmp_path_factory):
    if find_chromium() is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("no chromium in CI: `make browser` must run before `make test`")
        pytest.skip("no chromium on this machine (install it with `make browser`)")
    from support.browser_cdp import visit_pages

    shot = tmp_path_factory.mktemp("browser") / "index.png"
    return visit_pages([SITE / p for p in PAGES], screenshot=shot, scripts={SITE / "index.html": SORT}), shot


def _target(link: str) -> tuple[Path, str]:
    parsed = urlparse(link)
    assert parsed.scheme == "file", f"{link}: the site must not reach outside the file system"
    return Path(unquote(parsed.path)), parsed.fragment


@pytest.mark.parametrize("name", PAGES)
def test_the_page_opens_without_console_errors_and_draws_its_plots(visited, name):
    seen = visited[0][SITE / name]
    assert seen["errors"] == []
    if name.startswith("tracking-") and "error_mm" not in _drive(name):
        assert not seen["plots"]   # a tracking table written before the errors per frame were recorded
    else:
        assert seen["plots"], f"{name}: no plot"
    assert all(plot["marks"] > 0 for plot in seen["plots"]), seen["plots"]


def _drive(name: str) -> dict:
    import json

    rows = json.loads((RESULTS / "tracking" / "tracking.json").read_text())["rows"]
    return next(r for r in rows if name == f"tracking-tracking-{r['floor']}.html")


@pytest.mark.parametrize("name", PAGES)
def test_every_link_and_picture_resolves(visited, name):
    seen = visited[0][SITE / name]
    assert seen["links"]
    for link in seen["links"]:
        path, fragment = _target(link)
        assert path.is_file(), f"{name}: {link} does not resolve"
        if fragment and path.suffix == ".html":
            assert f'id="{fragment}"' in path.read_text(), f"{name}: {link} has no #{fragment}"
    assert all(image["ok"] for image in seen["images"]), [i["src"] for i in seen["images"] if not i["ok"]]


def test_a_click_on_a_header_sorts_the_index_by_that_column_and_again_the_other_way(visited):
    import json

    sorted_by = json.loads(visited[0][SITE / "index.html"]["script"])
    up, down = sorted_by["method"]
    numbers = [float(v) for v in up if v]
    assert len(numbers) >= 2 and numbers == sorted(numbers) and len(set(numbers)) > 1
    assert [float(v) for v in down if v] == sorted(numbers, reverse=True)
    up, down = sorted_by["floor"]
    assert up == sorted(up) and down == sorted(up, reverse=True)


def test_the_screenshot_of_the_index_is_a_picture_of_the_page(visited):
    import cv2

    picture = cv2.imread(str(visited[1]))
    assert picture is not None and picture.shape[1] >= 1000
    assert picture.std() > 10   # drawn, not blank
