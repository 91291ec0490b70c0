"""The one line for a parameter value of the wrong type."""

from __future__ import annotations

import doctest

import quad_mpc.config.params as params
from quad_mpc.config.params import wrong_value


def test_the_examples_run():
    assert doctest.testmod(params).failed == 0


def test_each_name_and_value_is_said_once():
    line = wrong_value("mpc.input_weights", "abc", "PARAMETER_DOUBLE_ARRAY", "see --help")
    assert line == "mpc.input_weights: expected a list of numbers, got 'abc'; allowed: see --help"
    assert line.count("mpc.input_weights") == 1 and line.count("abc") == 1
    assert "another type" in wrong_value("x", 1, None, "see --help")
