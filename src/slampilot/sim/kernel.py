"""The compiled leg kernel: many legs advanced in parallel, one time step at a time.

A leg drives from the robot's estimated pose to its waypoint.  Every time step runs the same
stages, each a small compiled function below:

0. once, for a filter that has not sensed yet, :func:`sense_and_update` from the start pose;
1. :func:`control` -- one odometry command from the estimate (P-D spline follower, or the hand
   controller's turn-then-drive);
2. :func:`true_motion` -- the world executes it with noise (the truth the filter never sees);
3. :func:`~slampilot.models.ekf.ekf_predict_upper` -- the filter's prediction;
4. :func:`sense_and_update` -- every landmark in range and field of view is measured and fused;
5. :func:`record_step` -- optionally, the true and estimated pose and the pose covariance.

Between 2 and 3, a true position inside an obstacle is a collision (the leg ends); after 4,
when corridors are checked, the estimate's distance from the leg's corridor line is tracked
(paper sec. IV-D).

:func:`run_legs_kernel` runs ``numba.prange`` over the legs of a batch; :func:`run_one_leg` is
one leg.  The stage functions (and the filter's kernels they call) are inlined into
:func:`run_one_leg` by numba (``inline="always"``): as separate compiled functions, their calls
(each passing a dozen array structures and the parameter tuple) cost the engine 5 to 6 % of
its speed against 0.1.0's single-function kernel, with the same results bit for bit.
:func:`run_one_leg` is compiled without numba's reference counting (``_nrt=False``; its scratch
arrays come from :func:`run_legs_kernel`): with it, the array arguments of every inlined stage
were counted up and down atomically at each step and each measurement, 8 to 9 % of the
engine's time (``docs/benchmarks.md``).  Arrays travel in the named tuples of
:mod:`slampilot.sim.arrays`; the parameters in a
:class:`~slampilot.sim.params.KernelParams`.  Noise is read from pre-drawn standard-normal
tables, modulo their length, or, when the legs carry noise keys (``noise.streams =
"counter"``), computed from the leg's key at each step and each measurement
(:mod:`slampilot.sim.counter_noise`; see :class:`~slampilot.sim.scenarios.Scenarios`).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .._jitcache import njit
from ..models.ekf import WORK_ROWS, ekf_observe_upper, ekf_predict_upper, mirror_upper
from ..models.follower import (SEARCH_AHEAD_M, SPLINE_RESOLUTION, closest_index,
                               cumulative_length, heading_error, pd_turn, point_at_length,
                               step_cap)
from ..models.geometry import wrap
from ..models.motion import motion_mean_std
from ..models.obstacles import gap_blocked_nb, inside_any_nb, segment_distance_nb
from ..models.splines import spline_polyline
from .counter_noise import LOOK_STEP, normal_pair


@njit(cache=True, inline="always")
def plan(ex, ey, eth, wx, wy, action, action_params, pts, cum):
    """The planned path of a leg: the spline polyline into ``pts``/``cum`` for an action, the
    straight line for the hand controller (action < 0); returns its length."""
    if action >= 0:
        total = spline_polyline(ex, ey, eth, wx, wy, action_params[action, 0],
                                action_params[action, 1], action_params[action, 2], pts)
        cumulative_length(pts, cum)
        return total
    return np.sqrt((wx - ex) ** 2 + (wy - ey) ** 2)


@njit(cache=True, inline="always")
def control(action, ex, ey, eth, wx, wy, pts, cum, idx, turning, first, e_prev, prm):
    """One odometry command from the estimate ``(ex, ey, eth)``.

    Returns ``(u_trans, u_rot, idx, turning, e)``: the command, the follower's progress index
    along the polyline, whether the hand controller is still turning in place, and the heading
    error (the next step's ``e_prev``).  ``first`` marks a step with no previous error (the
    derivative term is then zero).
    """
    if action >= 0:
        idx = closest_index(pts, cum, idx, ex, ey, prm.look + SEARCH_AHEAD_M)
        gx, gy = point_at_length(pts, cum, idx, cum[idx] + prm.look)
        e = heading_error(ex, ey, eth, gx, gy)
        if first:
            e_prev = e
        return prm.dtrans, pd_turn(e, e_prev, prm.kp, prm.kd, prm.max_turn), idx, turning, e
    e = heading_error(ex, ey, eth, wx, wy)
    if turning and abs(e) <= prm.turn_tol:
        turning = False
        first = True
    if turning:
        return 0.0, min(max(e, -prm.max_turn), prm.max_turn), idx, turning, e
    if first:
        e_prev = e
    return prm.dtrans, pd_turn(e, e_prev, prm.kp, prm.kd, prm.max_turn), idx, turning, e


@njit(cache=True, inline="always")
def true_motion(tx, ty, tth, u_trans, u_rot, coef, eps_t, eps_r):
    """The executed motion (move, then turn) with standard-normal draws ``eps_t``, ``eps_r``;
    returns the new true pose and the distance actually driven."""
    mt, mr, st, sr = motion_mean_std(u_trans, u_rot, coef)
    at = mt + st * eps_t
    ar = mr + sr * eps_r
    tx += at * np.cos(tth)
    ty += at * np.sin(tth)
    tth = wrap(tth + ar)
    return tx, ty, tth, abs(at)


@njit(cache=True, inline="always")
def sense_and_update(tx, ty, tth, landmarks, ez, k, mu, P, slot_of, lm_of_slot, n_seen, prm,
                     work, discs, counter, key, leg):
    """Measure every landmark within range (``prm.min_range`` to ``prm.max_range``) and field of
    view of the true pose (and, with
    ``prm.occlude``, in line of sight past the obstacles ``discs`` (K, 3)) and fuse each
    measurement into one leg's filter (``mu`` (D,), ``P`` (D, D), ``slot_of`` and
    ``lm_of_slot`` (N,), ``n_seen`` (1,)) in landmark order.  This step's draws are
    ``ez[k]`` (N, 2), or with ``counter`` the normals of (``leg``, step ``k``, landmark ``j``)
    of ``key``'s stream, computed only for the landmarks measured.  Works on the upper triangle
    of ``P`` (see :func:`run_one_leg`)."""
    max_range = prm.max_range
    # Slightly above max_range^2, so that rounding never drops a landmark the sqrt test keeps.
    max_range2 = max_range * max_range * (1.0 + 1e-12)
    for j in range(landmarks.shape[0]):
        dx = landmarks[j, 0] - tx
        dy = landmarks[j, 1] - ty
        q = dx * dx + dy * dy
        if q > max_range2:  # most landmarks are out of range: skip their sqrt
            continue
        rng = np.sqrt(q)
        if rng > max_range or rng < prm.min_range:
            continue
        brg = wrap(np.arctan2(dy, dx) - tth)
        if abs(brg) > prm.half_fov:
            continue
        if prm.occlude > 0.0 and gap_blocked_nb(discs, tx, ty, landmarks[j, 0],
                                                landmarks[j, 1]):
            continue
        if counter:
            e_r, e_b = normal_pair(key, leg, k, j + 1)
        else:
            e_r = ez[k, j, 0]
            e_b = ez[k, j, 1]
        zr = rng + prm.range_std * e_r
        zb = wrap(brg + prm.bearing_std * e_b)
        ekf_observe_upper(mu, P, slot_of, lm_of_slot, n_seen, j, zr, zb, prm.var_range,
                          prm.var_bearing, prm.gate, work, prm.invariant > 0.0)


@njit(cache=True, inline="always")
def record_step(rec, b, step, tx, ty, tth, mu, P):
    """Store step ``step`` of leg ``b``: true pose, estimated pose (from the leg's ``mu``
    (D,)), pose covariance (read from the upper triangle of the leg's ``P`` (D, D))."""
    rec.true_path[b, step, 0] = tx
    rec.true_path[b, step, 1] = ty
    rec.true_path[b, step, 2] = tth
    for q in range(3):
        rec.est_path[b, step, q] = mu[q]
        for r_ in range(3):
            rec.pose_covs[b, step, q, r_] = P[min(q, r_), max(q, r_)]


@njit(cache=True, _nrt=False)
def run_one_leg(b, st, landmarks, wx, wy, action, action_params, em, ez, prm, coef_true,
                coef_filt, rec, record, discs, work, pts, cum, counter, key, leg, stop_after):
    """Drive leg ``b`` of the batch ``st`` to its waypoint ``(wx, wy)``.

    ``landmarks`` (N, 2) is the leg's world and ``discs`` (K, 3) its obstacles, ``em`` (M, 2)
    and ``ez`` (M, N, 2) its noise tables; with ``counter`` the noise is instead leg ``leg``'s
    of the stream keyed ``key`` (uint64), and the tables are not read.  ``work``
    (WORK_ROWS, D), ``pts`` (SPLINE_RESOLUTION, 2) and ``cum`` (SPLINE_RESOLUTION,) are
    scratch space (this function allocates nothing: it is compiled without reference
    counting).  ``stop_after >= 0`` ends the leg after that many steps if it has not ended
    before (it then fails unless it arrived); -1: no such limit.  Returns ``(steps, failed,
    distance travelled, left the corridor, collided, largest distance from the corridor's
    centre line)``.

    A true step that would end inside an obstacle is a collision: the robot stays where it
    was (the filter, which only knows the commands, still predicts the motion), the step's
    measurements are fused, and the leg ends as failed.  The corridor (the segment from the
    start estimate to the waypoint) is checked at every step only when
    ``prm.corridor_half > 0``; the distance is the estimated position's: the corridor is a line
    in the robot's map, and what a controller can keep to (its localisation error, which
    grows over an exploration, is not its choice and is judged apart, by collisions of the
    true path).

    During the leg the filter's covariance lives in the upper triangle of ``P[b]`` only (the
    ``*_upper`` kernels of :mod:`slampilot.models.ekf`, whose inner loops then run along
    contiguous rows); the lower triangle is mirrored from it once at the end of the leg, so
    ``P[b]`` is the full symmetric matrix between legs, the same bit for bit as with updates
    that mirror every entry.
    """
    # The leg's own rows, taken once.
    mu = st.mu[b]
    P = st.P[b]
    slot_of = st.slot_of[b]
    lm_of_slot = st.lm_of_slot[b]
    n_seen = st.n_seen[b:b + 1]
    M = em.shape[0]
    r_arrive2 = prm.arrival_radius * prm.arrival_radius
    tx = st.true_pose[b, 0]
    ty = st.true_pose[b, 1]
    tth = st.true_pose[b, 2]
    if prm.sense_at_start > 0.0 and not st.sensed[b]:
        # A fresh robot looks around before it moves.  The last row of the leg's measurement
        # table is never reached by a step (the cap is below M), so it is this look's noise;
        # counter noise has a step index of its own for it.
        sense_and_update(tx, ty, tth, landmarks, ez, LOOK_STEP if counter else M - 1, mu, P,
                         slot_of, lm_of_slot, n_seen, prm, work, discs, counter, key, leg)
    st.sensed[b] = True

    ex = mu[0]
    ey = mu[1]
    total = plan(ex, ey, mu[2], wx, wy, action, action_params, pts, cum)
    cap = step_cap(total, prm.dtrans, prm.step_factor, prm.step_margin)
    if 0 <= stop_after < cap:  # a leg cut short (stop_after < 0: none)
        cap = stop_after

    idx = np.int64(0)  # a literal 0 would type closest_index once more, as Literal[int](0)
    turning = action < 0
    e_prev = 0.0
    first = True
    steps = 0
    dist = 0.0
    arrived = (ex - wx) ** 2 + (ey - wy) ** 2 <= r_arrive2
    sx = ex
    sy = ey
    check_corridor = prm.corridor_half > 0.0
    n_discs = discs.shape[0]
    collided = False
    deviation = 0.0
    if record:
        record_step(rec, b, 0, tx, ty, tth, mu, P)
    while not arrived and steps < cap and not collided:
        u_trans, u_rot, idx, turning, e_prev = control(
            action, mu[0], mu[1], mu[2], wx, wy, pts, cum, idx, turning, first, e_prev, prm)
        first = False
        px, py, pth = tx, ty, tth
        if counter:
            # Periodic past 2**20 - 1 steps, as tables are past their length.
            k = steps if steps < LOOK_STEP else steps % LOOK_STEP
            e_t, e_r = normal_pair(key, leg, k, 0)
        else:
            k = steps % M  # tables are periodic past their length
            e_t = em[k, 0]
            e_r = em[k, 1]
        tx, ty, tth, d = true_motion(tx, ty, tth, u_trans, u_rot, coef_true, e_t, e_r)
        if n_discs > 0 and inside_any_nb(discs, tx, ty):
            tx, ty, tth, d = px, py, pth, 0.0
            collided = True
        dist += d
        ekf_predict_upper(mu, P, 3 + 2 * n_seen[0], u_trans, u_rot, coef_filt,
                          prm.filter_scale)
        sense_and_update(tx, ty, tth, landmarks, ez, k, mu, P, slot_of, lm_of_slot, n_seen,
                         prm, work, discs, counter, key, leg)
        steps += 1
        ex = mu[0]
        ey = mu[1]
        if check_corridor:
            deviation = max(deviation, segment_distance_nb(ex, ey, sx, sy, wx, wy))
        arrived = (ex - wx) ** 2 + (ey - wy) ** 2 <= r_arrive2
        if record and steps < rec.true_path.shape[1]:
            record_step(rec, b, steps, tx, ty, tth, mu, P)
    mirror_upper(P, 3 + 2 * n_seen[0])
    st.true_pose[b, 0] = tx
    st.true_pose[b, 1] = ty
    st.true_pose[b, 2] = tth
    return (steps, collided or not arrived, dist, deviation > prm.corridor_half and check_corridor,
            collided, deviation)


@njit(parallel=True, cache=True)
def run_legs_kernel(st, legs, action_params, prm, coef_true, coef_filt, out, rec, record,
                    events):
    """Advance every leg of a batch, in parallel.

    Parameters
    ----------
    st : FilterArrays
        The batch state (``B`` legs), updated in place.
    legs : LegArrays
        Worlds, waypoints, actions and noise streams of the legs.
    action_params : (A, 3)
    prm : KernelParams
    coef_true, coef_filt : (6,)
        Odometry coefficients of the world and of the filter.
    out : LegResultArrays
        Steps, failure flags and distances, (B,) each, written.
    rec : Recording
        Per-step recordings (``B x (M + 1)``), written when ``record``.
    events : LegEvents
        The worlds' obstacles (read; ``(S, 0, 3)`` for none) and the corridor exits,
        collisions and corridor deviations of the legs, (B,) each, written.
    """
    # Arrays taken out of their tuples before the parallel loop: numba's parfor pass loses
    # writes made through a tuple attribute inside a prange body (seen with numba 0.68).
    steps_out, failed_out, dist_out = out.steps, out.failed, out.distance
    landmarks, lm_index, waypoints, actions = (legs.landmarks, legs.lm_index, legs.waypoints,
                                               legs.actions)
    # One by one: unpacked from one tuple expression like the groups above, these writes were
    # lost too (numba 0.68).
    obstacles = events.obstacles
    exits_out = events.corridor_exit
    collided_out = events.collided
    deviation_out = events.deviation
    step_limit = events.step_limit
    has_limit = step_limit.shape[0] > 0
    has_obstacles = obstacles.shape[1] > 0
    eps_motion, eps_meas, noise_index, leg_index = (legs.eps_motion, legs.eps_meas,
                                                    legs.noise_index, legs.leg_index)
    noise_keys = legs.noise_keys
    counter = noise_keys.shape[0] > 0
    for b in prange(st.true_pose.shape[0]):
        key = noise_keys[noise_index[b]] if counter else np.uint64(0)
        # numba types this loop twice, its index an int64 first and a uint64 in the parallel
        # body it builds; the cast makes both ask for the same specialisation of run_one_leg,
        # which an empty cache then compiles once, not twice (docs/benchmarks.md).
        s, f, d, x, c, dev = run_one_leg(
            np.uint64(b), st, landmarks[lm_index[b]], waypoints[b, 0], waypoints[b, 1],
            actions[b], action_params, eps_motion[noise_index[b], leg_index[b]],
            eps_meas[noise_index[b], leg_index[b]], prm, coef_true, coef_filt, rec, record,
            obstacles[lm_index[b] if has_obstacles else 0],
            np.empty((WORK_ROWS, st.P.shape[1])), np.empty((SPLINE_RESOLUTION, 2)),
            np.empty(SPLINE_RESOLUTION), counter, key, leg_index[b],
            step_limit[b] if has_limit else -1)
        steps_out[b] = s
        failed_out[b] = f
        dist_out[b] = d
        exits_out[b] = x
        collided_out[b] = c
        deviation_out[b] = dev
