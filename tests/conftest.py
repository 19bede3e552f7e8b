"""Test configuration: float64 and strict rank promotion; shared compiled pieces as fixtures."""

import jax
import pytest

import jaxctrl  # noqa: F401  (enables x64)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

MANIPULATORS = ["single_link_rigid", "two_link", "two_link_lab", "three_link_planar", "otdirm"]


@pytest.fixture(scope="session")
def two_link_scenario():
    return jaxctrl.scenarios.make("two_link_ch3", t1=1.0)


def representative(names, default_suite):
    """`names` as parameters, those outside `default_suite` marked slow: the default suite
    runs one case of each kind, `pytest -m slow` the others (the suite's 15 minutes)."""
    missing = set(default_suite) - set(names)
    assert not missing, missing
    return [n if n in default_suite else pytest.param(n, marks=pytest.mark.slow) for n in names]
