"""Controllers by name: ``hand``, ``oracle``, ``action:K``, ``policy:FILE``.

:func:`from_spec` is what the command line's ``--controller`` uses.  Kinds that live in a
higher layer register themselves here when their package is imported (``policy`` by
:mod:`slampilot.learning`), so that this module never imports upward; :data:`PLUGINS` names the
package to import for a kind that is not registered yet.
"""

from __future__ import annotations

import importlib
from typing import Callable

from ..config import Config
from ..errors import SlampilotError
from ..models.splines import ActionSet
from .base import Controller
from .hand import FixedAction, HandController
from .oracle import OracleController

Factory = Callable[[str, Config], Controller]
"""``factory(argument, cfg)``: ``argument`` is the text after ``kind:`` ("" when none)."""

_FACTORIES: dict[str, tuple[Factory, bool]] = {}

PLUGINS = {"policy": "slampilot.learning"}
"""Kinds provided by a higher layer, and the package that registers each."""


def register(kind: str, factory: Factory, needs_argument: bool = False) -> None:
    """Make ``kind`` (or ``kind:ARG`` when ``needs_argument``) a valid controller spec."""
    _FACTORIES[kind] = (factory, needs_argument)


def known_specs() -> list[str]:
    """The spec forms that :func:`from_spec` accepts, e.g. ``["hand", "action:K", ...]``."""
    kinds = dict.fromkeys(list(_FACTORIES) + list(PLUGINS))
    out = []
    for k in kinds:
        needs = _FACTORIES[k][1] if k in _FACTORIES else True
        out.append(f"{k}:{'K' if k == 'action' else 'FILE'}" if needs else k)
    return out


def from_spec(spec: str, cfg: Config) -> Controller:
    """A controller from its spec, checked against ``cfg``.

    Examples
    --------
    >>> from slampilot import Config
    >>> from slampilot.controllers import from_spec
    >>> from_spec("hand", Config()).name, from_spec("action:7", Config()).name
    ('hand', 'action:7')
    """
    kind, sep, arg = spec.partition(":")
    if kind not in _FACTORIES and kind in PLUGINS:
        importlib.import_module(PLUGINS[kind])
    if kind not in _FACTORIES:
        raise SlampilotError(f"controller {spec!r}: expected {', '.join(known_specs())}")
    factory, needs_argument = _FACTORIES[kind]
    if needs_argument and not arg:
        raise SlampilotError(f"controller {spec!r}: expected {kind}:"
                             f"{'K' if kind == 'action' else 'FILE'}")
    if not needs_argument and sep:
        raise SlampilotError(f"controller {spec!r}: {kind} takes no argument")
    return factory(arg, cfg)


def _fixed_action(arg: str, cfg: Config) -> Controller:
    try:
        k = int(arg)
    except ValueError:
        raise SlampilotError(f"controller action:{arg}: expected action:K with an integer K") \
            from None
    ActionSet.from_config(cfg.actions).check_index(k)
    return FixedAction(k)


register("hand", lambda arg, cfg: HandController())
register("oracle", lambda arg, cfg: OracleController())
register("action", _fixed_action, needs_argument=True)
