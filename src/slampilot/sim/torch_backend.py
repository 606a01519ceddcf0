"""A PyTorch backend of the leg simulator: the same batched legs, on a GPU when there is one.

:class:`TorchLegSimulator` is a drop-in :class:`~slampilot.sim.simulator.LegSimulator` (same ``run``
signature and semantics, usable by :func:`~slampilot.controllers.drive` and the policies) whose legs
are advanced by vectorised PyTorch code instead of the compiled Numba kernel.  PyTorch is an
optional dependency (``pip install 'slampilot[gpu]'``) and is imported only when a
:class:`TorchLegSimulator` is made.

How the batch is driven
-----------------------
All legs of a batch advance one time step together; legs that have arrived or hit their step
cap are frozen by masks and, once they are a quarter of the batch, dropped from the working set
(their final state is written back).  Because every active leg has taken the same number of
steps, time step ``k`` reads the noise streams at ``k % M`` for all of them; the streams are
copied to the device a window of steps at a time, only for the legs still running.

Within a step the order of operations is the kernel's, leg by leg: controller (spline polyline
of :data:`~slampilot.models.follower.SPLINE_RESOLUTION` points, closest-point forward search within
``lookahead + SEARCH_AHEAD_M`` of arc length, lookahead point, P-D turn; or the hand controller's
turn-in-place then P-D straight), true motion, filter prediction, then the landmarks in range in
index order, each initialised (first sight: the next free slot) or fused sequentially.  The
sequential landmark loop is run as a *wavefront*: round ``r`` fuses the ``r``-th visible landmark
of every leg that sees more than ``r``, so the number of rounds is the largest number of
landmarks any leg sees in that step rather than ``N``, and each leg still fuses its landmarks in
index order.  Filters work on the leading ``3 + 2 n`` block of the slot-ordered state with ``n``
the largest landmark count in the batch; rows of the slots a leg has not filled are zero, which
leaves every formula exactly as the kernel's.

Both filter kinds are implemented: the textbook update and the right-invariant one (its mean
through the SE(2) exponential and the covariance re-anchoring,
:func:`~slampilot.sim.torch_filter.invariant_correction`), and a fresh filter's first look
before it moves (``filter.sense_at_start``, ``_first_look``).

The arithmetic is written operation for operation like the kernel (same association, no fused
multiply-adds, no matrix products), in float64 by default, so the two engines agree to rounding:
only the last-bit differences of the transcendental functions (``sin``, ``cos``, ``atan2`` from
different math libraries) separate them.

The code has the kernel's stages (:mod:`slampilot.sim.kernel`), each a function over the working
set of legs: ``_plan``, ``_control`` (with ``_lookahead_point``), ``_true_motion``, the
filter's :func:`~slampilot.sim.torch_filter.ekf_predict` and
:func:`~slampilot.sim.torch_filter.sense_and_update` (in :mod:`slampilot.sim.torch_filter`,
with the wavefront of sequential updates), ``_end_step`` and ``_record_step``; ``_simulate`` is
the time loop,
and ``_compact``, ``_write_back``, ``_noise_window``, ``_upload`` and ``_download`` move legs and
arrays between the batch, the working set and the host.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import SlampilotError
from ..models.follower import SEARCH_AHEAD_M, SPLINE_RESOLUTION
from .arrays import LegResultArrays, Recording
from .simulator import LegSimulator
from .torch_filter import ekf_predict, motion_mean_std, sense_and_update, wrap


_NO_TORCH = "the GPU backend needs PyTorch: pip install 'slampilot[gpu]'"

# Bytes of noise streams copied to the device per window of steps (a window is at least 4 and
# at most 64 steps).
_WINDOW_BYTES = 64 << 20


def _torch():
    try:
        import torch
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise SlampilotError(_NO_TORCH) from None
    return torch


def torch_available() -> bool:
    """Whether PyTorch can be imported (the optional extra ``slampilot[gpu]``)."""
    try:
        _torch()
    except SlampilotError:
        return False
    return True


def default_device() -> str:
    """``"cuda"`` when PyTorch sees a GPU, else ``"cpu"``."""
    torch = _torch()
    return "cuda" if torch.cuda.is_available() else "cpu"


def device_name(device) -> str:
    """A readable name of a torch device (the GPU's model for CUDA devices)."""
    torch = _torch()
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    return str(device)


class TorchLegSimulator(LegSimulator):
    """Drives batches of legs with PyTorch, on ``device`` (default: CUDA when available).

    Parameters
    ----------
    cfg : Config
    device : str or torch.device, optional
        Where the legs are simulated; default ``"cuda"`` if available, else ``"cpu"``.
    dtype : torch.dtype, optional
        Floating type of the simulation (default ``torch.float64``, which matches the Numba
        engine to rounding; ``torch.float32`` is faster on most GPUs but is not checked
        against it).
    threads : int, optional
        Torch intra-op threads during :meth:`run` on a CPU device (restored afterwards; default:
        leave torch's setting).  One is usually best: the per-step tensors are small, and with
        Numba's OpenMP threading layer in the same process the two runtimes share one OpenMP
        thread count, which a Numba call resets.

    ``run`` has :meth:`LegSimulator.run`'s signature and semantics, recordings included: the
    :class:`~slampilot.sim.state.BatchState` arrays (NumPy) are copied to the device, the legs are
    simulated there, and the results are copied back into the same arrays.
    """

    def __init__(self, cfg, device=None, dtype=None, threads: int | None = None):
        torch = _torch()
        super().__init__(cfg, threads)
        self.device = torch.device(default_device() if device is None else device)
        self.dtype = torch.float64 if dtype is None else dtype
        if not self.dtype.is_floating_point:
            raise SlampilotError(f"dtype must be a floating type, got {self.dtype}")
        # The action set's spline parameters on the device, (A, 3), read by every leg's plan.
        self.action_params_t = torch.as_tensor(self.action_params, dtype=self.dtype,
                                               device=self.device)

    def __repr__(self) -> str:
        return (f"TorchLegSimulator(device={str(self.device)!r}, dtype={self.dtype}, "
                f"threads={self.threads})")

    @property
    def device_name(self) -> str:
        return device_name(self.device)

    def advance(self, state, legs, record: bool = False):
        """:meth:`LegSimulator.advance` with PyTorch: the arrays are copied to the device, the
        legs simulated there, and the results copied back into the same NumPy arrays."""
        if legs.noise_keys.shape[0] > 0:
            raise SlampilotError(f"{type(self).__name__} reads noise tables, not counter keys: "
                                 f"drive Scenarios with LegSimulator.run, or pass "
                                 f"Scenarios.as_tables()")
        torch = _torch()
        B = len(state)
        out = LegResultArrays(np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.bool_),
                              np.zeros(B))
        rec = Recording.empty(B, self.max_steps, record)
        prev = torch.get_num_threads()
        if self.threads is not None and self.device.type == "cpu":
            torch.set_num_threads(max(1, int(self.threads)))
        try:
            with torch.no_grad():
                _simulate(self, torch, state, legs, out, rec, bool(record))
        finally:
            if self.threads is not None and self.device.type == "cpu":
                torch.set_num_threads(prev)
        return out, rec


