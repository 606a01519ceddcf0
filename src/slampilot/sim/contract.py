"""The contract of a leg-simulator backend, as a check that any backend can be run through.

In the spirit of gymnasium's ``check_env`` and scikit-learn's ``check_estimator``:
:func:`check_leg_simulator` drives a backend -- a :class:`~slampilot.sim.simulator.LegSimulator`
subclass that overrides :meth:`~slampilot.sim.simulator.LegSimulator.advance` -- on a few small
seeded configs and checks what every part of the library relies on:

* ``run`` rejects bad action and leg indices with :class:`~slampilot.errors.SlampilotError`
  and leaves the state alone;
* ``advance`` updates the state's arrays in place (the same array objects), leaves its inputs
  alone and returns ``(LegResultArrays, Recording)`` with ``steps`` (B,) int64, ``failed`` (B,)
  bool and ``distance`` (B,) float; a leg fails exactly when its final estimate is outside the
  arrival radius; a leg that starts inside it takes no step and changes nothing;
* recordings are (B, max_steps + 1, 3) and (B, max_steps + 1, 3, 3) with ``record=True``;
  their first step is the start and their step ``steps[b]`` the final state;
* covariances stay symmetric (exactly, for the compiled engine; to 1e-12 relative otherwise)
  and positive semi-definite (smallest eigenvalue at least ``-1e-9`` times the largest entry);
  the slot bookkeeping is consistent and unseen landmark slots stay exactly zero;
* the same inputs twice give bit-identical outputs;
* a leg's results do not depend on the other legs of its batch (bit for bit for the compiled
  engine, to rounding otherwise);
* the hand controller and a spline action arrive on easy legs;
* the results agree with the compiled engine's within a tolerance the caller gives.

Examples
--------
>>> from slampilot.sim import LegSimulator
>>> from slampilot.sim.contract import check_leg_simulator
>>> check_leg_simulator(LegSimulator, n_legs=4)
[]
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..config import Config, load_config
from ..errors import SlampilotError
from ..models.follower import HAND
from ..models.geometry import wrap_angle
from .arrays import LegArrays, LegResultArrays, Recording, contiguous_int
from .scenarios import Scenarios
from .simulator import LegSimulator
from .state import BatchState


class ContractCase(NamedTuple):
    """One config the contract drives a backend on: ``key=value`` overrides and a seed."""

    name: str
    overrides: dict
    seed: int


#: The default configs: the defaults; a limited field of view; few landmarks on short legs; a
#: sensor blind within 1.5 m, in a small world where legs often pass that near a landmark.
DEFAULT_CASES = (
    ContractCase("default", {}, 101),
    ContractCase("fov-90", {"sensor.fov_deg": 90}, 102),
    ContractCase("few-landmarks", {"world.size": 12, "world.landmarks": 3, "mdp.min_leg": 2,
                                   "mdp.max_leg": 4, "sensor.max_range": 5}, 103),
    ContractCase("min-range", {"world.size": 12, "world.landmarks": 8, "mdp.min_leg": 2,
                               "mdp.max_leg": 4, "sensor.max_range": 5,
                               "sensor.min_range": 1.5}, 104),
)

LEGS = 2  #: legs driven one after the other from each start: a fresh filter, then a used one
SYMMETRY_RTOL = 1e-12  #: asymmetry allowed, relative to the largest entry (non-compiled)
PSD_RTOL = 1e-9  #: negative eigenvalue allowed, relative to the largest entry
EASY_LEG_M = 3.0  #: length of the easy legs the controllers must arrive on

_STATE = ("true_pose", "mu", "P", "slot_of", "lm_of_slot", "n_seen")
_ANGLES = {"true_pose": 2, "mu": 2, "true_path": 2, "est_path": 2}  # entries that are angles


class _Drive(NamedTuple):
    """What a backend did on a batch: per leg its results and recording, the state after it."""

    results: list  # of LegResultArrays
    recordings: list  # of Recording
    states: list  # of BatchState, after each leg


class _Failures(list):
    """The failures found so far, as ``"[case] check: detail"`` lines."""

    def add(self, case: str, check: str, detail: str) -> None:
        self.append(f"[{case}] {check}: {detail}")


def check_leg_simulator(make_sim: Callable[[Config], LegSimulator], *,
                        tol: float | None = 1e-8, exact: bool | None = None,
                        cases: Sequence[ContractCase] = DEFAULT_CASES, n_legs: int = 8,
                        batch_tol: float = 1e-12, raise_on_failure: bool = True,
                        overrides: dict | None = None) -> list[str]:
    """Check that a leg-simulator backend honours the contract (see the module docstring).

    Parameters
    ----------
    make_sim : callable
        ``make_sim(cfg)`` returns the backend for a config, e.g. ``LegSimulator`` or
        ``lambda cfg: TorchLegSimulator(cfg, device="cpu")``.
    tol : float or None
        Agreement with the compiled engine (:class:`LegSimulator`): step counts, failures and
        the landmark bookkeeping must be equal, poses, filters, distances and recordings within
        ``tol`` (absolute and relative; angles modulo 2 pi).  ``None`` skips the comparison.
    exact : bool, optional
        Hold the backend to the compiled engine's standards: exactly symmetric covariances and
        bit-exact batch independence.  Default: whether ``make_sim`` gives a backend that keeps
        :meth:`LegSimulator.advance`.
    cases : sequence of ContractCase
        The configs to drive (default :data:`DEFAULT_CASES`).
    n_legs : int
        Legs per batch (at least 4); every batch drives :data:`LEGS` legs deep.  A slow backend
        passes a small number.
    batch_tol : float
        Batch independence for a backend that is not ``exact``: absolute and relative tolerance
        between a leg driven in a batch and in a subset of it.
    raise_on_failure : bool
        Raise ``AssertionError`` listing every failure (default), or return the list.
    overrides : dict, optional
        ``key: value`` (TOML text) added to every case, e.g. the filter a backend implements
        (``{"filter.kind": '"ekf"', "filter.sense_at_start": "false"}`` for the torch backend).

    Returns
    -------
    list of str
        The failures, one line each (empty when the backend passes).
    """
    if n_legs < 4:
        raise ValueError(f"n_legs must be at least 4, got {n_legs}")
    failures = _Failures()
    for case in cases:
        cfg = load_config(None, [f"{k}={v}" for k, v in {**case.overrides,
                                                          **(overrides or {})}.items()])
        try:
            sim = make_sim(cfg)
            is_exact = (type(sim).advance is LegSimulator.advance) if exact is None else exact
            _check_case(failures, case, cfg, sim, tol, is_exact, n_legs, batch_tol)
        except _Abort:  # the failure is listed already
            pass
        except Exception as err:  # a crash is a failure of the case, not of the check
            failures.add(case.name, "raised", f"{type(err).__name__}: {err}")
    if failures and raise_on_failure:
        raise AssertionError(f"the leg simulator failed {len(failures)} contract check(s):\n  "
                             + "\n  ".join(failures))
    return list(failures)


def _check_case(failures: _Failures, case: ContractCase, cfg: Config, sim: LegSimulator, tol,
                exact: bool, B: int, batch_tol: float) -> None:
    name = case.name
    sc = Scenarios.sample(cfg, case.seed, B, LEGS)
    actions, waypoints = _plan(cfg, sim, sc, np.random.default_rng([case.seed, 1]))
    _check_validation(failures, name, cfg, sim, sc)
    rows = np.arange(B)
    first = _drive(sim, cfg, sc, rows, actions, waypoints, failures, name)
    for leg in range(LEGS):
        where = f"leg {leg}"
        before = first.states[leg - 1] if leg else BatchState.fresh(cfg, sc, rows)
        _check_results(failures, name, where, sim, first.results[leg], first.states[leg],
                       waypoints[leg], cfg)
        _check_recording(failures, name, where, sim, first.recordings[leg], before,
                         first.states[leg], first.results[leg])
        _check_filters(failures, name, where, first.states[leg], exact)
    zero = B - 1  # its first leg starts at the waypoint
    if int(first.results[0].steps[zero]) != 0 or bool(first.results[0].failed[zero]):
        failures.add(name, "zero-step leg", "a leg that starts inside the arrival radius must "
                     "take 0 steps and not fail")
    else:
        start = BatchState.fresh(cfg, sc, rows)
        # A fresh filter's first look from its start pose (filter.sense_at_start) is allowed to
        # change the filter even on a leg of no steps; the robot must not move.
        fields = ("true_pose",) if cfg.filter.sense_at_start else _STATE
        for f in fields:
            if not np.array_equal(getattr(first.states[0], f)[zero], getattr(start, f)[zero]):
                failures.add(name, "zero-step leg", f"changed {f}")

    again = _drive(sim, cfg, sc, rows, actions, waypoints)
    diff = _compare(first, again, rows, rows, tol=0.0)
    if diff:
        failures.add(name, "determinism", f"the same inputs twice gave different {diff}")

    sub = rows[::-2].copy()  # every other leg, in reverse order
    part = _drive(sim, cfg, sc, sub, actions, waypoints)
    diff = _compare(first, part, sub, np.arange(len(sub)), tol=0.0 if exact else batch_tol)
    if diff:
        failures.add(name, "batch independence", f"legs {sub.tolist()} driven without the "
                     f"others gave different {diff}")

    if tol is not None:
        compiled = _drive(LegSimulator(cfg), cfg, sc, rows, actions, waypoints)
        diff = _compare(compiled, first, rows, rows, tol=tol)
        if diff:
            failures.add(name, "agreement", f"differs from the compiled engine in {diff}")

    _check_easy_legs(failures, name, cfg, sim, sc)


def _plan(cfg: Config, sim: LegSimulator, sc: Scenarios, rng):
    """Actions (LEGS, B) and waypoints (LEGS, B, 2) of the batch: leg 0 of the first start is
    the hand controller, of the second a spline; the rest are mixed; the last start's first
    leg starts at its waypoint."""
    B = len(sc)
    actions = rng.integers(0, sim.n_actions, (LEGS, B))
    actions[rng.random((LEGS, B)) < 0.3] = HAND
    actions[0, 0] = HAND
    actions[0, 1] = _easy_action(sim)
    waypoints = np.stack([sc.waypoints[:, leg] for leg in range(LEGS)]).copy()
    waypoints[0, B - 1] = sc.start[B - 1, :2] + 0.1 * cfg.controller.arrival_radius
    return actions, waypoints


def _easy_action(sim: LegSimulator) -> int:
    """The spline action nearest to a gentle S-curve: unit tangents, no heading offset."""
    p = sim.action_params
    return int(np.argmin(np.abs(p[:, 0] - 1.0) + np.abs(p[:, 1]) + np.abs(p[:, 2] - 1.0)))


def _legs(sc: Scenarios, state: BatchState, rows, leg: int, actions, waypoints) -> LegArrays:
    """The :class:`LegArrays` that ``run`` builds for leg ``leg`` of the starts ``rows``."""
    n = len(rows)
    scen = np.ascontiguousarray(state.scenario)
    return LegArrays(sc.landmarks, scen, np.ascontiguousarray(waypoints[leg][rows]),
                     contiguous_int(actions[leg][rows], n), sc.eps_motion, sc.eps_meas, scen,
                     contiguous_int(leg, n))


def _drive(sim, cfg, sc, rows, actions, waypoints, failures: _Failures | None = None,
           name: str = "") -> _Drive:
    """Drive the starts ``rows`` through the legs with ``advance``, recording; with
    ``failures``, check each call's interface (in-place update, untouched inputs, types)."""
    state = BatchState.fresh(cfg, sc, rows)
    out = _Drive([], [], [])
    for leg in range(LEGS):
        legs = _legs(sc, state, rows, leg, actions, waypoints)
        arrays = state.arrays()
        copies = [a.copy() for a in legs]
        ret = sim.advance(state, legs, record=True)
        if failures is not None:
            _check_interface(failures, name, f"leg {leg}", ret, state, arrays, legs, copies)
        res, rec = ret
        out.results.append(LegResultArrays(*(np.array(a) for a in res)))
        out.recordings.append(Recording(*(np.array(a) for a in rec)))
        out.states.append(state.take(np.arange(len(rows))))
    return out


