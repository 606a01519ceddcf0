"""The mutation table of ``tools/mutation.py`` stays applicable: every mutant's text occurs exactly
once in the current sources, changes it, and names test files that exist.  (The mutants are run on
demand, not here: ``python tools/mutation.py``; see docs/testing.md.)"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "mutation.py"


@pytest.fixture(scope="module")
def tool():
    if not TOOL.is_file():
        pytest.skip("tools/mutation.py is not beside the tests (not a repository checkout)")
    spec = importlib.util.spec_from_file_location("slampilot_mutation_tool", TOOL)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_every_mutant_applies_to_the_current_sources(tool):
    root = TOOL.parents[1]
    tool.check_mutants(tool.MUTANTS, root)  # raises SystemExit with the offending mutant
    assert len(tool.MUTANTS) >= 30
    for m in tool.MUTANTS:
        assert m.old != m.new, m.id
        assert tool.selections(m.tests), m.id
    issue = {m.id for m in tool.MUTANTS if m.issue}
    assert {"reward-penalty-sign", "psdp-later-order-step-chunk", "psdp-later-order-run-psdp",
            "map-uncertainty-unseen-prior", "map-sse-unseen-prior", "unseen-count",
            "gain-fraction-swapped-overall", "gain-fraction-swapped-by-landmarks",
            "gain-fraction-swapped-definition", "logdet-sign"} == issue


def test_compiled_files_are_those_numba_compiles(tool):
    """A mutant of a file with compiled functions must get a fresh numba cache."""
    pkg = TOOL.parents[1] / "src" / "slampilot"
    njit = {p.relative_to(pkg).as_posix() for p in pkg.rglob("*.py")
            if any(line.lstrip().startswith("@njit") for line in p.read_text().splitlines())}
    assert njit <= tool.COMPILED


def test_every_mutant_has_its_row_in_the_testing_doc(tool):
    """docs/testing.md's table is the record of what each mutant plants and what killed it; eight
    mutants had gone without a row."""
    import re

    doc = TOOL.parents[1] / "docs" / "testing.md"
    if not doc.is_file():
        pytest.skip("docs/ is not beside the tests (not a repository checkout)")
    text = doc.read_text()
    table = text[text.index("| mutant | file | the bug | result |"):]
    table = table[:table.index("\n\n")]
    rows = re.findall(r"^\| `([a-z0-9-]+)`(?: \(issue\))? \| `([^`]+)` \|", table, re.M)
    ids = [m.id for m in tool.MUTANTS]
    assert sorted(r[0] for r in rows) == sorted(ids)
    files = dict(rows)
    assert all(files[m.id] == m.file for m in tool.MUTANTS)
