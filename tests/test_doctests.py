"""The docstring examples of the main entry points run, and give what they show."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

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


def test_the_tutorial_runs(monkeypatch):
    """docs/tutorial.md, every block as it stands, from the repository's root."""
    root = Path(__file__).resolve().parents[1]
    pytest.importorskip("gymnasium", reason="the tutorial's last block needs the extra rl")
    monkeypatch.chdir(root)  # it reads configs/explore.toml, as a reader at the root would
    result = doctest.testfile(str(root / "docs" / "tutorial.md"), module_relative=False,
                              optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 40
    assert result.failed == 0