def _check_interface(failures, name, where, ret, state, arrays, legs, copies) -> None:
    check = f"advance interface ({where})"
    if not (isinstance(ret, tuple) and len(ret) == 2):
        failures.add(name, check, f"must return (LegResultArrays, Recording), got "
                     f"{type(ret).__name__}")
        raise _Abort
    res, rec = ret
    B = len(state)
    want = {"steps": np.int64, "failed": np.bool_}
    for field, a in zip(LegResultArrays._fields, res):
        a = np.asarray(a)
        if a.shape != (B,):
            failures.add(name, check, f"{field} has shape {a.shape}, expected {(B,)}")
        if field in want and a.dtype != want[field]:
            failures.add(name, check, f"{field} has dtype {a.dtype}, expected "
                         f"{np.dtype(want[field])}")
        if field == "distance" and a.dtype.kind != "f":
            failures.add(name, check, f"distance has dtype {a.dtype}, expected a float")
    if len(rec) != 3:
        failures.add(name, check, f"the recording has {len(rec)} fields, expected 3")
    for field, old in zip(_STATE, arrays):
        new = getattr(state, field)
        if new is not old:
            failures.add(name, check, f"state.{field} was replaced, not updated in place")
        elif new.dtype != old.dtype or new.shape != old.shape:
            failures.add(name, check, f"state.{field} changed dtype or shape")
    for field, a, c in zip(LegArrays._fields, legs, copies):
        if not np.array_equal(a, c):
            failures.add(name, check, f"the input legs.{field} was modified")


