"""The site's plots as Vega-Lite specifications, made with altair (the site embeds Vega's own JS).

Each function takes the plot's rows (plain dicts, already computed by
:mod:`bench.report._metrics` or read from a run) and returns the
specification as a dict. Interactive where it helps: a click on a legend
entry picks methods, a menu picks the crop or method, hovering shows a
point's numbers (and a query's answer on the map plot).
"""

from __future__ import annotations

import altair as alt

WIDTH, HEIGHT = 560, 340


def _spec(chart, datasets: dict[str, list], **size) -> dict:
    """The chart's specification with its rows as top-level named ``datasets`` (altair validates the
    specification, not thousands of rows)."""
    spec = chart.properties(**{"width": WIDTH, "height": HEIGHT, **size}).to_dict()
    spec["datasets"] = datasets
    return spec


def _named(name: str):
    return alt.NamedData(name=name)


def _picked_methods():
    return alt.selection_point(fields=["method"], bind="legend")


def _menu(name: str, options: list[str]):
    return alt.param(name=name, value=options[0], bind=alt.binding_select(options=options, name=f"{name} "))


def heatmap(rows: list[dict]) -> dict:
    """Located right % per (floor, method); a click opens the floor's page."""
    chart = alt.Chart(_named("cells")).mark_rect().encode(
        x=alt.X("method:N", sort=None), y=alt.Y("floor:N", sort=None),
        color=alt.Color("located_right:Q", title="located right %", scale=alt.Scale(domain=[0, 100])),
        href="href:N",
        tooltip=["floor:N", "method:N", "crop:N", alt.Tooltip("located_right:Q", title="located right %"),
                 alt.Tooltip("false:Q", title="false %"), alt.Tooltip("declined:Q", title="declined %")])
    text = chart.mark_text(fontSize=9).encode(text="located_right:Q", color=alt.value("black"))
    return _spec(chart + text, {"cells": rows}, height=max(120, 26 * len({r["floor"] for r in rows})))


def error_curve(rows: list[dict], crops: list[str], field: str = "crop") -> dict:
    """Share of queries within e mm against e (0.1–100 mm, log axis), a line per method; menu: the
    rows' ``field`` (the crop on a floor's page, the floor on the index), among ``crops``."""
    picked, crop = _picked_methods(), _menu(field, crops)
    chart = alt.Chart(_named("curve")).mark_line(interpolate="step-after").encode(
        x=alt.X("mm:Q", scale=alt.Scale(type="log", domain=[0.1, 100]), title="error e (mm, log)"),
        y=alt.Y("pct:Q", scale=alt.Scale(domain=[0, 100]), title="% of on-map queries located within e"),
        color=alt.Color("method:N", sort=None), opacity=alt.condition(picked, alt.value(1), alt.value(0.12)),
        tooltip=["method:N", f"{field}:N", alt.Tooltip("mm:Q", title="e mm"), alt.Tooltip("pct:Q", title="% within")],
    ).add_params(picked, crop).transform_filter(alt.datum[field] == crop)
    return _spec(chart, {"curve": rows})


def precision_recall(curve: list[dict], marks: list[dict]) -> dict:
    """Precision against recall per method, every answer swept; a dot at the method's own decision."""
    picked = _picked_methods()
    base = alt.Chart(_named("curve")).mark_line().encode(
        x=alt.X("recall:Q", scale=alt.Scale(domain=[0, 100]), title="recall: right answers kept / on-map queries %"),
        y=alt.Y("precision:Q", scale=alt.Scale(domain=[0, 100]), title="precision: right / answers kept %"),
        color=alt.Color("method:N", sort=None), opacity=alt.condition(picked, alt.value(1), alt.value(0.12)),
        tooltip=["method:N", "recall:Q", "precision:Q"]).add_params(picked)
    dots = alt.Chart(_named("decisions")).mark_point(filled=True, size=70, stroke="black").encode(
        x="recall:Q", y="precision:Q", color=alt.Color("method:N", sort=None),
        tooltip=["method:N", alt.Tooltip("recall:Q", title="recall % (own decision)"),
                 alt.Tooltip("precision:Q", title="precision % (own decision)")])
    return _spec(base + dots, {"curve": curve, "decisions": marks})


