"""The pages' frame: head, navigation, the provenance of the numbers, embedded plots, and the assets.

A page is a list of HTML parts between :func:`page`'s head and foot; a plot
is a ``<div>`` filled by Vega-Embed from the specification written into the
page (a page opened from the file system cannot fetch a JSON file, so the
data rides along in the page, and again in ``data/<page>.json`` to download).
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path

from ._runs import NOT_RECORDED

ASSETS = ("site.css", "sort.js")
VEGA_BUNDLE = "vega-bundle.js"


def write_assets(out: Path) -> None:
    """Copy the stylesheet and the table sorter, and write Vega, Vega-Lite and Vega-Embed as one file."""
    import altair as alt
    import vl_convert

    folder = out / "assets"
    folder.mkdir(parents=True, exist_ok=True)
    for name in ASSETS:
        (folder / name).write_text((resources.files("groundmap.bench.report") / "assets" / name).read_text())
    version = ".".join(alt.SCHEMA_VERSION.lstrip("v").split(".")[:2])
    (folder / VEGA_BUNDLE).write_text(vl_convert.javascript_bundle(vl_version=version))


def esc(value) -> str:
    """``value`` as HTML text."""
    return html.escape(str(value))


def chart(slug: str, spec: dict, title: str, note: str = "") -> str:
    """A plot: its title, a ``<div class="plot">`` and the Vega-Embed call with ``spec``."""
    data = json.dumps(spec, separators=(",", ":")).replace("</", "<\\/")
    caption = f'<p class="note">{esc(note)}</p>' if note else ""
    return (f'<section class="chart"><h3>{esc(title)}</h3><div class="plot" id="plot-{esc(slug)}"></div>{caption}'
            f'<script>vegaEmbed("#plot-{esc(slug)}", {data}, {{"actions": false}})'
            '.catch(function (error) { console.error(error); });</script></section>')


def _packages(packages: dict) -> str:
    return ", ".join(f"{name} {version}" for name, version in packages.items() if version) or NOT_RECORDED


def provenance_block(record: dict | None, source: str) -> str:
    """Commit, machine, package versions, command line and configuration hash of the run, each
    ``not recorded`` where the run did not write it."""
    record = record or {}
    machine = record.get("machine") or {}
    cores = machine.get("usable_cpus") or machine.get("cpus")
    memory = machine.get("memory_gb")
    machine_text = (f"{cores} cores, {memory if memory is not None else '? (memory ' + NOT_RECORDED + ')'} GB, "
                    f"{machine.get('cpu_model', '')}, {machine.get('platform', '')}" if machine else NOT_RECORDED)
    fields = [("source", source), ("commit", record.get("commit") or NOT_RECORDED), ("machine", machine_text),
              ("load average at the start", machine.get("load_average", NOT_RECORDED)),
              ("packages", _packages(record.get("packages") or {})),
              ("command line", record.get("command") or NOT_RECORDED),
              ("configuration hash", record.get("config_hash") or NOT_RECORDED),
              ("recorded", record.get("recorded_at") or NOT_RECORDED)]
    items = "".join(f"<dt>{esc(k)}</dt><dd><code>{esc(v)}</code></dd>" for k, v in fields)
    return f'<details class="provenance" open><summary>{esc(source)}</summary><dl>{items}</dl></details>'


def page(title: str, parts: list[str], *, provenance: str = "", data_file: str | None = None) -> str:
    """A whole HTML page: the navigation back to the index, ``parts``, the provenance and the data link."""
    data = f'<p class="downloads">This page\'s data: <a href="{esc(data_file)}">JSON</a></p>' if data_file else ""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{esc(title)} · groundmap results</title>"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<link rel="stylesheet" href="assets/site.css"><script src="assets/{VEGA_BUNDLE}"></script>'
            '<script src="assets/sort.js" defer></script></head>\n<body>'
            '<nav><a href="index.html">groundmap results</a></nav>'
            f"<main><h1>{esc(title)}</h1>\n" + "\n".join(parts)
            + f"\n<h2>Where these numbers come from</h2>\n{provenance}\n{data}</main></body></html>\n")


def image(src: str, alt_text: str) -> str:
    """A picture of the run (a relative path to the run's own PNG)."""
    return f'<figure><img src="{esc(src)}" alt="{esc(alt_text)}"><figcaption>{esc(alt_text)}' \
           "</figcaption></figure>"


def missing(what: str, why: str) -> str:
    """What a page would show, and that the run did not record it."""
    return f'<p class="missing"><strong>{esc(what)}:</strong> {NOT_RECORDED} ({esc(why)}).</p>'