class _Abort(Exception):
    """Raised after a failure that leaves nothing else of the case to check."""


def _check_validation(failures, name, cfg, sim, sc) -> None:
    """``run`` raises SlampilotError on bad action and leg indices, touching nothing."""
    B = len(sc)
    bad = [("action index", 0, sim.n_actions), ("action index", 0, HAND - 1),
           ("leg index", sc.legs, 0), ("leg index", -1, 0)]
    for what, leg, action in bad:
        state = BatchState.fresh(cfg, sc)
        start = state.take(np.arange(B))
        actions = np.zeros(B, dtype=np.int64)
        actions[-1] = action
        label = f"leg={leg}, action={action}"
        try:
            sim.run(state, sc, leg, actions)
        except SlampilotError:
            pass
        except Exception as err:
            failures.add(name, "validation", f"run({label}) raised {type(err).__name__}, "
                         f"expected SlampilotError ({what})")
        else:
            failures.add(name, "validation", f"run({label}) did not raise SlampilotError "
                         f"({what})")
        for f in _STATE:
            if not np.array_equal(getattr(state, f), getattr(start, f)):
                failures.add(name, "validation", f"run({label}) changed state.{f}")


def _check_results(failures, name, where, sim, res, state, waypoints, cfg) -> None:
    check = f"results ({where})"
    if np.any(res.steps < 0):
        failures.add(name, check, "negative step counts")
    dist = np.asarray(res.distance)
    if not np.all(np.isfinite(dist)) or np.any(dist < 0):
        failures.add(name, check, "distances must be finite and non-negative")
    elif np.any(dist[res.steps == 0] != 0):
        failures.add(name, check, "a leg of 0 steps drove a distance")
    for f in ("true_pose", "mu", "P"):
        if not np.all(np.isfinite(getattr(state, f))):
            failures.add(name, check, f"non-finite values in state.{f}")
    dx = state.mu[:, 0] - waypoints[:, 0]
    dy = state.mu[:, 1] - waypoints[:, 1]
    r = float(sim.params.arrival_radius)
    outside = dx * dx + dy * dy > r * r
    if not np.array_equal(np.asarray(res.failed), outside):
        bad = np.nonzero(np.asarray(res.failed) != outside)[0].tolist()
        failures.add(name, check, f"failed must be 'final estimate outside the arrival radius' "
                     f"(legs {bad})")


