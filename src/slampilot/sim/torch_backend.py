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

The arithmetic is written operation for operation like the kernel (same association, no fused
multiply-adds, no matrix products), in float64 by default, so the two engines agree to rounding:
only the last-bit differences of the transcendental functions (``sin``, ``cos``, ``atan2`` from
different math libraries) separate them.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SlampilotError
from ..models.follower import SEARCH_AHEAD_M, SPLINE_RESOLUTION
from .arrays import LegResultArrays, Recording
from .simulator import LegSimulator

_PI = float(np.pi)
_TWO_PI = 2.0 * float(np.pi)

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
        if cfg.filter.kind != "ekf" or cfg.filter.sense_at_start:
            raise SlampilotError("the torch backend implements the textbook filter only: set "
                                 "filter.kind = \"ekf\" and filter.sense_at_start = false")
        super().__init__(cfg, threads)
        self.device = torch.device(default_device() if device is None else device)
        self.dtype = torch.float64 if dtype is None else dtype
        if not self.dtype.is_floating_point:
            raise SlampilotError(f"dtype must be a floating type, got {self.dtype}")
        self._params_t = torch.as_tensor(self.action_params, dtype=self.dtype, device=self.device)

    def __repr__(self) -> str:
        return (f"TorchLegSimulator(device={str(self.device)!r}, dtype={self.dtype}, "
                f"threads={self.threads})")

    @property
    def device_name(self) -> str:
        return device_name(self.device)

    def advance(self, state, legs, record: bool = False):
        """:meth:`LegSimulator.advance` with PyTorch: the arrays are copied to the device, the
        legs simulated there, and the results copied back into the same NumPy arrays."""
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
                _simulate(self, torch, state, legs.landmarks, np.asarray(legs.lm_index),
                          legs.waypoints, legs.actions, legs.eps_motion, legs.eps_meas,
                          np.asarray(legs.noise_index), legs.leg_index, out.steps, out.failed,
                          out.distance, rec.true_path, rec.est_path, rec.pose_covs, bool(record))
        finally:
            if self.threads is not None and self.device.type == "cpu":
                torch.set_num_threads(prev)
        return out, rec


# -- the simulation ----------------------------------------------------------------------------

def _wrap(torch, a):
    """The kernel's ``wrap``: ``(a + pi) % 2 pi - pi``, folded below +pi.

    ``torch.remainder`` is Python's float modulo (CPython's and Numba's): ``fmod``, plus the
    divisor when the signs differ, on the CPU and on CUDA, so this is bit for bit the kernel's.
    """
    w = torch.remainder(a + _PI, _TWO_PI) - _PI
    return torch.where(w >= _PI, w - _TWO_PI, w)


