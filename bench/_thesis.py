"""The thesis's own results (Tables 5.1–5.4), copied exactly, to print beside ours.

Percent correct, as strings in the thesis's spelling ("Lower than 50%" is
``"<50"``). Rows are keyed by the registered method that reproduces each
thesis map type:

- ``gray9``: 9 gray-image map with normalization
- ``gray17``: 17 gray-image map with normalization
- ``log``: enhanced (LoG) gray-image map
- ``i20_angle``: orientation map (I20 angle)
- ``i20_ratio``: orientation map (I20./abs(I11))

Columns of Tables 5.1–5.3 are the test-area sizes 200x300, 120x160 and
60x120; Table 5.4 (only the two gray maps) the top, middle and bottom parts.
"""

CROPS = ("200x300", "120x160", "60x120")
PARTS = ("top", "middle", "bottom")

TABLES = {
    "5.1": {  # all 189 test images
        "gray9": ("<50", "66.6", "60.8"),
        "gray17": ("<50", "65.6", "64"),
        "log": ("92", "93.6", "65.6"),
        "i20_angle": ("80.4", "87.3", "78.3"),
        "i20_ratio": ("95.7", "95.7", "89.4"),
    },
    "5.2": {  # 153 test images within columns
        "gray9": ("<50", "75.8", "68.6"),
        "gray17": ("<50", "74.5", "72.5"),
        "log": ("93.6", "100", "71.9"),
        "i20_angle": ("83.6", "91.5", "90.8"),
        "i20_ratio": ("100", "100", "95.4"),
    },
    "5.3": {  # 36 test images between columns
        "gray9": ("<50", "<50", "<50"),
        "gray17": ("<50", "<50", "<50"),
        "log": ("69.4", "66.6", "<50"),
        "i20_angle": ("66.7", "69.4", "<50"),
        "i20_ratio": ("77.7", "77.7", "63.8"),
    },
    "5.4": {  # parts of the 153 test images within columns
        "gray9": ("73.2", "61.4", "79.1"),
        "gray17": ("90", "64.7", "66.7"),
    },
}


def thesis_value(table: str, method: str, column: str) -> str | None:
    """The thesis's cell for ``method`` and a crop (Tables 5.1–5.3) or part (5.4); None if it has none."""
    columns = PARTS if table == "5.4" else CROPS
    row = TABLES.get(table, {}).get(method)
    if row is None or column not in columns:
        return None
    return row[columns.index(column)]


def as_dict() -> dict:
    """All thesis cells as ``{table: {method: {column: value}}}`` (for ``summary.json``)."""
    return {t: {m: dict(zip(PARTS if t == "5.4" else CROPS, row)) for m, row in rows.items()}
            for t, rows in TABLES.items()}