# -- the simulation, stage by stage ------------------------------------------------------------
#
# Each stage names the kernel function it mirrors.  The working set ``W`` is a dict of tensors
# over the legs still running (row ``w`` is leg ``widx[w]`` of the batch); ``F`` holds the same
# entries for the whole batch and receives the final state of every leg.  ``active`` (Bw,) masks
# the legs that take the current step: a leg that has arrived or hit its step cap stays in
# ``W``, frozen, until the next compaction.

class _Odometry(NamedTuple):
    """An odometry model's coefficients (:meth:`OdometryModel.as_array`) as Python floats."""

    t0: float  #: translation std per m translated
    r0: float  #: rotation std per rad turned
    tr: float  #: translation std per rad turned
    rt: float  #: rotation std per m translated
    bias_t: float  #: 1 + translation bias
    bias_r: float  #: 1 + rotation bias

    @classmethod
    def of(cls, coef) -> "_Odometry":
        return cls(float(coef[0]), float(coef[1]), float(coef[2]), float(coef[3]),
                   1.0 + float(coef[4]), 1.0 + float(coef[5]))


class _Constants(NamedTuple):
    """What the stages read from a :class:`TorchLegSimulator`, as Python numbers."""

    dtrans: float
    max_turn: float
    look: float
    reach: float  #: the closest-point search's arc length, ``look + SEARCH_AHEAD_M``
    kp: float
    kd: float
    r_arrive2: float
    step_factor: float
    step_margin: int
    turn_tol: float
    max_range: float
    half_fov: float
    range_std: float
    bearing_std: float
    var_range: float
    var_bearing: float
    filter_scale: float
    gate: float
    world: _Odometry  #: the true motion's model
    filter: _Odometry  #: the filter's motion model
    invariant: bool  #: the right-invariant update (``filter.kind = "inekf"``)
    sense_at_start: bool  #: a filter that has not sensed yet does so before it moves
    min_range: float  #: landmarks nearer than this are not measured

    @classmethod
    def of(cls, sim) -> "_Constants":
        prm = sim.params
        look = float(prm.look)
        return cls(float(prm.dtrans), float(prm.max_turn), look, look + SEARCH_AHEAD_M,
                   float(prm.kp), float(prm.kd),
                   float(prm.arrival_radius) * float(prm.arrival_radius),
                   float(prm.step_factor), int(prm.step_margin), float(prm.turn_tol),
                   float(prm.max_range), float(prm.half_fov), float(prm.range_std),
                   float(prm.bearing_std), float(prm.var_range), float(prm.var_bearing),
                   float(prm.filter_scale), float(prm.gate), _Odometry.of(sim.coef_true),
                   _Odometry.of(sim.coef_filter), bool(prm.invariant > 0.0),
                   bool(prm.sense_at_start > 0.0), float(prm.min_range))


