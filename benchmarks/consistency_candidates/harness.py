"""Standalone one-leg EKF-SLAM consistency harness (numba, one core).

Reuses the project's follower pieces (spline polyline, closest point, lookahead point, P-D turn)
from slampilot 0.1.0 (commit b53bee4, see README.md here), and re-implements the filter with variants:

  predict kind  PK_EKF     plain EKF (Jacobians at the current estimate; project's ekf_predict)
                PK_UKF     sigma-point prediction of the pose block (augmented with the two
                           odometry noises), cross terms by statistical linearisation
                PK_SUB     n sub-steps of (t/n, r/n) with variance/n each (EKF each)
                PK_FEJ     EKF with FEJ propagation Jacobian (p_{k+1|k} - p_{k|k-1})
  update kind   UK_EKF     sequential EKF, P - K S K^T
                UK_IEKF    sequential iterated EKF (Gauss-Newton per measurement)
                UK_FEJ     H at the step's predicted pose and the landmark's first estimate
                UK_BIEKF   batch iterated EKF over all measurements of one step
  rot_infl      multiply the filter's rotational noise std (hack)

Shapes: dense landmark-order state, D = 3 + 2N, unseen rows/cols zero.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from slampilot.controllers import (SEARCH_AHEAD_M, SPLINE_RESOLUTION, closest_index,
                                   cumulative_length, heading_error, pd_turn, point_at_length)
from slampilot.geometry import wrap
from slampilot.splines import spline_polyline

PK_EKF, PK_UKF, PK_SUB, PK_FEJ = 0, 1, 2, 3
UK_EKF, UK_IEKF, UK_FEJ, UK_BIEKF, UK_INV = 0, 1, 2, 3, 4


# ---------------------------------------------------------------- predict ----------------------
@njit(cache=True)
def predict_lin(mu, P, D, mt, mr, st, sr, g02, g12):
    """Linearised predict with given theta-column entries of G (move, then turn)."""
    th = mu[2]
    c = np.cos(th)
    s = np.sin(th)
    mu[0] += mt * c
    mu[1] += mt * s
    mu[2] = wrap(th + mr)
    for k in range(D):
        P[0, k] += g02 * P[2, k]
        P[1, k] += g12 * P[2, k]
    for k in range(D):
        P[k, 0] += g02 * P[k, 2]
        P[k, 1] += g12 * P[k, 2]
    vt = st * st
    P[0, 0] += c * c * vt
    P[0, 1] += c * s * vt
    P[1, 0] = P[0, 1]
    P[1, 1] += s * s * vt
    P[2, 2] += sr * sr


@njit(cache=True)
def predict_ekf(mu, P, D, mt, mr, st, sr):
    th = mu[2]
    predict_lin(mu, P, D, mt, mr, st, sr, -mt * np.sin(th), mt * np.cos(th))


@njit(cache=True)
def chol3(A):
    L = np.zeros((3, 3))
    for i in range(3):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(max(s, 1e-300))
            else:
                L[i, j] = s / L[j, j]
    return L


@njit(cache=True)
def predict_ukf(mu, P, D, mt, mr, st, sr, kappa):
    """Sigma points over a = (x, y, th, e_t, e_r) ~ N((mu_p, 0, 0), diag(Ppp, 1, 1)).

    f(a) = (x + (mt + st e_t) cos th, y + (mt + st e_t) sin th, th + mr + sr e_r).
    Pose block <- sample covariance; cross P[0:3, 3:] <- A P[0:3, 3:] with
    A = Cov(f, x_p) Ppp^-1 (statistical linearisation).
    """
    na = 5
    lam = np.sqrt(na + kappa)
    w0 = kappa / (na + kappa)
    wi = 0.5 / (na + kappa)
    L = chol3(P[0:3, 0:3])
    npnt = 2 * na + 1
    X = np.zeros((npnt, 3))   # input pose deviations
    Y = np.zeros((npnt, 3))   # outputs (theta unwrapped around mu[2] + mr)
    th0 = mu[2]
    for q in range(npnt):
        dx = np.zeros(3)
        et = 0.0
        er = 0.0
        if q > 0:
            col = (q - 1) % na
            sg = 1.0 if q <= na else -1.0
            if col < 3:
                for r in range(3):
                    dx[r] = sg * lam * L[r, col]
            elif col == 3:
                et = sg * lam
            else:
                er = sg * lam
        th = th0 + dx[2]
        t = mt + st * et
        X[q, 0] = dx[0]
        X[q, 1] = dx[1]
        X[q, 2] = dx[2]
        Y[q, 0] = mu[0] + dx[0] + t * np.cos(th)
        Y[q, 1] = mu[1] + dx[1] + t * np.sin(th)
        Y[q, 2] = th + mr + sr * er
    ym = np.zeros(3)
    for q in range(npnt):
        w = w0 if q == 0 else wi
        for r in range(3):
            ym[r] += w * Y[q, r]
    Pyy = np.zeros((3, 3))
    Pyx = np.zeros((3, 3))
    for q in range(npnt):
        w = w0 if q == 0 else wi
        for r in range(3):
            for c in range(3):
                Pyy[r, c] += w * (Y[q, r] - ym[r]) * (Y[q, c] - ym[c])
                Pyx[r, c] += w * (Y[q, r] - ym[r]) * X[q, c]
    A = Pyx @ np.linalg.inv(P[0:3, 0:3])
    # cross terms
    tmp = np.zeros(3)
    for k in range(3, D):
        for r in range(3):
            tmp[r] = A[r, 0] * P[0, k] + A[r, 1] * P[1, k] + A[r, 2] * P[2, k]
        for r in range(3):
            P[r, k] = tmp[r]
            P[k, r] = tmp[r]
    for r in range(3):
        for c in range(3):
            P[r, c] = 0.5 * (Pyy[r, c] + Pyy[c, r])
    mu[0] = ym[0]
    mu[1] = ym[1]
    mu[2] = wrap(ym[2])


# ---------------------------------------------------------------- update -----------------------
@njit(cache=True)
def init_landmark(mu, P, D, i, r, b, var_r, var_b):
    a = mu[2] + b
    ca = np.cos(a)
    sa = np.sin(a)
    mu[i] = mu[0] + r * ca
    mu[i + 1] = mu[1] + r * sa
    g0 = -r * sa
    g1 = r * ca
    for k in range(D):
        if k == i or k == i + 1:
            continue
        v0 = P[0, k] + g0 * P[2, k]
        v1 = P[1, k] + g1 * P[2, k]
        P[i, k] = v0
        P[i + 1, k] = v1
        P[k, i] = v0
        P[k, i + 1] = v1
    p00 = P[i, 0] + g0 * P[i, 2]
    p01 = P[i, 1] + g1 * P[i, 2]
    p11 = P[i + 1, 1] + g1 * P[i + 1, 2]
    rr = r * r * var_b
    p00 += ca * ca * var_r + sa * sa * rr
    p01 += ca * sa * var_r - sa * ca * rr
    p11 += sa * sa * var_r + ca * ca * rr
    P[i, i] = p00
    P[i, i + 1] = p01
    P[i + 1, i] = p01
    P[i + 1, i + 1] = p11


@njit(cache=True)
def _pht(P, D, i, h00, h01, h10, h11, pht):
    for k in range(D):
        pk0 = P[k, 0]
        pk1 = P[k, 1]
        pki = P[k, i]
        pki1 = P[k, i + 1]
        pht[k, 0] = h00 * (pk0 - pki) + h01 * (pk1 - pki1)
        pht[k, 1] = h10 * (pk0 - pki) + h11 * (pk1 - pki1) - P[k, 2]


@njit(cache=True)
def update_one(mu, P, D, i, r, b, var_r, var_b, lx, ly, px, py, pht, iekf, maxit):
    """One range-bearing update of the landmark at state index i.

    Jacobian at landmark (lx, ly), pose position (px, py) unless iekf (then iterated at the
    current iterate).  Innovation at the current estimate (EKF/FEJ).
    """
    if not iekf:
        dx = lx - px
        dy = ly - py
        q = dx * dx + dy * dy
        sq = np.sqrt(q)
        h00 = -dx / sq
        h01 = -dy / sq
        h10 = dy / q
        h11 = -dx / q
        _pht(P, D, i, h00, h01, h10, h11, pht)
        s00 = h00 * (pht[0, 0] - pht[i, 0]) + h01 * (pht[1, 0] - pht[i + 1, 0]) + var_r
        s01 = h00 * (pht[0, 1] - pht[i, 1]) + h01 * (pht[1, 1] - pht[i + 1, 1])
        s11 = h10 * (pht[0, 1] - pht[i, 1]) + h11 * (pht[1, 1] - pht[i + 1, 1]) - pht[2, 1] + var_b
        det = s00 * s11 - s01 * s01
        i00 = s11 / det
        i01 = -s01 / det
        i11 = s00 / det
        ex = mu[i] - mu[0]
        ey = mu[i + 1] - mu[1]
        nu0 = r - np.sqrt(ex * ex + ey * ey)
        nu1 = wrap(b - (np.arctan2(ey, ex) - mu[2]))
        for k in range(D):
            k0 = pht[k, 0] * i00 + pht[k, 1] * i01
            k1 = pht[k, 0] * i01 + pht[k, 1] * i11
            mu[k] += k0 * nu0 + k1 * nu1
        for k in range(D):
            k0 = pht[k, 0] * i00 + pht[k, 1] * i01
            k1 = pht[k, 0] * i01 + pht[k, 1] * i11
            for m in range(k, D):
                v = P[k, m] - (k0 * pht[m, 0] + k1 * pht[m, 1])
                P[k, m] = v
                P[m, k] = v
        mu[2] = wrap(mu[2])
        return
    # iterated: x_{j+1} = xh + K_j (z - h(x_j) - H_j (xh - x_j))
    xh = mu.copy()
    x = mu.copy()
    i00 = i01 = i11 = 0.0
    for it in range(maxit):
        dx = x[i] - x[0]
        dy = x[i + 1] - x[1]
        q = dx * dx + dy * dy
        sq = np.sqrt(q)
        h00 = -dx / sq
        h01 = -dy / sq
        h10 = dy / q
        h11 = -dx / q
        _pht(P, D, i, h00, h01, h10, h11, pht)
        s00 = h00 * (pht[0, 0] - pht[i, 0]) + h01 * (pht[1, 0] - pht[i + 1, 0]) + var_r
        s01 = h00 * (pht[0, 1] - pht[i, 1]) + h01 * (pht[1, 1] - pht[i + 1, 1])
        s11 = h10 * (pht[0, 1] - pht[i, 1]) + h11 * (pht[1, 1] - pht[i + 1, 1]) - pht[2, 1] + var_b
        det = s00 * s11 - s01 * s01
        i00 = s11 / det
        i01 = -s01 / det
        i11 = s00 / det
        # H (xh - x): columns 0,1,2,i,i+1
        d0 = xh[0] - x[0]
        d1 = xh[1] - x[1]
        d2 = wrap(xh[2] - x[2])
        di = xh[i] - x[i]
        di1 = xh[i + 1] - x[i + 1]
        hd0 = h00 * (d0 - di) + h01 * (d1 - di1)
        hd1 = h10 * (d0 - di) + h11 * (d1 - di1) - d2
        nu0 = r - sq - hd0
        nu1 = wrap(b - (np.arctan2(dy, dx) - x[2])) - hd1
        step = 0.0
        for k in range(D):
            k0 = pht[k, 0] * i00 + pht[k, 1] * i01
            k1 = pht[k, 0] * i01 + pht[k, 1] * i11
            v = xh[k] + k0 * nu0 + k1 * nu1
            if k == 2:
                step += wrap(v - x[k]) ** 2
            else:
                step += (v - x[k]) ** 2
            x[k] = v
        x[2] = wrap(x[2])
        if step < 1e-18:
            break
    for k in range(D):
        mu[k] = x[k]
    for k in range(D):
        k0 = pht[k, 0] * i00 + pht[k, 1] * i01
        k1 = pht[k, 0] * i01 + pht[k, 1] * i11
        for m in range(k, D):
            v = P[k, m] - (k0 * pht[m, 0] + k1 * pht[m, 1])
            P[k, m] = v
            P[m, k] = v


@njit(cache=True)
def batch_iekf(mu, P, D, idx, zr, zb, nz, var_r, var_b, maxit):
    """Iterated EKF over all nz re-observations of one step jointly (dense)."""
    m = 2 * nz
    xh = mu.copy()
    x = mu.copy()
    H = np.zeros((m, D))
    K = np.zeros((D, m))
    for it in range(maxit):
        res = np.zeros(m)
        H[:, :] = 0.0
        for a in range(nz):
            i = idx[a]
            dx = x[i] - x[0]
            dy = x[i + 1] - x[1]
            q = dx * dx + dy * dy
            sq = np.sqrt(q)
            H[2 * a, 0] = -dx / sq
            H[2 * a, 1] = -dy / sq
            H[2 * a, i] = dx / sq
            H[2 * a, i + 1] = dy / sq
            H[2 * a + 1, 0] = dy / q
            H[2 * a + 1, 1] = -dx / q
            H[2 * a + 1, 2] = -1.0
            H[2 * a + 1, i] = -dy / q
            H[2 * a + 1, i + 1] = dx / q
            res[2 * a] = zr[a] - sq
            res[2 * a + 1] = wrap(zb[a] - (np.arctan2(dy, dx) - x[2]))
        d = xh - x
        d[2] = wrap(d[2])
        res -= H @ d
        PHt = P @ H.T
        S = H @ PHt
        for a in range(nz):
            S[2 * a, 2 * a] += var_r
            S[2 * a + 1, 2 * a + 1] += var_b
        K = PHt @ np.linalg.inv(S)
        xn = xh + K @ res
        dd = xn - x
        dd[2] = wrap(dd[2])
        x = xn
        x[2] = wrap(x[2])
        if np.sum(dd * dd) < 1e-18:
            break
    mu[:] = x
    # P - K H P (symmetrised)
    Pn = P - K @ (H @ P)
    P[:, :] = 0.5 * (Pn + Pn.T)



@njit(cache=True)
def update_inv(mu, P, D, seen, i, r, b, var_r, var_b, pht, old):
    """Right-invariant EKF update with Euclidean-stored P (see README of the report).

    1. standard EKF gain/covariance at the current estimate: Delta = K nu, P+ = P - K S K^T
    2. mean by the SE_{K+1}(2) exponential: phi = Delta_th,
         x+ = Rot(phi) x + V(phi) (Delta_x - phi J x),  p+ = Rot(phi) p + V(phi)(Delta_p - phi J p)
    3. re-anchor: P <- A P A^T, A = I + c e_th^T, c = (J(x+ - x-), 0, J(p+ - p-) ...)
    """
    for k in range(D):
        old[k] = mu[k]
    update_one(mu, P, D, i, r, b, var_r, var_b, mu[i], mu[i + 1], mu[0], mu[1], pht, False, 1)
    phi = wrap(mu[2] - old[2])
    c = np.cos(phi)
    s = np.sin(phi)
    if abs(phi) > 1e-9:
        v00 = s / phi
        v01 = -(1.0 - c) / phi
    else:
        v00 = 1.0 - phi * phi / 6.0
        v01 = -phi / 2.0
    # positions: pose (0,1) and seen landmarks
    N = seen.shape[0]
    for q in range(-1, N):
        if q >= 0 and not seen[q]:
            continue
        a = 0 if q < 0 else 3 + 2 * q
        ox = old[a]
        oy = old[a + 1]
        dx = mu[a] - ox       # Euclidean increment
        dy = mu[a + 1] - oy
        ex = dx + phi * oy    # xi = Delta - phi J o,  J o = (-oy, ox)
        ey = dy - phi * ox
        mu[a] = c * ox - s * oy + v00 * ex + v01 * ey
        mu[a + 1] = s * ox + c * oy - v01 * ex + v00 * ey
    # re-anchor covariance
    cv = old   # reuse: c vector
    for q in range(-1, N):
        if q >= 0 and not seen[q]:
            continue
        a = 0 if q < 0 else 3 + 2 * q
        ddx = mu[a] - old[a]
        ddy = mu[a + 1] - old[a + 1]
        cv[a] = -ddy
        cv[a + 1] = ddx
    cv[2] = 0.0
    for q in range(N):
        if not seen[q]:
            cv[3 + 2 * q] = 0.0
            cv[4 + 2 * q] = 0.0
    p2 = P[2, :].copy()
    p22 = P[2, 2]
    for k in range(D):
        for m in range(k, D):
            v = P[k, m] + cv[k] * p2[m] + p2[k] * cv[m] + p22 * cv[k] * cv[m]
            P[k, m] = v
            P[m, k] = v

# ---------------------------------------------------------------- one leg ----------------------
@njit(cache=True)
def run_leg(tpose, mu, P, seen, first, landmarks, wx, wy, action, action_params, em, ez, prm,
            coef, pk, uk, nsub, kappa, rot_infl, maxit, presense):
    """prm: dtrans, max_turn, look, kp, kd, arrive, sfactor, smargin, turntol, max_range,
    half_fov, rstd, bstd.  coef: a_t, a_r, a_tr, a_rt (no bias).  Returns steps, failed."""
    N = landmarks.shape[0]
    D = 3 + 2 * N
    M = em.shape[0]
    dtrans = prm[0]
    max_turn = prm[1]
    look = prm[2]
    kp = prm[3]
    kd = prm[4]
    r_arrive2 = prm[5] * prm[5]
    max_range = prm[9]
    half_fov = prm[10]
    rstd = prm[11]
    bstd = prm[12]
    var_r = rstd * rstd
    var_b = bstd * bstd
    pht = np.empty((D, 2))
    pts = np.empty((SPLINE_RESOLUTION, 2))
    cum = np.empty(SPLINE_RESOLUTION)
    ex = mu[0]
    ey = mu[1]
    eth = mu[2]
    if action >= 0:
        total = spline_polyline(ex, ey, eth, wx, wy, action_params[action, 0],
                                action_params[action, 1], action_params[action, 2], pts)
        cumulative_length(pts, cum)
    else:
        total = np.sqrt((wx - ex) ** 2 + (wy - ey) ** 2)
    cap = int(prm[6] * total / dtrans) + int(prm[7])
    idx = 0
    turning = action < 0
    e_prev = 0.0
    firstc = True
    steps = 0
    arrived = (ex - wx) ** 2 + (ey - wy) ** 2 <= r_arrive2
    tx, ty, tth = tpose[0], tpose[1], tpose[2]
    ppx, ppy = mu[0], mu[1]          # FEJ: p_{k|k-1} of the previous step (prior at k=0)
    zidx = np.empty(N, dtype=np.int64)
    zr = np.empty(N)
    zb = np.empty(N)
    old = np.empty(D)
    if presense:  # observe from the start pose before the first command (row M-1 of ez)
        for j in range(N):
            dx = landmarks[j, 0] - tx
            dy = landmarks[j, 1] - ty
            rng = np.sqrt(dx * dx + dy * dy)
            if rng > max_range:
                continue
            brg = wrap(np.arctan2(dy, dx) - tth)
            if abs(brg) > half_fov:
                continue
            i = 3 + 2 * j
            init_landmark(mu, P, D, i, rng + rstd * ez[M - 1, j, 0], wrap(brg + bstd * ez[M - 1, j, 1]), var_r, var_b)
            seen[j] = True
            first[j, 0] = mu[i]
            first[j, 1] = mu[i + 1]
    while not arrived and steps < cap:
        ex = mu[0]
        ey = mu[1]
        eth = mu[2]
        if action >= 0:
            idx = closest_index(pts, cum, idx, ex, ey, look + SEARCH_AHEAD_M)
            gx, gy = point_at_length(pts, cum, idx, cum[idx] + look)
            e = heading_error(ex, ey, eth, gx, gy)
            if firstc:
                e_prev = e
            u_rot = pd_turn(e, e_prev, kp, kd, max_turn)
            u_trans = dtrans
        else:
            e = heading_error(ex, ey, eth, wx, wy)
            if turning and abs(e) <= prm[8]:
                turning = False
                firstc = True
            if turning:
                u_rot = min(max(e, -max_turn), max_turn)
                u_trans = 0.0
            else:
                if firstc:
                    e_prev = e
                u_rot = pd_turn(e, e_prev, kp, kd, max_turn)
                u_trans = dtrans
        firstc = False
        e_prev = e
        k = steps % M
        at_, ar_ = abs(u_trans), abs(u_rot)
        st = coef[0] * at_ + coef[2] * ar_
        sr = coef[1] * ar_ + coef[3] * at_
        ta = u_trans + st * em[k, 0]
        tr = u_rot + sr * em[k, 1]
        tx += ta * np.cos(tth)
        ty += ta * np.sin(tth)
        tth = wrap(tth + tr)
        # ---- filter predict
        srf = sr * rot_infl
        if pk == PK_EKF:
            predict_ekf(mu, P, D, u_trans, u_rot, st, srf)
        elif pk == PK_UKF:
            if u_trans == 0.0:   # a point turn is exactly linear
                predict_ekf(mu, P, D, u_trans, u_rot, st, srf)
            else:
                predict_ukf(mu, P, D, u_trans, u_rot, st, srf, kappa)
        elif pk == PK_SUB:
            sn = np.sqrt(float(nsub))
            for q in range(nsub):
                predict_ekf(mu, P, D, u_trans / nsub, u_rot / nsub, st / sn, srf / sn)
        else:  # FEJ propagation Jacobian: theta column from p_{k+1|k} - p_{k|k-1}
            nx = mu[0] + u_trans * np.cos(mu[2])
            ny = mu[1] + u_trans * np.sin(mu[2])
            predict_lin(mu, P, D, u_trans, u_rot, st, srf, -(ny - ppy), nx - ppx)
        ppx, ppy = mu[0], mu[1]    # predicted pose of this step
        # ---- sense
        nz = 0
        for j in range(N):
            dx = landmarks[j, 0] - tx
            dy = landmarks[j, 1] - ty
            rng = np.sqrt(dx * dx + dy * dy)
            if rng > max_range:
                continue
            brg = wrap(np.arctan2(dy, dx) - tth)
            if abs(brg) > half_fov:
                continue
            r = rng + rstd * ez[k, j, 0]
            b = wrap(brg + bstd * ez[k, j, 1])
            i = 3 + 2 * j
            if not seen[j]:
                init_landmark(mu, P, D, i, r, b, var_r, var_b)
                seen[j] = True
                first[j, 0] = mu[i]
                first[j, 1] = mu[i + 1]
                continue
            if uk == UK_BIEKF:
                zidx[nz] = i
                zr[nz] = r
                zb[nz] = b
                nz += 1
            elif uk == UK_FEJ:
                update_one(mu, P, D, i, r, b, var_r, var_b, first[j, 0], first[j, 1], ppx, ppy,
                           pht, False, 1)
            elif uk == UK_INV:
                update_inv(mu, P, D, seen, i, r, b, var_r, var_b, pht, old)
            elif uk == UK_IEKF:
                update_one(mu, P, D, i, r, b, var_r, var_b, 0.0, 0.0, 0.0, 0.0, pht, True, maxit)
            else:
                update_one(mu, P, D, i, r, b, var_r, var_b, mu[i], mu[i + 1], mu[0], mu[1], pht,
                           False, 1)
        if uk == UK_BIEKF and nz > 0:
            batch_iekf(mu, P, D, zidx, zr, zb, nz, var_r, var_b, maxit)
        steps += 1
        arrived = (mu[0] - wx) ** 2 + (mu[1] - wy) ** 2 <= r_arrive2
    tpose[0] = tx
    tpose[1] = ty
    tpose[2] = tth
    return steps, not arrived


@njit(cache=True)
def nees_of(tpose, mu, P, seen, landmarks):
    e = np.empty(3)
    e[0] = tpose[0] - mu[0]
    e[1] = tpose[1] - mu[1]
    e[2] = wrap(tpose[2] - mu[2])
    pn = e @ np.linalg.solve(P[0:3, 0:3], e)
    ns = 0
    for j in range(seen.shape[0]):
        if seen[j]:
            ns += 1
    if ns == 0:
        return pn, np.nan
    idx = np.empty(2 * ns, dtype=np.int64)
    d = np.empty(2 * ns)
    q = 0
    for j in range(seen.shape[0]):
        if seen[j]:
            idx[2 * q] = 3 + 2 * j
            idx[2 * q + 1] = 4 + 2 * j
            d[2 * q] = landmarks[j, 0] - mu[3 + 2 * j]
            d[2 * q + 1] = landmarks[j, 1] - mu[4 + 2 * j]
            q += 1
    C = np.empty((2 * ns, 2 * ns))
    for a in range(2 * ns):
        for b in range(2 * ns):
            C[a, b] = P[idx[a], idx[b]]
    mn = d @ np.linalg.solve(C, d) / (2 * ns)
    return pn, mn


@njit(cache=True)
def run_batch(tstart, est, P0, landmarks, wps, action, action_params, em, ez, prm, coef, pk, uk,
              nsub, kappa, rot_infl, maxit, presense, out):
    """out[s] = (pose NEES, map NEES per dof, failed, steps, n_seen, pos err^2, head err^2,
    trace Ppp)."""
    S = tstart.shape[0]
    N = landmarks.shape[1]
    D = 3 + 2 * N
    for s in range(S):
        mu = np.zeros(D)
        P = np.zeros((D, D))
        mu[0:3] = est[s]
        P[0:3, 0:3] = P0
        seen = np.zeros(N, dtype=np.bool_)
        first = np.zeros((N, 2))
        tp = tstart[s].copy()
        steps, failed = run_leg(tp, mu, P, seen, first, landmarks[s], wps[s, 0], wps[s, 1],
                                action, action_params, em[s], ez[s], prm, coef, pk, uk, nsub,
                                kappa, rot_infl, maxit, presense)
        pn, mn = nees_of(tp, mu, P, seen, landmarks[s])
        out[s, 0] = pn
        out[s, 1] = mn
        out[s, 2] = failed
        out[s, 3] = steps
        out[s, 4] = seen.sum()
        out[s, 5] = (tp[0] - mu[0]) ** 2 + (tp[1] - mu[1]) ** 2
        out[s, 6] = wrap(tp[2] - mu[2]) ** 2
        out[s, 7] = P[0, 0] + P[1, 1] + P[2, 2]
