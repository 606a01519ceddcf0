"""The docstring examples of the main entry points run, and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["slampilot", "slampilot.config", "slampilot.sim.scenarios", "slampilot.sim.simulator",
           "slampilot.sim.reference_backend", "slampilot.sim.contract",
           "slampilot.controllers.trials", "slampilot.controllers.registry",
           "slampilot.learning.policy", "slampilot.learning.psdp",
           "slampilot.learning.estimator"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
