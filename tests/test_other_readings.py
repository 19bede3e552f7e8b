"""The readings items: Ch 3's disturbance readings and Ch 4-5's printed magnitudes."""

import numpy as np
import pytest

from jaxctrl import controllers, plants
from jaxctrl.thesis import other_readings
from jaxctrl.thesis.items import TINY
from jaxctrl.thesis.tables import tables


def test_a_printed_column_becomes_the_laws_gains():
    base = controllers.defaults("pidsmcb", plants.make("two_link"), "thesis")
    g = other_readings.printed_column_gains("pidsmcb", tables()["3.4.5"], "5%dis", base)
    assert g["Kp"] == [870.5, 411.9] and g["Ki"] == [265.6, 36.9] and g["Kd"] == [573.7, 490.4]
    assert g["K_w"] == 662.6 and g["phi"] == 0.5215
    assert base["Kp"] == [734.5, 747.2]  # the base set is not changed
    smc = other_readings.printed_column_gains(
        "smc", tables()["3.4.3"], "7.5%dis", controllers.defaults("smc", plants.make("two_link"), "thesis"))
    assert smc["lam"] == 550.8505 and smc["K_w"] == 178.3932


def test_reaching_a_printed_value_means_within_a_decade():
    assert other_readings.reaches([2e-15, 9e-15], [1e-15, 1e-15])
    assert not other_readings.reaches([2e-14, 1e-15], [1e-15, 1e-15])
    assert not other_readings.reaches([np.nan, 1.0], [1.0, 1.0])


@pytest.fixture(scope="module")
def ch3():
    return other_readings._ch3_run(TINY, None)


def test_the_fed_forward_disturbance_makes_j_level_independent(ch3):
    rows = ch3["rows"]
    assert len(rows) == 3 * 3 * 5 and all(r["status"] == 0 for r in rows)
    for law in other_readings.CH3_TABLES:
        fed = other_readings.spread(rows, law, "step fed forward (2.1)/(2.4)")
        step = other_readings.spread(rows, law, "step (jaxctrl)")
        assert fed == pytest.approx(1.0, abs=1e-2) and step > 1.5  # J ~ 1e-20: round-off
    text = other_readings._ch3_format(ch3, TINY)
    assert "| smcb (3.4.4) | proportional to tau |" in text


@pytest.mark.slow  # ~20 s of rollouts (10 laws x readings); `reaches` is tested by default
def test_the_ch45_readings_are_measured_and_judged():
    result = other_readings._ch45_run(TINY, None)
    rows = result["rows"]
    assert len(rows) == 2 * len(other_readings.CH45_READINGS)
    stated, no_friction = rows[0], rows[1]
    assert stated["reading"] == "stated" and no_friction["reading"] == "friction off"
    assert stated["tv"] != no_friction["tv"]
    for r in rows:  # the final-time MSE is one sample's, the tail window's a mean over 20 %
        assert r["status"] == 0 and not r["reaches"]["mse_all"]
        assert np.all(np.asarray(r["mse_all"]) > 0)
    assert "Readings that reach a printed measure" in other_readings._ch45_format(result, TINY)