class _Window(NamedTuple):
    """The noise streams of steps ``first .. first + len - 1`` of the working legs."""

    first: int
    em: object  #: (Bw, Wn, 2) motion draws
    ez: object  #: (Bw, Wn, N, 2) measurement draws

    def covers(self, k: int) -> bool:
        return self.first <= k < self.first + self.em.shape[1]

    def at(self, k: int):
        """Step ``k``'s draws: ``em`` (Bw, 2), ``ez`` (Bw, N, 2)."""
        return self.em[:, k - self.first], self.ez[:, k - self.first]

    def take(self, keep) -> "_Window":
        return _Window(self.first, self.em[keep], self.ez[keep])


# The per-leg entries of the working set that are also results (written back to ``F``).
_RESULT_KEYS = ("true", "mu", "P", "slot", "lms", "nseen", "arrived", "dist", "steps")


def _simulate(sim, torch, state, legs, out, rec, record):
    """Advance every leg of ``state`` through ``legs`` on ``sim.device``; the results go into
    ``state`` (in place), ``out`` and, when ``record``, ``rec``.

    All working legs take time step ``k`` together; the loop ends when none is left running.
    """
    B = len(state.true_pose)
    if B == 0:
        return
    dev, dt = sim.device, sim.dtype
    c = _Constants.of(sim)
    M = legs.eps_motion.shape[2]
    F = _upload(torch, state, dev, dt)
    lm = _to_device(torch, legs.landmarks[np.asarray(legs.lm_index)], dt, dev)  # (B, N, 2)
    if c.sense_at_start:
        _first_look(torch, c, F, lm, legs, state.sensed, M)
    nrec = rec.true_path.shape[1] if record else 0
    recs = _start_recording(torch, F, nrec) if record else None
    W = _start_legs(torch, sim, c, F, lm, legs)
    widx = torch.arange(B, device=dev)  # the batch index of each working leg
    h_widx = np.arange(B)  # the same on the host, to index the noise streams there
    kk = torch.arange(SPLINE_RESOLUTION, device=dev)
    window = None
    k = 0
    active = ~W["arrived"] & (k < W["cap"])
    n_active = int(active.sum())
    while n_active > 0:
        if n_active <= 0.75 * len(widx):
            W, widx, h_widx, window, active = _compact(F, W, widx, h_widx, window, active)
        if window is None or not window.covers(k):
            window = _noise_window(torch, legs, h_widx, k, M, dev, dt)
        em, ez = window.at(k)
        mu = W["mu"]
        ex, ey, eth = mu[:, 0].clone(), mu[:, 1].clone(), mu[:, 2].clone()  # before predict
        u_trans, u_rot = _control(torch, c, W, active, ex, ey, eth, kk)
        _true_motion(torch, c, W, active, u_trans, u_rot, em)
        ekf_predict(torch, c, W, active, ex, ey, eth, u_trans, u_rot)
        sense_and_update(torch, c, W, active, ez)
        k += 1
        _end_step(torch, c, W, active)
        if record and k < nrec:
            _record_step(recs, widx, active, k, W)
        active = active & ~W["arrived"] & (k < W["cap"])
        n_active = int(active.sum())
    _write_back(F, W, widx, torch.ones(len(widx), dtype=torch.bool, device=dev))
    _download(F, recs, state, out, rec)