def _check_recording(failures, name, where, sim, rec, before, after, res) -> None:
    check = f"recording ({where})"
    B, n = len(after), sim.max_steps + 1
    want = ((B, n, 3), (B, n, 3), (B, n, 3, 3))
    got = tuple(np.shape(a) for a in rec)
    if got != want:
        failures.add(name, check, f"shapes {got}, expected {want}")
        return
    true_path, est_path, pose_covs = rec
    firsts = ((true_path[:, 0], before.true_pose), (est_path[:, 0], before.mu[:, :3]),
              (pose_covs[:, 0], before.P[:, :3, :3]))
    if not all(np.array_equal(a, b) for a, b in firsts):
        failures.add(name, check, "the first recorded step is not the start")
    last = np.nonzero(res.steps < n)[0]
    k = res.steps[last]
    lasts = ((true_path[last, k], after.true_pose[last]), (est_path[last, k], after.mu[last, :3]),
             (pose_covs[last, k], after.P[last, :3, :3]))
    if not all(np.array_equal(a, b) for a, b in lasts):
        failures.add(name, check, "the recorded step steps[b] is not the final state")


def _check_filters(failures, name, where, state, exact: bool) -> None:
    """Symmetric, positive semi-definite covariances; consistent slots; unseen slots zero."""
    for b in range(len(state)):
        P = state.P[b]
        scale = float(np.max(np.abs(P)))
        asym = float(np.max(np.abs(P - P.T)))
        if asym > (0.0 if exact else SYMMETRY_RTOL * scale):
            failures.add(name, f"symmetry ({where})", f"leg {b}: |P - P^T| = {asym:.3g} "
                         f"(largest entry {scale:.3g})")
        if np.all(np.isfinite(P)):
            low = float(np.linalg.eigvalsh(0.5 * (P + P.T)).min())
            if low < -PSD_RTOL * scale:
                failures.add(name, f"positive semi-definite ({where})", f"leg {b}: smallest "
                             f"eigenvalue {low:.3g} (largest entry {scale:.3g})")
        n = int(state.n_seen[b])
        slot_of, lm_of_slot = state.slot_of[b], state.lm_of_slot[b]
        used = slot_of >= 0
        ok = (used.sum() == n and np.all(lm_of_slot[n:] == -1)
              and np.array_equal(np.sort(slot_of[used]), np.arange(n))
              and np.array_equal(slot_of[lm_of_slot[:n]], np.arange(n)))
        if not ok:
            failures.add(name, f"slot bookkeeping ({where})", f"leg {b}: slot_of, lm_of_slot "
                         f"and n_seen disagree")
        i = 3 + 2 * n
        if np.any(state.mu[b, i:] != 0) or np.any(P[i:] != 0) or np.any(P[:, i:] != 0):
            failures.add(name, f"unseen slots ({where})", f"leg {b}: the slots past n_seen = "
                         f"{n} are not exactly zero")


