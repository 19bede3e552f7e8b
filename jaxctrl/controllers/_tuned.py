"""The default gains jaxctrl tuned itself where the printed ones do not track on their scenario.

`data/tuned_gains.json` holds, per controller and plant: the gains, the scenario they were tuned
on, the `jaxctrl tune` command that found them, its cost, and the tail RMS error (last 20 % of
the scenario's 5 s) with these gains and with the printed ones. It is written by
`python -m jaxctrl.thesis.defaults` (which runs those commands); nothing else writes it.
"""

from __future__ import annotations

import functools
import json
from importlib import resources

DATA_FILE = "data/tuned_gains.json"


@functools.lru_cache(maxsize=1)
def load() -> dict:
    """{controller: {plant: record}} (an empty dict when no file is shipped)."""
    path = resources.files("jaxctrl").joinpath(DATA_FILE)
    if not path.is_file():
        return {}
    with path.open() as fh:
        return json.load(fh)["controllers"]


def gains_by_plant(name: str) -> dict:
    """{plant: gains} jaxctrl tuned for controller `name`."""
    return {plant: dict(rec["gains"]) for plant, rec in load().get(name, {}).items()}


def record(name: str, plant: str):
    rec = load().get(name, {}).get(plant)
    return None if rec is None else json.loads(json.dumps(rec))  # a copy the caller may change