def _first_look(torch, c: _Constants, F, lm, legs, sensed, M):
    """The head of kernel.run_one_leg with ``filter.sense_at_start``: every filter that has not
    sensed yet measures from its true start pose (among the landmarks ``lm`` (B, N, 2)) before
    it moves, with the last row of its leg's measurement stream (a row no step reaches); in
    place on ``F``."""
    dev, dt = F["mu"].device, F["mu"].dtype
    look = _to_device(torch, ~np.asarray(sensed, dtype=bool), torch.bool, dev)
    if not bool(look.any()):
        return
    ni, li = np.asarray(legs.noise_index), np.asarray(legs.leg_index)
    W = dict(true=F["true"], mu=F["mu"], P=F["P"], slot=F["slot"], lms=F["lms"],
             nseen=F["nseen"], lm=lm)
    sense_and_update(torch, c, W, look, _to_device(torch, legs.eps_meas[ni, li, M - 1], dt,
                                                    dev))
    F["slot"], F["lms"], F["nseen"] = W["slot"], W["lms"], W["nseen"]  # mu, P: in place


def _to_device(torch, a, dtype, dev):
    """A copy of ``a`` on the device (never a view of the caller's array)."""
    return torch.tensor(np.asarray(a), dtype=dtype, device=dev)


def _upload(torch, state, dev, dt) -> dict:
    """The batch state on the device, and zeroed per-leg results: the tensors ``F`` that end
    up holding every leg's final state."""
    B = len(state.true_pose)
    return dict(true=_to_device(torch, state.true_pose, dt, dev),
                mu=_to_device(torch, state.mu, dt, dev),
                P=_to_device(torch, state.P, dt, dev),
                slot=_to_device(torch, state.slot_of, torch.int64, dev),
                lms=_to_device(torch, state.lm_of_slot, torch.int64, dev),
                nseen=_to_device(torch, state.n_seen, torch.int64, dev),
                steps=torch.zeros(B, dtype=torch.int64, device=dev),
                arrived=torch.zeros(B, dtype=torch.bool, device=dev),
                dist=torch.zeros(B, dtype=dt, device=dev))


def _start_recording(torch, F, nrec) -> dict:
    """Zeroed recordings of ``nrec`` steps with step 0 filled from the start state
    (kernel.record_step at step 0)."""
    B, dt, dev = len(F["true"]), F["true"].dtype, F["true"].device
    recs = dict(true=torch.zeros((B, nrec, 3), dtype=dt, device=dev),
                est=torch.zeros((B, nrec, 3), dtype=dt, device=dev),
                cov=torch.zeros((B, nrec, 3, 3), dtype=dt, device=dev))
    recs["true"][:, 0] = F["true"]
    recs["est"][:, 0] = F["mu"][:, :3]
    recs["cov"][:, 0] = F["P"][:, :3, :3]
    return recs


