"""The package's layers, as ``docs/architecture.md`` draws them: each subpackage imports only
from the ones above it in that picture, never upward, whether at the top of a module or inside a
function (a deferred import is still a dependency)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import slampilot

PACKAGE = Path(slampilot.__file__).parent

#: Layer of each top-level module or subpackage, from the picture in docs/architecture.md
#: (lower numbers first). ``realdata`` sits low in the import graph even though the picture draws
#: it late: it uses the base modules and ``models`` only (checked apart below).
LAYERS = {
    "config": 0, "errors": 0, "fileio": 0, "progress": 0, "checks": 0, "drawing": 0,
    "_jitcache": 0,
    "models": 1,
    "sim": 2,
    "controllers": 3,
    "envs": 4,
    "learning": 5,
    "evaluation": 6,
    "exploration": 7,
    "realdata": 8,
    "reproduce": 9, "plots": 9, "bench": 9, "costmodel": 9, "precompile": 9, "cli": 9,
    "__init__": 9, "__main__": 9,
}

#: What every layer may take from the package's root module: its version string (a constant;
#: the root loads its public names on first use, so importing it runs nothing else).
FROM_ROOT = {"__version__"}


def _units():
    """The top-level module or subpackage name of every module of the package, with its path."""
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path.relative_to(PACKAGE).parts[0].removesuffix(".py"), path


def imported(path: Path, package: Path = PACKAGE) -> list[tuple[str, int]]:
    """``(top-level unit, line)`` of every import of another part of ``package`` in its module
    ``path`` (relative or absolute, anywhere in the module); names taken from the root module
    itself are given as ``"root:NAME"``."""
    rel = path.relative_to(package).with_suffix("").parts
    here = list(rel[:-1])                              # the package the module is in
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                dotted = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "slampilot":
                dotted = node.module.split(".")[1:]
            else:
                continue
            if dotted:
                found.append((dotted[0], node.lineno))
            else:
                found += [(f"root:{a.name}", node.lineno) if a.name not in LAYERS
                          else (a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [(a.name.split(".")[1] if "." in a.name else "__init__", node.lineno)
                      for a in node.names if a.name.split(".")[0] == "slampilot"]
    return found


def test_every_part_of_the_package_has_a_layer():
    """A new module or subpackage must be placed in the picture (and in ``LAYERS``)."""
    missing = sorted({unit for unit, _ in _units()} - set(LAYERS))
    assert not missing, f"not placed in docs/architecture.md's layers: {missing}"


def test_no_module_imports_upward():
    upward = []
    for unit, path in _units():
        for target, line in imported(path):
            if target.startswith("root:"):
                if target[5:] not in FROM_ROOT:
                    upward.append(f"{path.relative_to(PACKAGE)}:{line} takes {target[5:]} "
                                  f"from the package root")
                continue
            if target == unit:
                continue
            if LAYERS[target] > LAYERS[unit]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line} imports {target}")
            elif unit == "realdata" and LAYERS[target] > LAYERS["models"]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line} imports {target} "
                              f"(realdata uses models and the base modules only)")
    assert not upward, "\n".join(upward)


@pytest.mark.parametrize("source, expected", [
    ("from ..plots import save_figure\n", [("plots", 1)]),
    ("from .explore import run\n", [("exploration", 1)]),
    ("from .. import __version__\n", [("root:__version__", 1)]),
    ("from .. import plots\n", [("plots", 1)]),
    ("def f():\n    from slampilot.cli import main\n", [("cli", 2)]),
    ("import slampilot.sim.kernel\n", [("sim", 1)]),
    ("import numpy\nfrom numpy import linalg\n", []),
])
def test_the_import_reader_sees_every_kind_of_import(tmp_path, source, expected):
    """The checker itself: relative imports of both depths, the root, deferred and absolute
    imports, and imports of other packages ignored (a module of ``exploration`` is faked)."""
    fake_package = tmp_path / "slampilot"
    (fake_package / "exploration").mkdir(parents=True)
    module = fake_package / "exploration" / "figures.py"
    module.write_text(source, encoding="utf-8")
    assert imported(module, fake_package) == expected


def test_every_public_name_loads_from_the_module_that_defines_it():
    """``slampilot.NAME`` for each name of ``__all__`` (loaded on first use) is the object its
    module defines; an alias (``controller_from_spec``) is the function it names."""
    import importlib

    from slampilot.controllers.registry import from_spec

    for name in slampilot.__all__:
        assert getattr(slampilot, name) is not None, name
    assert slampilot.controller_from_spec is from_spec
    assert slampilot.LegSimulator is importlib.import_module("slampilot.sim.simulator").LegSimulator
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        slampilot.nothing_here  # noqa: B018
