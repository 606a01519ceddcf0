"""Controllers by name: ``hand``, ``oracle[:OBJECTIVE]``, ``action:K``, ``policy:FILE``.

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
from .oracle import OBJECTIVES, OracleController

Factory = Callable[[str, Config], Controller]
"""``factory(argument, cfg)``: ``argument`` is the text after ``kind:`` ("" when none)."""

_FACTORIES: dict[str, tuple[Factory, str, bool]] = {}

PLUGINS = {"policy": ("slampilot.learning", "FILE")}
"""Kinds provided by a higher layer: the package that registers each, and its argument."""


def register(kind: str, factory: Factory, needs_argument: bool = False,
             argument: str = "") -> None:
    """Make ``kind`` a valid controller spec.

    ``argument`` names what may follow ``kind:`` (for instance ``"FILE"``; "" when nothing may);
    with ``needs_argument`` the spec must carry it, otherwise it is optional.
    """
    if needs_argument and not argument:
        raise ValueError(f"controller kind {kind!r}: a needed argument must be named")
    _FACTORIES[kind] = (factory, argument, bool(needs_argument))


def known_specs() -> list[str]:
    """The spec forms that :func:`from_spec` accepts, e.g. ``["hand", "action:K", ...]``."""
    forms = {k: (arg, needs) for k, (_, arg, needs) in _FACTORIES.items()}
    for k, (_, arg) in PLUGINS.items():
        forms.setdefault(k, (arg, True))
    return [f"{k}:{arg}" if needs else (f"{k}[:{arg}]" if arg else k)
            for k, (arg, needs) in forms.items()]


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
        importlib.import_module(PLUGINS[kind][0])
    if kind not in _FACTORIES:
        raise SlampilotError(f"controller {spec!r}: expected {', '.join(known_specs())}")
    factory, argument, needs_argument = _FACTORIES[kind]
    if needs_argument and not arg:
        raise SlampilotError(f"controller {spec!r}: expected {kind}:{argument}")
    if not argument and sep:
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
def _oracle(arg: str, cfg: Config) -> Controller:
    if arg and arg not in OBJECTIVES:
        raise SlampilotError(f"controller oracle:{arg}: expected oracle or oracle:OBJECTIVE with "
                             f"OBJECTIVE one of {', '.join(OBJECTIVES)}")
    return OracleController(objective=arg or "trace")


register("oracle", _oracle, argument="OBJECTIVE")
register("action", _fixed_action, needs_argument=True, argument="K")