def _start_legs(torch, sim, c: _Constants, F, lm, legs) -> dict:
    """The working set at the start of the legs: the batch state ``F`` (shared, not copied),
    each leg's world (``lm`` (B, N, 2), on the device), waypoint, planned path, step cap and
    controller state, and whether it starts inside the arrival radius (the head of
    kernel.run_one_leg)."""
    dev, dt = sim.device, sim.dtype
    B = len(F["true"])
    wp = _to_device(torch, legs.waypoints, dt, dev)
    act = _to_device(torch, legs.actions, torch.int64, dev)
    spline = act >= 0
    mu = F["mu"]
    ex, ey, eth = mu[:, 0], mu[:, 1], mu[:, 2]
    wx, wy = wp[:, 0], wp[:, 1]
    px, py, cum, total = _plan(torch, ex, ey, eth, wx, wy,
                               sim.action_params_t[act.clamp(min=0)], spline)
    cap = (c.step_factor * total / c.dtrans).to(torch.int64) + c.step_margin
    d0x, d0y = ex - wx, ey - wy
    F["arrived"] = d0x * d0x + d0y * d0y <= c.r_arrive2
    return dict(true=F["true"], mu=F["mu"], P=F["P"], slot=F["slot"], lms=F["lms"],
                nseen=F["nseen"], arrived=F["arrived"], dist=F["dist"], steps=F["steps"],
                lm=lm, wp=wp, spline=spline, cap=cap, px=px, py=py, cum=cum,
                idx=torch.zeros(B, dtype=torch.int64, device=dev),
                turning=~spline,
                e_prev=torch.zeros(B, dtype=dt, device=dev),
                first=torch.ones(B, dtype=torch.bool, device=dev))


def _plan(torch, ex, ey, eth, wx, wy, prm_a, spline):
    """kernel.plan for every leg: the spline polyline ``px``, ``py`` (B, R) of each leg's action
    parameters ``prm_a`` (B, 3), its cumulative length ``cum`` (B, R), and the planned length
    (the polyline's, or the straight line's for the hand controller).

    ``spline_polyline`` and ``cumulative_length`` formula for formula; hand legs get a dummy
    polyline that is never used.
    """
    R = SPLINE_RESOLUTION
    dt, dev = ex.dtype, ex.device
    dx = wx - ex
    dy = wy - ey
    L = torch.sqrt(dx * dx + dy * dy)
    phi = torch.atan2(dy, dx) + prm_a[:, 1]
    t0x = prm_a[:, 0] * L * torch.cos(eth)
    t0y = prm_a[:, 0] * L * torch.sin(eth)
    t1x = prm_a[:, 2] * L * torch.cos(phi)
    t1y = prm_a[:, 2] * L * torch.sin(phi)
    ax = 2.0 * (ex - wx) + t0x + t1x
    ay = 2.0 * (ey - wy) + t0y + t1y
    bx = 3.0 * (wx - ex) - 2.0 * t0x - t1x
    by = 3.0 * (wy - ey) - 2.0 * t0y - t1y
    t = torch.arange(R, dtype=dt, device=dev) / float(R - 1)
    px = ((ax[:, None] * t + bx[:, None]) * t + t0x[:, None]) * t + ex[:, None]
    py = ((ay[:, None] * t + by[:, None]) * t + t0y[:, None]) * t + ey[:, None]
    sx = px[:, 1:] - px[:, :-1]
    sy = py[:, 1:] - py[:, :-1]
    seg = torch.sqrt(sx * sx + sy * sy)
    # cumulative_length: a sequential running sum (a parallel scan would round differently)
    cum_cols = [torch.zeros(len(ex), dtype=dt, device=dev)]
    for k in range(R - 1):
        cum_cols.append(cum_cols[-1] + seg[:, k])
    cum = torch.stack(cum_cols, dim=1)  # (B, R)
    straight = torch.sqrt((wx - ex) * (wx - ex) + (wy - ey) * (wy - ey))
    return px, py, cum, torch.where(spline, cum[:, -1], straight)