def _simulate(sim, torch, state, landmarks, lm_index, waypoints, actions, eps_motion, eps_meas,
              noise_index, leg_idx, steps_out, failed_out, dist_out, rec_true, rec_est, rec_cov,
              record):
    dev, dt = sim.device, sim.dtype
    prm = sim.params
    coef = sim.coef_true
    B = len(state.true_pose)
    if B == 0:
        return
    N = state.slot_of.shape[1]
    D = state.P.shape[1]
    M = eps_motion.shape[2]
    R = SPLINE_RESOLUTION

    dtrans = float(prm.dtrans)
    max_turn = float(prm.max_turn)
    look = float(prm.look)
    kp = float(prm.kp)
    kd = float(prm.kd)
    r_arrive2 = float(prm.arrival_radius) * float(prm.arrival_radius)
    sfactor = float(prm.step_factor)
    smargin = int(prm.step_margin)
    turn_tol = float(prm.turn_tol)
    max_range = float(prm.max_range)
    half_fov = float(prm.half_fov)
    rstd = float(prm.range_std)
    bstd = float(prm.bearing_std)
    var_r = float(prm.var_range)
    var_b = float(prm.var_bearing)
    fscale = float(prm.filter_scale)
    gate = float(prm.gate)
    reach = look + SEARCH_AHEAD_M
    c_t0, c_r0, c_tr, c_rt = (float(coef[i]) for i in range(4))
    bias_t, bias_r = 1.0 + float(coef[4]), 1.0 + float(coef[5])

    def T(a, dtype=dt):
        """A copy on the device (never a view of the caller's array)."""
        return torch.tensor(np.asarray(a), dtype=dtype, device=dev)

    def motion_mean_std(u_t, u_r):
        at, ar = u_t.abs(), u_r.abs()
        return u_t * bias_t, u_r * bias_r, c_t0 * at + c_tr * ar, c_r0 * ar + c_rt * at

    # -- the batch on the device (the full tensors hold the results) -------------------------
    F_true = T(state.true_pose)
    F_mu = T(state.mu)
    F_P = T(state.P)
    F_slot = T(state.slot_of, torch.int64)
    F_lms = T(state.lm_of_slot, torch.int64)
    F_nseen = T(state.n_seen, torch.int64)
    F_steps = torch.zeros(B, dtype=torch.int64, device=dev)
    F_arrived = torch.zeros(B, dtype=torch.bool, device=dev)
    F_dist = torch.zeros(B, dtype=dt, device=dev)

    nrec = rec_true.shape[1] if record else 0
    if record:
        R_true = torch.zeros((B, nrec, 3), dtype=dt, device=dev)
        R_est = torch.zeros((B, nrec, 3), dtype=dt, device=dev)
        R_cov = torch.zeros((B, nrec, 3, 3), dtype=dt, device=dev)
        R_true[:, 0] = F_true
        R_est[:, 0] = F_mu[:, :3]
        R_cov[:, 0] = F_P[:, :3, :3]

    # -- per-leg constants and the controller's start --------------------------------------------
    lm = T(landmarks[lm_index])  # (B, N, 2)
    wp = T(waypoints)
    act = T(actions, torch.int64)
    spline = act >= 0
    prm_a = sim._params_t[act.clamp(min=0)]  # hand legs: a dummy, never used
    ex, ey, eth = F_mu[:, 0], F_mu[:, 1], F_mu[:, 2]
    wx, wy = wp[:, 0], wp[:, 1]
    # spline_polyline, formula for formula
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
    cum_cols = [torch.zeros(B, dtype=dt, device=dev)]
    for k in range(R - 1):
        cum_cols.append(cum_cols[-1] + seg[:, k])
    cum = torch.stack(cum_cols, dim=1)  # (B, R)
    straight = torch.sqrt((wx - ex) * (wx - ex) + (wy - ey) * (wy - ey))
    total = torch.where(spline, cum[:, -1], straight)
    cap = (sfactor * total / dtrans).to(torch.int64) + smargin
    d0x, d0y = ex - wx, ey - wy
    F_arrived = d0x * d0x + d0y * d0y <= r_arrive2

    # -- the working set: legs still running (compacted as legs finish) ----------------------------
    widx = torch.arange(B, device=dev)
    W = dict(true=F_true, mu=F_mu, P=F_P, slot=F_slot, lms=F_lms, nseen=F_nseen,
             arrived=F_arrived, dist=F_dist, steps=F_steps, lm=lm, wp=wp, spline=spline, cap=cap,
             px=px, py=py, cum=cum,
             idx=torch.zeros(B, dtype=torch.int64, device=dev),
             turning=~spline,
             e_prev=torch.zeros(B, dtype=dt, device=dev),
             first=torch.ones(B, dtype=torch.bool, device=dev))
    h_noise, h_leg = noise_index, leg_idx  # host copies, indexed with widx on the host
    h_widx = np.arange(B)
    kk = torch.arange(R, device=dev)

    def write_back(sel):
        """Copy the working legs ``sel`` (bool mask over the working set) to the results."""
        g = widx[sel]
        F_true[g] = W["true"][sel]
        F_mu[g] = W["mu"][sel]
        F_P[g] = W["P"][sel]
        F_slot[g] = W["slot"][sel]
        F_lms[g] = W["lms"][sel]
        F_nseen[g] = W["nseen"][sel]
        F_arrived[g] = W["arrived"][sel]
        F_dist[g] = W["dist"][sel]
        F_steps[g] = W["steps"][sel]

    window = None  # (first step, em (Bw, Wn, 2), ez (Bw, Wn, N, 2)) on the device
    per_leg_step = max(1, (N + 1) * 2 * 8)
    k = 0
    active = ~W["arrived"] & (k < W["cap"])
    n_active = int(active.sum())
    while n_active > 0:
        Bw = len(widx)
        # -- drop finished legs once they are a quarter of the working set ----------------------
        if n_active <= 0.75 * Bw:
            done = ~active
            write_back(done)
            keep = active
            W = {name: v[keep] for name, v in W.items()}
            keep_h = keep.cpu().numpy()
            widx = widx[keep]
            h_widx = h_widx[keep_h]
            if window is not None:
                window = (window[0], window[1][keep], window[2][keep])
            active = active[keep]
            Bw = len(widx)
        # -- noise streams of this window of steps ----------------------------------------------
        if window is None or k >= window[0] + window[1].shape[1]:
            wn = int(min(64, max(4, _WINDOW_BYTES // max(1, Bw * per_leg_step))))
            ks = (k + np.arange(wn)) % M
            ni = h_noise[h_widx][:, None]
            li = h_leg[h_widx][:, None]
            window = (k, torch.as_tensor(eps_motion[ni, li, ks[None, :]], device=dev).to(dt),
                      torch.as_tensor(eps_meas[ni, li, ks[None, :]], device=dev).to(dt))
        em = window[1][:, k - window[0]]  # (Bw, 2)
        ez = window[2][:, k - window[0]]  # (Bw, N, 2)

        mu, P = W["mu"], W["P"]
        ex, ey, eth = mu[:, 0].clone(), mu[:, 1].clone(), mu[:, 2].clone()
        wx, wy = W["wp"][:, 0], W["wp"][:, 1]
        spl = W["spline"]
        # -- controller: one odometry command from the estimate --------------------------------
        px, py, cum = W["px"], W["py"], W["cum"]
        idx = W["idx"]
        # closest_index: the first closest vertex among idx..(arc length cum[idx] + reach)
        cstart = cum.gather(1, idx[:, None])
        cand = (kk == idx[:, None]) | ((kk > idx[:, None]) & (cum <= cstart + reach))
        qx = px - ex[:, None]
        qy = py - ey[:, None]
        dq = torch.where(cand, qx * qx + qy * qy, math.inf)
        new_idx = torch.argmin(dq, dim=1)
        new_idx = torch.where(spl & active, new_idx, idx)
        W["idx"] = idx = new_idx
        # point_at_length(cum[idx] + look)
        s = cum.gather(1, idx[:, None])[:, 0] + look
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
        gx = torch.where(spl, gx, wx)
        gy = torch.where(spl, gy, wy)
        e = _wrap(torch, torch.atan2(gy - ey, gx - ex) - eth)
        turning, first = W["turning"], W["first"]
        stop_turn = ~spl & turning & (e.abs() <= turn_tol)
        turning = turning & ~stop_turn
        first = first | stop_turn
        e_prev = torch.where(first, e, W["e_prev"])
        u_pd = (kp * e + kd * (e - e_prev)).clamp(-max_turn, max_turn)
        in_place = ~spl & turning
        u_rot = torch.where(in_place, e.clamp(-max_turn, max_turn), u_pd)
        u_trans = torch.where(in_place, torch.zeros_like(e), torch.full_like(e, dtrans))
        W["turning"] = torch.where(active, turning, W["turning"])
        W["first"] = torch.where(active, torch.zeros_like(first), W["first"])
        W["e_prev"] = torch.where(active, e, W["e_prev"])

        # -- the world: true motion with noise ----------------------------------------------------
        mt, mr, st, sr = motion_mean_std(u_trans, u_rot)
        a_t = mt + st * em[:, 0]
        a_r = mr + sr * em[:, 1]
        tp = W["true"]
        tx, ty, tth = tp[:, 0], tp[:, 1], tp[:, 2]
        tx = tx + a_t * torch.cos(tth)
        ty = ty + a_t * torch.sin(tth)
        tth = _wrap(torch, tth + a_r)
        W["true"] = tp = torch.where(active[:, None], torch.stack([tx, ty, tth], 1), tp)
        tx, ty, tth = tp[:, 0], tp[:, 1], tp[:, 2]
        W["dist"] = torch.where(active, W["dist"] + a_t.abs(), W["dist"])

        # -- the filter: prediction (ekf_predict) -------------------------------------------------
        st = st * fscale
        sr = sr * fscale
        c = torch.cos(eth)
        sn = torch.sin(eth)
        mu_p = torch.stack([ex + mt * c, ey + mt * sn, _wrap(torch, eth + mr)], 1)
        mu[:, :3] = torch.where(active[:, None], mu_p, mu[:, :3])
        g02 = (-mt * sn)[:, None]
        g12 = (mt * c)[:, None]
        am = active[:, None]
        r0 = P[:, 0, :] + g02 * P[:, 2, :]
        r1 = P[:, 1, :] + g12 * P[:, 2, :]
        P[:, 0, :] = torch.where(am, r0, P[:, 0, :])
        P[:, 1, :] = torch.where(am, r1, P[:, 1, :])
        c0 = P[:, :, 0] + g02 * P[:, :, 2]
        c1 = P[:, :, 1] + g12 * P[:, :, 2]
        P[:, :, 0] = torch.where(am, c0, P[:, :, 0])
        P[:, :, 1] = torch.where(am, c1, P[:, :, 1])
        vt = st * st
        zero = torch.zeros_like(vt)
        P[:, 0, 0] += torch.where(active, c * c * vt, zero)
        P[:, 0, 1] += torch.where(active, c * sn * vt, zero)
        P[:, 1, 0] += torch.where(active, c * sn * vt, zero)
        P[:, 1, 1] += torch.where(active, sn * sn * vt, zero)
        P[:, 2, 2] += torch.where(active, sr * sr, zero)

        # -- sensing: every landmark in range and in the field of view ----------------------------
        lm = W["lm"]
        ldx = lm[:, :, 0] - tx[:, None]
        ldy = lm[:, :, 1] - ty[:, None]
        rng = torch.sqrt(ldx * ldx + ldy * ldy)
        brg = _wrap(torch, torch.atan2(ldy, ldx) - tth[:, None])
        vis = active[:, None] & ~(rng > max_range) & ~(brg.abs() > half_fov)
        if N:
            _fuse(torch, W, vis, rng, brg, ez, rstd, bstd, var_r, var_b, gate, N, D)

        # -- bookkeeping: one step done -----------------------------------------------------------
        k += 1
        W["steps"] = W["steps"] + active.to(torch.int64)
        ax_, ay_ = mu[:, 0] - wx, mu[:, 1] - wy
        W["arrived"] = torch.where(active, ax_ * ax_ + ay_ * ay_ <= r_arrive2, W["arrived"])
        if record and k < nrec:
            g = widx[active]
            R_true[g, k] = tp[active]
            R_est[g, k] = mu[active, :3]
            R_cov[g, k] = P[active, :3, :3]
        active = active & ~W["arrived"] & (k < W["cap"])
        n_active = int(active.sum())

    write_back(torch.ones(len(widx), dtype=torch.bool, device=dev))
    state.true_pose[:] = F_true.cpu().numpy()
    state.mu[:] = F_mu.cpu().numpy()
    state.P[:] = F_P.cpu().numpy()
    state.slot_of[:] = F_slot.cpu().numpy()
    state.lm_of_slot[:] = F_lms.cpu().numpy()
    state.n_seen[:] = F_nseen.cpu().numpy()
    steps_out[:] = F_steps.cpu().numpy()
    failed_out[:] = (~F_arrived).cpu().numpy()
    dist_out[:] = F_dist.cpu().numpy()
    if record:
        rec_true[:] = R_true.cpu().numpy()
        rec_est[:] = R_est.cpu().numpy()
        rec_cov[:] = R_cov.cpu().numpy()


def _fuse(torch, W, vis, rng, brg, ez, rstd, bstd, var_r, var_b, gate, N, D):
    """Fuse every visible landmark of every leg (``vis`` (Bw, N)) into its filter, each leg's
    landmarks in index order, as the kernel's loop over ``j`` with ``ekf_observe_ws``.

    Round ``r`` of the wavefront fuses the ``r``-th visible landmark of every leg that sees more
    than ``r``; legs are sorted by decreasing count so that those are a prefix.  What a round
    needs per leg (measurement, slot, whether it is a first sighting and which slot it takes) is
    known at the start: a landmark is measured once per step, so its slot changes only in its
    own round, and a first sighting takes ``n_seen`` plus the first sightings before it.

    Two-component quantities of the kernel (``[dx, dy]``, the rows of ``H``, the columns of
    ``P H^T``...) are carried along trailing axes of size 2 where that saves operations; every
    sum of products is still written out term by term in the kernel's order.
    """
    dev = vis.device
    mu, P = W["mu"], W["P"]
    slot, nseen = W["slot"], W["nseen"]
    jar = torch.arange(N, device=dev)
    zr = rng + rstd * ez[:, :, 0]
    zb = _wrap(torch, brg + bstd * ez[:, :, 1])
    count = vis.sum(1)
    key = torch.where(vis, jar, N + jar).sort(dim=1).values  # visible j first, ascending
    valid = key < N
    jj = torch.where(valid, key, key - N)  # (Bw, N): a permutation of 0..N-1 per leg
    slot_r = slot.gather(1, jj)
    init_r = valid & (slot_r < 0)
    init_i = init_r.to(torch.int64)
    ns_r = nseen[:, None] + init_i.cumsum(1) - init_i  # the slot a first sighting takes
    n_round = (count[None, :] > jar[:, None]).sum(1)
    info = torch.cat([n_round, init_i.sum(0), (nseen + init_i.sum(1)).max().view(1)]).tolist()
    rounds = [n for n in info[:N] if n > 0]
    if not rounds:
        return
    n_init = info[N:2 * N]
    nm = min(3 + 2 * int(info[2 * N]), D)  # every filter's active block fits in the leading nm
    n0 = rounds[0]
    perm = torch.argsort(count, descending=True, stable=True)[:n0]
    # per (leg, round), legs in round order
    two = torch.arange(2, device=dev)
    zr_p = zr.gather(1, jj)[perm]
    zb_p = zb.gather(1, jj)[perm]
    init_p = init_r[perm]
    i0_p = (3 + 2 * slot_r.clamp(min=0))[perm][:, :, None] + two  # (n0, N, 2): [i, i + 1]
    ii_p = torch.where(init_r, 3 + 2 * ns_r, 0)[perm][:, :, None] + two  # new slot, or [0, 1]
    sgn = torch.tensor([1.0, -1.0], dtype=P.dtype, device=dev)
    Pp = P[perm, :nm, :nm]
    Mp = mu[perm, :nm]
    triu = _triu(torch, nm, dev)
    for r, nr in enumerate(rounds):
        Pn = Pp[:nr]
        mn = Mp[:nr]
        zr_s = zr_p[:nr, r]
        zb_s = zb_p[:nr, r]
        if n_init[r] < nr:
            # -- update of landmarks seen before (kept only where seen before) --
            mg, Pg = mn, Pn
            idx2 = i0_p[:nr, r]
            d = mg.gather(1, idx2) - mg[:, 0:2]  # [dx, dy]
            dd = d * d
            q = dd[:, 0:1] + dd[:, 1:2]
            sq = torch.sqrt(q)
            H = torch.stack([-d / sq, d.flip(1) * sgn / q], 1)  # [[h00, h01], [h10, h11]]
            cols = Pg.gather(2, idx2[:, None, :].expand(nr, nm, 2))  # [P[k, i], P[k, i + 1]]
            Dd = Pg[:, :, 0:2] - cols
            d0, d1 = Dd[:, :, 0:1], Dd[:, :, 1:2]
            pht = d0 * H[:, None, :, 0] + d1 * H[:, None, :, 1]  # (nr, nm, 2): P H^T
            pht[:, :, 1] -= Pg[:, :, 2]
            e = pht[:, 0:2, :] - pht.gather(1, idx2[:, :, None].expand(nr, 2, 2))
            S = H[:, :, 0:1] * e[:, None, 0, :] + H[:, :, 1:2] * e[:, None, 1, :]
            s00 = S[:, 0, 0] + var_r
            s01 = S[:, 0, 1]
            s11 = S[:, 1, 1] - pht[:, 2, 1] + var_b
            det = s00 * s11 - s01 * s01
            Si = torch.stack([s11, -s01, -s01, s00], 1).view(nr, 2, 2) / det[:, None, None]
            nu = torch.stack([zr_s - sq[:, 0],
                              _wrap(torch, zb_s - (torch.atan2(d[:, 1], d[:, 0]) - mg[:, 2]))],
                             1)
            ph0, ph1 = pht[:, :, 0], pht[:, :, 1]
            k0 = ph0 * Si[:, 0:1, 0] + ph1 * Si[:, 1:2, 0]  # K = P H^T S^-1, (nr, nm) x 2
            k1 = ph0 * Si[:, 0:1, 1] + ph1 * Si[:, 1:2, 1]
            mu_u = mg + (k0 * nu[:, 0:1] + k1 * nu[:, 1:2])
            mu_u[:, 2] = _wrap(torch, mu_u[:, 2])
            ph0, ph1 = ph0.contiguous(), ph1.contiguous()
            U = Pg - (k0[:, :, None] * ph0[:, None, :] + k1[:, :, None] * ph1[:, None, :])
            U = torch.where(triu, U, U.transpose(1, 2))  # the upper triangle, mirrored
            ok = None
            if n_init[r] > 0:
                ok = ~init_p[:nr, r]
            if gate != math.inf:
                n0_, n1_ = nu[:, 0], nu[:, 1]
                i00, i01, i11 = Si[:, 0, 0], Si[:, 0, 1], Si[:, 1, 1]
                nis = n0_ * (i00 * n0_ + i01 * n1_) + n1_ * (i01 * n0_ + i11 * n1_)
                ok = ~(nis > gate) if ok is None else ok & ~(nis > gate)
            if ok is None:
                Pn, mn = U, mu_u
            else:
                Pn = torch.where(ok[:, None, None], U, Pg)
                mn = torch.where(ok[:, None], mu_u, mg)
        if n_init[r] > 0:
            # -- initialisation at first sight: the next free slot's rows and columns; legs
            # without one write their rows/columns 0 and 1 back unchanged --
            init = init_p[:nr, r]
            ic = init[:, None, None]
            ii2 = ii_p[:nr, r]
            rows = torch.arange(nr, device=dev)[:, None]
            ang = mn[:, 2] + zb_s
            ca = torch.cos(ang)
            sa = torch.sin(ang)
            cs = torch.stack([ca, sa], 1)
            lxy = mn[:, 0:2] + zr_s[:, None] * cs
            g = zr_s[:, None] * torch.stack([-sa, ca], 1)  # [g0, g1]
            v = Pn[:, 0:2, :] + g[:, :, None] * Pn[:, 2:3, :]  # new rows i, i + 1
            p0 = v[:, 0, 0:2] + g * v[:, 0, 2:3]  # [p00, p01]
            p11 = v[:, 1, 1] + g[:, 1] * v[:, 1, 2]
            rr = zr_s * zr_s * var_b
            cc = ca * ca
            ss = sa * sa
            csn = ca * sa
            p00 = p0[:, 0] + (cc * var_r + ss * rr)
            p01 = p0[:, 1] + (csn * var_r - csn * rr)
            p11 = p11 + (ss * var_r + cc * rr)
            Pn[rows, ii2, :] = torch.where(ic, v, Pn[:, 0:2, :])
            Pn[rows, :, ii2] = torch.where(ic, v, Pn[:, :, 0:2].transpose(1, 2))
            blk = torch.stack([p00, p01, p01, p11], 1).view(nr, 2, 2)
            Pn[rows[:, :, None], ii2[:, :, None], ii2[:, None, :]] = \
                torch.where(ic, blk, Pn[:, 0:2, 0:2])
            mn[rows, ii2] = torch.where(init[:, None], lxy, mn[:, 0:2])
        if Pn.data_ptr() != Pp.data_ptr():  # else the round wrote into Pp in place
            Pp[:nr] = Pn
        if mn.data_ptr() != Mp.data_ptr():
            Mp[:nr] = mn
    P[perm, :nm, :nm] = Pp
    mu[perm, :nm] = Mp
    # the slot bookkeeping of the first sightings
    W["slot"] = slot.scatter(1, jj, torch.where(init_r, ns_r, slot_r))
    wide = torch.cat([W["lms"], torch.zeros_like(W["lms"][:, :1])], 1)
    wide.scatter_(1, torch.where(init_r, ns_r, N), torch.where(init_r, jj, 0))
    W["lms"] = wide[:, :N].contiguous()
    W["nseen"] = nseen + init_i.sum(1)


_TRIU: dict = {}


def _triu(torch, n, dev):
    """(1, n, n) mask of the upper triangle, diagonal included (cached per size and device)."""
    key = (n, str(dev))
    m = _TRIU.get(key)
    if m is None:
        ar = torch.arange(n, device=dev)
        m = _TRIU[key] = (ar[:, None] <= ar[None, :])[None]
    return m