def accuracy_ms(rows: list[dict]) -> dict:
    """% correct against median ms per locate (log), a point per (method, crop), each front joined."""
    picked = _picked_methods()
    points = alt.Chart(_named("points")).mark_point(filled=True, size=60).encode(
        x=alt.X("ms:Q", scale=alt.Scale(type="log"), title="median ms per locate (log)"),
        y=alt.Y("correct:Q", scale=alt.Scale(domain=[0, 100]), title="% correct, on-map queries"),
        color=alt.Color("method:N", sort=None), shape="crop:N",
        opacity=alt.condition(picked, alt.value(1), alt.value(0.12)),
        tooltip=["method:N", "crop:N", "ms:Q", "correct:Q"]).add_params(picked)
    front = alt.Chart(_named("points")).transform_filter(alt.datum.front).mark_line().encode(
        x="ms:Q", y="correct:Q", color=alt.Color("method:N", sort=None), order="ms:Q")
    return _spec(points + front, {"points": rows})


def estimates(rows: list[dict], methods: list[str]) -> dict:
    """Each query's true position and the method's best place (floor metres), joined by a line;
    menu: method; hover: the query's answer."""
    method = _menu("method", methods)
    base = alt.Chart(_named("answers")).transform_filter(alt.datum.method == method)
    lines = base.mark_rule(strokeWidth=1).encode(
        x=alt.X("true_x_m:Q", title="x (m, floor)"), y=alt.Y("true_y_m:Q", title="y (m, floor)", sort="descending"),
        x2="est_x_m:Q", y2="est_y_m:Q", color=alt.Color("outcome:N", title="answer"))
    tooltip = ["set:N", "query:Q", "verdict:N", "outcome:N", alt.Tooltip("error_mm:Q", title="error mm"),
               "true_x_m:Q", "true_y_m:Q", "est_x_m:Q", "est_y_m:Q"]
    truth = base.mark_point(size=18, color="black").encode(x="true_x_m:Q", y="true_y_m:Q", tooltip=tooltip)
    found = base.mark_point(size=30, filled=True).encode(x="est_x_m:Q", y="est_y_m:Q",
                                                         color=alt.Color("outcome:N"), tooltip=tooltip)
    return _spec((lines + truth + found).add_params(method), {"answers": rows})


def method_floors(rows: list[dict]) -> dict:
    """Located right % of one method on every floor, a bar per crop."""
    chart = alt.Chart(_named("bars")).mark_bar().encode(
        x=alt.X("floor:N", sort=None), xOffset=alt.XOffset("crop:N", sort=None),
        y=alt.Y("correct:Q", scale=alt.Scale(domain=[0, 100]), title="% correct, on-map queries"),
        color=alt.Color("crop:N", sort=None), href="href:N", tooltip=["floor:N", "crop:N", "correct:Q"])
    return _spec(chart, {"bars": rows})


def tracking_errors(rows: list[dict], events: list[dict], tolerance_mm: float) -> dict:
    """Error of each frame's answer over the drive (log), the tolerance, and the drive's events shaded."""
    line = alt.Chart(_named("frames")).mark_line(strokeWidth=1).encode(
        x=alt.X("frame:Q", title="frame"),
        y=alt.Y("error_mm:Q", scale=alt.Scale(type="log"), title="error of the answer (mm, log)"),
        tooltip=["frame:Q", alt.Tooltip("error_mm:Q", title="error mm")])
    spans = alt.Chart(_named("events")).mark_rect(opacity=0.18).encode(
        x="first:Q", x2="last:Q", color=alt.Color("kind:N", title="event"), tooltip=["kind:N", "first:Q", "last:Q"])
    rule = alt.Chart(_named("tolerance")).mark_rule(strokeDash=[4, 3], color="red").encode(
        y="mm:Q")
    return _spec(spans + line + rule, {"frames": rows, "events": events, "tolerance": [{"mm": tolerance_mm}]})
