"""Fixtures shared by the evaluation tests."""

from __future__ import annotations

import pytest

from slampilot.config import load_config


@pytest.fixture(scope="session")
def policies(tmp_path_factory):
    """A one-step and a two-step policy (small m1, 6-landmark worlds), saved to files."""
    from slampilot.learning.psdp import train_in_process

    d = tmp_path_factory.mktemp("pol")
    one = train_in_process(load_config(None, ["psdp.m1=40", "world.landmarks=6"]))
    two = train_in_process(load_config(None, ["psdp.m1=25", "psdp.horizon=2",
                                              "world.landmarks=6"]))
    p1, p2 = d / "one.policy", d / "two.policy"
    one.save(p1)
    two.save(p2)
    return p1, p2