def _lookahead_point(torch, c: _Constants, W, active, ex, ey, kk):
    """The spline follower's goal point: ``closest_index`` (the first closest vertex among
    ``idx`` .. arc length ``cum[idx] + reach``; stored in ``W["idx"]`` for the running spline
    legs) then ``point_at_length(cum[idx] + look)``.  Returns ``(gx, gy)``, meaningful on
    spline legs only."""
    R = SPLINE_RESOLUTION
    px, py, cum = W["px"], W["py"], W["cum"]
    idx = W["idx"]
    cstart = cum.gather(1, idx[:, None])
    cand = (kk == idx[:, None]) | ((kk > idx[:, None]) & (cum <= cstart + c.reach))
    qx = px - ex[:, None]
    qy = py - ey[:, None]
    dq = torch.where(cand, qx * qx + qy * qy, math.inf)
    new_idx = torch.argmin(dq, dim=1)
    new_idx = torch.where(W["spline"] & active, new_idx, idx)
    W["idx"] = idx = new_idx
    s = cum.gather(1, idx[:, None])[:, 0] + c.look
    at_end = s >= cum[:, -1]
    seg_k = idx + ((kk > idx[:, None]) & (cum < s[:, None])).sum(1)
    seg_k = seg_k.clamp(max=R - 2)
    ck = cum.gather(1, seg_k[:, None])[:, 0]
    ck1 = cum.gather(1, seg_k[:, None] + 1)[:, 0]
    segl = ck1 - ck
    f = torch.where(segl <= 0.0, torch.zeros_like(segl), (s - ck) / segl)
    x0 = px.gather(1, seg_k[:, None])[:, 0]
    x1 = px.gather(1, seg_k[:, None] + 1)[:, 0]
    y0 = py.gather(1, seg_k[:, None])[:, 0]
    y1 = py.gather(1, seg_k[:, None] + 1)[:, 0]
    gx = torch.where(at_end, px[:, -1], x0 + f * (x1 - x0))
    gy = torch.where(at_end, py[:, -1], y0 + f * (y1 - y0))
    return gx, gy


def _control(torch, c: _Constants, W, active, ex, ey, eth, kk):
    """kernel.control: one odometry command ``(u_trans, u_rot)`` per leg from the estimate
    ``(ex, ey, eth)``.

    Spline legs steer at the lookahead point, hand legs at the waypoint (turning in place until
    the heading error is within ``turn_tol``, then P-D while driving).  The controller state
    (``turning``, ``first``, ``e_prev``) advances on the active legs only.
    """
    wx, wy = W["wp"][:, 0], W["wp"][:, 1]
    spl = W["spline"]
    gx, gy = _lookahead_point(torch, c, W, active, ex, ey, kk)
    gx = torch.where(spl, gx, wx)
    gy = torch.where(spl, gy, wy)
    e = wrap(torch, torch.atan2(gy - ey, gx - ex) - eth)
    turning, first = W["turning"], W["first"]
    stop_turn = ~spl & turning & (e.abs() <= c.turn_tol)
    turning = turning & ~stop_turn
    first = first | stop_turn
    e_prev = torch.where(first, e, W["e_prev"])
    u_pd = (c.kp * e + c.kd * (e - e_prev)).clamp(-c.max_turn, c.max_turn)
    in_place = ~spl & turning
    u_rot = torch.where(in_place, e.clamp(-c.max_turn, c.max_turn), u_pd)
    u_trans = torch.where(in_place, torch.zeros_like(e), torch.full_like(e, c.dtrans))
    W["turning"] = torch.where(active, turning, W["turning"])
    W["first"] = torch.where(active, torch.zeros_like(first), W["first"])
    W["e_prev"] = torch.where(active, e, W["e_prev"])
    return u_trans, u_rot


