"""The thesis's 43 tables (cell for cell, `thesis/thesis_tables.json`) and lookups into them.

Each table: {"title", "columns", "rows": [{"label", "values"}], "notes"}.
"""

from __future__ import annotations

import functools
import json
from importlib import resources


@functools.lru_cache(maxsize=1)
def tables() -> dict:
    """All thesis tables keyed by number, e.g. tables()["4.8.3"]."""
    with resources.files("jaxctrl").joinpath("thesis/thesis_tables.json").open() as fh:
        return json.load(fh)


# The comparison tables of Ch 4-5, by scenario: (MSE, TV, 2-norm) table numbers.
COMPARISON_TABLES = {
    "otdirm_ch4_smc": [("4.5.1", None, None)],
    "otdirm_ch4": [("4.8.2", "4.8.3", "4.8.4"), ("4.12.1", "4.12.2", "4.12.3")],
    "otdirm_ch5": [("5.5.1", "5.5.2", "5.5.3"), ("5.9.1", "5.9.2", "5.9.3"),
                   ("5.13.1", "5.13.2", "5.13.3")],
}
MEASURES = ("mse", "tv", "norm2")


def thesis_values(scenario: str, controller: str) -> dict:
    """{measure: (table number, [value per link])} the thesis reports for this controller."""
    out = {}
    column = controller.upper()
    for group in COMPARISON_TABLES.get(scenario, []):
        for measure, number in zip(MEASURES, group):
            if number is None:
                continue
            table = tables()[number]
            if column in table["columns"]:
                j = table["columns"].index(column)
                out[measure] = (number, [row["values"][j] for row in table["rows"]])
    return out
