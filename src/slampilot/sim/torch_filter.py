"""The PyTorch backend's filter: the kernel's EKF-SLAM over a batch of filters, as tensors.

What :mod:`slampilot.sim.torch_backend` runs at each time step for the filter, stage for stage
as the compiled kernel (:mod:`slampilot.models.ekf`, ``kernel.sense_and_update``):
:func:`ekf_predict`, then :func:`sense_and_update`, which fuses the visible landmarks of every
leg as a *wavefront* (:func:`fuse`: round ``r`` fuses the ``r``-th visible landmark of every leg
that sees more than ``r``, so each leg still fuses its landmarks in index order), each round
:func:`update_seen` (with :func:`invariant_correction` for the right-invariant kind) on the
re-sightings and :func:`initialise` on the first sightings.

Every function takes the torch module as its first argument (PyTorch is imported only when the
backend is used) and ``c``, the backend's constants (``torch_backend._Constants``: noise
variances, the gate, the filter kind, the filter's odometry model).  The arithmetic is written
operation for operation like the kernel's, in the same order, so the two agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np

PI_ = float(np.pi)
TWO_PI_ = 2.0 * float(np.pi)


def wrap(torch, a):
    """The kernel's ``wrap``: ``(a + pi) % 2 pi - pi``, folded below +pi.

    ``torch.remainder`` is Python's float modulo (CPython's and Numba's): ``fmod``, plus the
    divisor when the signs differ, on the CPU and on CUDA, so this is bit for bit the kernel's.
    """
    w = torch.remainder(a + PI_, TWO_PI_) - PI_
    return torch.where(w >= PI_, w - TWO_PI_, w)


def motion_mean_std(m, u_t, u_r):
    """models.motion.motion_mean_std: ``(mean_trans, mean_rot, std_trans, std_rot)``."""
    at, ar = u_t.abs(), u_r.abs()
    return u_t * m.bias_t, u_r * m.bias_r, m.t0 * at + m.tr * ar, m.r0 * ar + m.rt * at


def ekf_predict(torch, c, W, active, ex, ey, eth, u_trans, u_rot):
    """models.ekf.ekf_predict on the active legs, in place on ``W["mu"]`` and ``W["P"]``;
    ``(ex, ey, eth)`` is the estimate before the step."""
    mu, P = W["mu"], W["P"]
    mt, mr, st, sr = motion_mean_std(c.filter, u_trans, u_rot)
    st = st * c.filter_scale
    sr = sr * c.filter_scale
    cth = torch.cos(eth)
    sn = torch.sin(eth)
    mu_p = torch.stack([ex + mt * cth, ey + mt * sn, wrap(torch, eth + mr)], 1)
    mu[:, :3] = torch.where(active[:, None], mu_p, mu[:, :3])
    g02 = (-mt * sn)[:, None]
    g12 = (mt * cth)[:, None]
    am = active[:, None]
    # rows 0 and 1 of G P, then columns 0 and 1 of (G P) G^T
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
    P[:, 0, 0] += torch.where(active, cth * cth * vt, zero)
    P[:, 0, 1] += torch.where(active, cth * sn * vt, zero)
    P[:, 1, 0] += torch.where(active, cth * sn * vt, zero)
    P[:, 1, 1] += torch.where(active, sn * sn * vt, zero)
    P[:, 2, 2] += torch.where(active, sr * sr, zero)


def sense_and_update(torch, c, W, active, ez):
    """kernel.sense_and_update: every landmark within range (``min_range`` to ``max_range``) and
    field of view of the true pose is measured (draws ``ez`` (Bw, N, 2)) and fused, each leg's
    in landmark order."""
    tp = W["true"]
    tx, ty, tth = tp[:, 0], tp[:, 1], tp[:, 2]
    lm = W["lm"]
    ldx = lm[:, :, 0] - tx[:, None]
    ldy = lm[:, :, 1] - ty[:, None]
    rng = torch.sqrt(ldx * ldx + ldy * ldy)
    brg = wrap(torch, torch.atan2(ldy, ldx) - tth[:, None])
    vis = (active[:, None] & ~(rng > c.max_range) & ~(rng < c.min_range)
           & ~(brg.abs() > c.half_fov))
    if lm.shape[1]:
        fuse(torch, c, W, vis, rng, brg, ez)


# -- sensing: the wavefront of sequential updates -----------------------------------------------

def fuse(torch, c, W, vis, rng, brg, ez):
    """Fuse every visible landmark of every leg (``vis`` (Bw, N)) into its filter, each leg's
    landmarks in index order, as the kernel's loop over ``j`` with ``ekf_observe_ws``.

    Round ``r`` of the wavefront fuses the ``r``-th visible landmark of every leg that sees more
    than ``r``; legs are sorted by decreasing count so that those are a prefix.  What a round
    needs per leg (measurement, slot, whether it is a first sighting and which slot it takes) is
    known at the start: a landmark is measured once per step, so its slot changes only in its
    own round, and a first sighting takes ``n_seen`` plus the first sightings before it.  Each
    round is :func:`update_seen` on the legs re-sighting a landmark, then :func:`initialise`
    on those seeing one for the first time.
    """
    dev = vis.device
    mu, P = W["mu"], W["P"]
    slot, nseen = W["slot"], W["nseen"]
    N, D = slot.shape[1], P.shape[1]
    jar = torch.arange(N, device=dev)
    zr = rng + c.range_std * ez[:, :, 0]
    zb = wrap(torch, brg + c.bearing_std * ez[:, :, 1])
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
    triu = upper_mask(torch, nm, dev)
    for r, nr in enumerate(rounds):
        Pn = Pp[:nr]
        mn = Mp[:nr]
        zr_s = zr_p[:nr, r]
        zb_s = zb_p[:nr, r]
        if n_init[r] < nr:
            skip = init_p[:nr, r] if n_init[r] > 0 else None
            Pn, mn = update_seen(torch, c, Pn, mn, zr_s, zb_s, i0_p[:nr, r], skip, triu, sgn)
        if n_init[r] > 0:
            initialise(torch, c, Pn, mn, zr_s, zb_s, init_p[:nr, r], ii_p[:nr, r])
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


def update_seen(torch, c, Pg, mg, zr_s, zb_s, idx2, skip, triu, sgn):
    """The update half of ``ekf_observe_ws`` for one wavefront round: ``nr`` filters (``Pg``
    (nr, nm, nm), ``mg`` (nr, nm)) each fuse a measurement ``(zr_s, zb_s)`` of the landmark in
    state indices ``idx2`` (nr, 2).  Returns the new ``(P, mu)``; filters where ``skip`` (or
    the innovation gate) says so keep their old ones.  ``triu`` is :func:`upper_mask`'s mask,
    ``sgn`` the tensor ``[1, -1]``.

    Two-component quantities of the kernel (``[dx, dy]``, the rows of ``H``, the columns of
    ``P H^T``...) are carried along trailing axes of size 2 where that saves operations; every
    sum of products is still written out term by term in the kernel's order.
    """
    nr, nm = mg.shape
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
    s00 = S[:, 0, 0] + c.var_range
    s01 = S[:, 0, 1]
    s11 = S[:, 1, 1] - pht[:, 2, 1] + c.var_bearing
    det = s00 * s11 - s01 * s01
    Si = torch.stack([s11, -s01, -s01, s00], 1).view(nr, 2, 2) / det[:, None, None]
    nu = torch.stack([zr_s - sq[:, 0],
                      wrap(torch, zb_s - (torch.atan2(d[:, 1], d[:, 0]) - mg[:, 2]))], 1)
    ph0, ph1 = pht[:, :, 0], pht[:, :, 1]
    k0 = ph0 * Si[:, 0:1, 0] + ph1 * Si[:, 1:2, 0]  # K = P H^T S^-1, (nr, nm) x 2
    k1 = ph0 * Si[:, 0:1, 1] + ph1 * Si[:, 1:2, 1]
    mu_u = mg + (k0 * nu[:, 0:1] + k1 * nu[:, 1:2])
    mu_u[:, 2] = wrap(torch, mu_u[:, 2])
    ph0, ph1 = ph0.contiguous(), ph1.contiguous()
    U = Pg - (k0[:, :, None] * ph0[:, None, :] + k1[:, :, None] * ph1[:, None, :])
    U = torch.where(triu, U, U.transpose(1, 2))  # the upper triangle, mirrored
    if c.invariant:
        U, mu_u = invariant_correction(torch, U, mg, mu_u, triu)
    ok = None if skip is None else ~skip
    if c.gate != math.inf:
        n0_, n1_ = nu[:, 0], nu[:, 1]
        i00, i01, i11 = Si[:, 0, 0], Si[:, 0, 1], Si[:, 1, 1]
        nis = n0_ * (i00 * n0_ + i01 * n1_) + n1_ * (i01 * n0_ + i11 * n1_)
        ok = ~(nis > c.gate) if ok is None else ok & ~(nis > c.gate)
    if ok is None:
        return U, mu_u
    return torch.where(ok[:, None, None], U, Pg), torch.where(ok[:, None], mu_u, mg)


def invariant_correction(torch, U, old, mu_u, triu):
    """The right-invariant half of ``ekf_observe_upper`` (``models.ekf.invariant_mean`` and
    ``invariant_upper``) on one wavefront round: ``U`` (nr, nm, nm) is the textbook update's
    covariance (symmetric, from its upper triangle), ``old`` the means before the update and
    ``mu_u`` after the textbook one.  Every position (the pose's and each slot's) moves through
    the SE(2) exponential of the heading correction and the covariance is re-anchored,
    ``P <- A P A^T`` with ``A = I + c e_2^T``, written out entry by entry as the kernel does.
    Slots a filter has not filled are zero and stay zero.  Returns ``(P, mu)``."""
    nr, nm = old.shape
    phi = wrap(torch, mu_u[:, 2] - old[:, 2])
    cp, sp = torch.cos(phi), torch.sin(phi)
    big = phi.abs() > 1e-9
    safe = torch.where(big, phi, torch.ones_like(phi))
    v0 = torch.where(big, sp / safe, 1.0 - phi * phi / 6.0)[:, None]
    v1 = torch.where(big, -(1.0 - cp) / safe, -phi / 2.0)[:, None]
    cp, sp, ph = cp[:, None], sp[:, None], phi[:, None]
    ix = torch.tensor([0] + list(range(3, nm - 1, 2)), device=old.device)  # x of each position
    ox, oy = old[:, ix], old[:, ix + 1]
    ex = (mu_u[:, ix] - ox) + ph * oy
    ey = (mu_u[:, ix + 1] - oy) - ph * ox
    nx = cp * ox - sp * oy + v0 * ex + v1 * ey
    ny = sp * ox + cp * oy - v1 * ex + v0 * ey
    mu = mu_u.clone()
    mu[:, ix] = nx
    mu[:, ix + 1] = ny
    a = torch.zeros_like(old)  # the anchor vector c
    a[:, ix] = -(ny - oy)
    a[:, ix + 1] = nx - ox
    r2 = U[:, 2, :]  # row 2 of the textbook update
    q = U[:, 2, 2:3] * a  # p22 c, per row
    X = (U + a[:, :, None] * r2[:, None, :] + r2[:, :, None] * a[:, None, :]
         + q[:, :, None] * a[:, None, :])
    return torch.where(triu, X, X.transpose(1, 2)), mu


def initialise(torch, c, Pn, mn, zr_s, zb_s, init, ii2):
    """The initialisation half of ``ekf_observe_ws`` for one wavefront round, in place on
    ``Pn`` (nr, nm, nm) and ``mn`` (nr, nm): where ``init``, the landmark measured at
    ``(zr_s, zb_s)`` takes the state indices ``ii2`` (nr, 2) of the next free slot; filters
    without a first sighting write their rows/columns 0 and 1 back unchanged."""
    nr = len(mn)
    var_r, var_b = c.var_range, c.var_bearing
    ic = init[:, None, None]
    rows = torch.arange(nr, device=mn.device)[:, None]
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


_TRIU: dict = {}


def upper_mask(torch, n, dev):
    """(1, n, n) mask of the upper triangle, diagonal included (cached per size and device)."""
    key = (n, str(dev))
    m = _TRIU.get(key)
    if m is None:
        ar = torch.arange(n, device=dev)
        m = _TRIU[key] = (ar[:, None] <= ar[None, :])[None]
    return m