def _check_easy_legs(failures, name, cfg, sim, sc) -> None:
    """Through ``run``: the hand controller and a spline action arrive on short legs straight
    ahead and 40 degrees off the heading."""
    starts = np.array([0, 0, 1, 1])
    actions = np.array([HAND, _easy_action(sim), HAND, _easy_action(sim)])
    state = BatchState.fresh(cfg, sc, starts)
    off = np.deg2rad([0.0, 0.0, 40.0, 40.0])
    heading = state.mu[:, 2] + off
    waypoints = state.mu[:, :2] + EASY_LEG_M * np.stack([np.cos(heading), np.sin(heading)], 1)
    out = sim.run(state, sc, 0, actions, waypoints=waypoints)
    for b in np.nonzero(np.asarray(out.failed) | (np.asarray(out.steps) < 1))[0]:
        who = "the hand controller" if actions[b] == HAND else f"action {actions[b]}"
        failures.add(name, "easy legs", f"{who} did not arrive {EASY_LEG_M:g} m ahead, "
                     f"{np.rad2deg(off[b]):g} degrees off its heading")


def _compare(a: _Drive, b: _Drive, ia, ib, tol: float) -> str:
    """How rows ``ia`` of ``a`` and ``ib`` of ``b`` differ ('' if they agree): integers and
    flags exactly, floats within ``tol`` (0: bit for bit) absolute and relative."""
    diffs = []
    for leg in range(LEGS):
        pairs = [(f, getattr(a.results[leg], f)[ia], getattr(b.results[leg], f)[ib])
                 for f in LegResultArrays._fields]
        pairs += [(f, getattr(a.states[leg], f)[ia], getattr(b.states[leg], f)[ib])
                  for f in _STATE]
        steps = a.results[leg].steps[ia]
        for f, x, y in zip(Recording._fields, a.recordings[leg], b.recordings[leg]):
            x, y = x[ia], y[ib]
            upto = np.arange(x.shape[1])[None, :] <= steps[:, None]  # the recorded steps
            pairs.append((f, np.where(upto.reshape(upto.shape + (1,) * (x.ndim - 2)), x, 0),
                          np.where(upto.reshape(upto.shape + (1,) * (y.ndim - 2)), y, 0)))
        for f, x, y in pairs:
            if not _close(f, np.asarray(x), np.asarray(y), tol):
                diffs.append(f"{f} (leg {leg})")
    return ", ".join(diffs)


def _close(field: str, x, y, tol: float) -> bool:
    if x.shape != y.shape:
        return False
    if tol == 0.0 or x.dtype.kind in "biu":
        return np.array_equal(x, y)
    d = np.abs(x - y)
    if field in _ANGLES:
        q = _ANGLES[field]
        d[..., q] = np.abs(wrap_angle(x[..., q] - y[..., q]))
    return bool(np.all(d <= tol + tol * np.abs(y)))
