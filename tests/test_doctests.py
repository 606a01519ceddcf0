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


#: Names of the layout before the restructure, quoted as such in docs/benchmarks.md ("when this
#: section was written") and by the regression script that measures the 0.1.0 engine.
HISTORIC = {"slampilot.rollout", "slampilot.reference"}


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_every_dotted_name_the_docs_and_docstrings_give_exists():
    """A docstring or page that names ``slampilot.a.b`` names something that imports: after the
    restructure, docstrings still sent readers to ``slampilot.filter`` and
    ``slampilot.bench.bench_cost_model``."""
    import re

    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "src" / "slampilot").rglob("*.py")) + sorted((root / "docs").glob(
        "*.md")) + [root / "README.md"]
    pat = re.compile(r"\bslampilot(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
    missing = sorted({f"{f.relative_to(root)}: {m.group(0)}" for f in files if f.is_file()
                      for m in pat.finditer(f.read_text(encoding="utf-8"))
                      if m.group(0) not in HISTORIC and not _resolves(m.group(0))})
    assert missing == []
