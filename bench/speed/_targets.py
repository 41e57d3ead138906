"""The targets ``groundmap speed`` reads its report against, and the reading.

For the first method on :data:`TARGET_CROP` crops: the global locate at most
a tenth of ``cv2.matchTemplate``'s time, the same answers as its exhaustive
search, a tracking locate within :data:`TARGET_TRACKING_MS`; its map build,
in process and as users run it; the replayed path's frames per second; the
run's peak memory with its workers.
"""

from __future__ import annotations

TARGET_CROP = "120x160"
TARGET_RATIO = 0.1
TARGET_TRACKING_MS = 1.0
TARGET_FPS = 200.0
TARGET_BUILD_S = 5.0
#: The default survey's map build, through ``groundmap map build`` and through a plain script.
TARGET_BUILD_BOTH_WAYS_S = 8.0
TARGET_PEAK_MB = 2048.0


def check_targets(report: dict) -> list[dict]:
    """The targets read against a report: ``{"target", "limit", "measured", "met"}`` each.

    The per-crop targets use the first method's :data:`TARGET_CROP` row (absent
    when that crop was not measured); "same answers as the exhaustive search"
    needs that row's ``exhaustive_agreement``.
    """
    rows = [r for r in report["results"] if r["method"] == report["results"][0]["method"]] if report["results"] else []
    row = next((r for r in rows if r["crop"] == TARGET_CROP), None)
    out = []

    def add(target: str, limit: str, measured, met: bool) -> None:
        out.append({"target": target, "limit": limit, "measured": measured, "met": bool(met)})

    if row is not None:
        add(f"global locate / cv2 ({row['method']}, {TARGET_CROP})", f"<= {TARGET_RATIO:g}", row["ratio"],
            row["ratio"] is not None and row["ratio"] <= TARGET_RATIO)
        if row["exhaustive_agreement"] is not None:
            add("global answers = exhaustive search", "1.0", row["exhaustive_agreement"],
                row["exhaustive_agreement"] >= 1.0)
        add(f"tracking locate ms ({TARGET_CROP})", f"<= {TARGET_TRACKING_MS:g}", row["tracking_ms"],
            row["tracking_ms"] <= TARGET_TRACKING_MS)
    if rows:
        add("map build s", f"<= {TARGET_BUILD_S:g}", rows[0]["map_build_s"], rows[0]["map_build_s"] <= TARGET_BUILD_S)
    for way, label in (("cli_s", "groundmap map build"), ("library_s", "a plain script")):
        if report.get("builds"):
            measured = report["builds"][way]
            add(f"map build s through {label} ({report['builds']['method']})", f"<= {TARGET_BUILD_BOTH_WAYS_S:g}",
                measured, measured <= TARGET_BUILD_BOTH_WAYS_S)
    if report["track"]:
        workers = report["track"].get("search_workers") or 0
        add("groundmap track frames/s" + (f" (--workers {workers})" if workers else ""), f">= {TARGET_FPS:g}",
            report["track"]["fps"], report["track"]["fps"] >= TARGET_FPS)
    add("peak memory MB", f"<= {TARGET_PEAK_MB:g}", report["peak_total_mb"], report["peak_total_mb"] <= TARGET_PEAK_MB)
    return out