def _true_motion(torch, c: _Constants, W, active, u_trans, u_rot, em):
    """kernel.true_motion: the world executes the commands (move, then turn) with the motion
    draws ``em`` (Bw, 2); updates the true poses and distances of the active legs."""
    mt, mr, st, sr = motion_mean_std(c.world, u_trans, u_rot)
    a_t = mt + st * em[:, 0]
    a_r = mr + sr * em[:, 1]
    tp = W["true"]
    tx, ty, tth = tp[:, 0], tp[:, 1], tp[:, 2]
    tx = tx + a_t * torch.cos(tth)
    ty = ty + a_t * torch.sin(tth)
    tth = wrap(torch, tth + a_r)
    W["true"] = torch.where(active[:, None], torch.stack([tx, ty, tth], 1), tp)
    W["dist"] = torch.where(active, W["dist"] + a_t.abs(), W["dist"])


def _end_step(torch, c: _Constants, W, active):
    """One step done on the active legs: count it, and test arrival of the new estimate."""
    mu, wp = W["mu"], W["wp"]
    W["steps"] = W["steps"] + active.to(torch.int64)
    ax_, ay_ = mu[:, 0] - wp[:, 0], mu[:, 1] - wp[:, 1]
    W["arrived"] = torch.where(active, ax_ * ax_ + ay_ * ay_ <= c.r_arrive2, W["arrived"])


def _record_step(recs, widx, active, k, W):
    """kernel.record_step at step ``k`` for the active legs: true pose, estimated pose, pose
    covariance."""
    g = widx[active]
    recs["true"][g, k] = W["true"][active]
    recs["est"][g, k] = W["mu"][active, :3]
    recs["cov"][g, k] = W["P"][active, :3, :3]


def _write_back(F, W, widx, sel):
    """Copy the results of the working legs ``sel`` (bool mask over the working set) into the
    batch tensors ``F``."""
    g = widx[sel]
    for name in _RESULT_KEYS:
        F[name][g] = W[name][sel]


def _compact(F, W, widx, h_widx, window, active):
    """Drop the legs that are no longer running from the working set, after writing their
    results back; returns the new ``(W, widx, h_widx, window, active)``."""
    _write_back(F, W, widx, ~active)
    keep = active
    W = {name: v[keep] for name, v in W.items()}
    keep_h = keep.cpu().numpy()
    if window is not None:
        window = window.take(keep)
    return W, widx[keep], h_widx[keep_h], window, active[keep]


def _noise_window(torch, legs, h_widx, k, M, dev, dt) -> _Window:
    """The noise draws of the working legs for a window of steps from ``k`` (streams read at
    ``step % M``), copied to the device: about ``_WINDOW_BYTES``, 4 to 64 steps."""
    N = legs.eps_meas.shape[3]
    per_leg_step = max(1, (N + 1) * 2 * 8)
    wn = int(min(64, max(4, _WINDOW_BYTES // max(1, len(h_widx) * per_leg_step))))
    ks = (k + np.arange(wn)) % M
    ni = np.asarray(legs.noise_index)[h_widx][:, None]
    li = legs.leg_index[h_widx][:, None]
    return _Window(k, torch.as_tensor(legs.eps_motion[ni, li, ks[None, :]], device=dev).to(dt),
                   torch.as_tensor(legs.eps_meas[ni, li, ks[None, :]], device=dev).to(dt))


def _download(F, recs, state, out, rec):
    """Copy the final batch state into ``state``, the per-leg results into ``out`` and the
    recordings (if any) into ``rec``: the caller's NumPy arrays, in place."""
    state.true_pose[:] = F["true"].cpu().numpy()
    state.mu[:] = F["mu"].cpu().numpy()
    state.P[:] = F["P"].cpu().numpy()
    state.slot_of[:] = F["slot"].cpu().numpy()
    state.lm_of_slot[:] = F["lms"].cpu().numpy()
    state.n_seen[:] = F["nseen"].cpu().numpy()
    state.sensed[:] = True  # as the kernel: a filter that has driven a leg has sensed
    out.steps[:] = F["steps"].cpu().numpy()
    out.failed[:] = (~F["arrived"]).cpu().numpy()
    out.distance[:] = F["dist"].cpu().numpy()
    if recs is not None:
        rec.true_path[:] = recs["true"].cpu().numpy()
        rec.est_path[:] = recs["est"].cpu().numpy()
        rec.pose_covs[:] = recs["cov"].cpu().numpy()
