"""A PSDP policy as one C header: its decisions, legs and filter on a robot without Python.

:func:`policy_header` writes a self-contained C99 header (``<math.h>`` and ``<stdint.h>`` only)
holding every step's frozen SVM and the action set, with the functions a robot's controller
needs:

``sp_features(pose, waypoints, x)``
    the learner's features of the state (:func:`slampilot.models.features.features`);
``sp_step_for_remaining(legs_remaining)``
    which step ``pi_t`` decides a leg (:func:`slampilot.learning.policy.step_for_remaining`);
``sp_decide(step, x, work)``
    the action, by libsvm's one-vs-one vote (:meth:`~slampilot.learning.svm.OneStepClassifier.
    predict`), with ``work`` a caller's array of ``SP_WORK`` doubles (no allocation, reentrant);
``sp_spline(pose, waypoint, action, coef)``
    the chosen spline's cubic coefficients (:func:`slampilot.models.splines.coefficients`);
``sp_leg_start(leg, pose, waypoint, action)``, ``sp_leg_command(leg, pose, &u_trans, &u_rot)``
    the leg's low-level controller, the engine's own (:func:`slampilot.sim.kernel.plan` and
    :func:`~slampilot.sim.kernel.control`): the P-D follower along the chosen spline, or the
    hand controller for action -1, one odometry command per ``robot.dt`` from the current
    estimate, until the estimate is within ``controller.arrival_radius`` of the waypoint or the
    leg's step cap is reached; its gains and limits are the policy's config's;
``sp_ekf_init``, ``sp_ekf_predict``, ``sp_ekf_observe``
    the engine's EKF-SLAM (:mod:`slampilot.models.ekf`, the config's ``filter.kind``, motion
    and sensor noise): odometry and range-bearing sightings of numbered landmarks in, the
    estimate the decisions and the controller read out (up to ``SP_MAX_LANDMARKS``, the
    config's ``world.landmarks`` unless defined before the include).

Every number goes through the same operations in the same order as the compiled Python path,
so a build without floating-point contraction (``-O3 -ffp-contract=off`` for GCC and Clang; the
header says so) decides exactly as :meth:`slampilot.learning.policy.Policy.act` does, and
commands and filters exactly as the engine does (``tests/learning/test_export_c.py`` compiles
it and compares, bit for bit).
"""

from __future__ import annotations

import numpy as np

from ..errors import SlampilotError
from ..models.follower import SEARCH_AHEAD_M, SPLINE_RESOLUTION
from .svm import kernel_layouts

__all__ = ["policy_header"]

_FILTER = r"""
/* -- the filter: the engine's EKF-SLAM (models/ekf.py), its models from the policy's config -- */

#ifndef SP_MAX_LANDMARKS
#define SP_MAX_LANDMARKS @MAX_LANDMARKS_VALUE@      /* the config's world.landmarks */
#endif
#define SP_D (3 + 2 * SP_MAX_LANDMARKS)
/* odometry noise: std_trans = a_t |dt| + a_tr |dr|, std_rot = a_r |dr| + a_rt |dt|, then the
 * filter's scale; executed mean = command * (1 + bias) */
static const double sp_motion[6] = {@MOTION_COEF@};  /* a_t, a_r, a_tr, a_rt, biases */
static const double sp_motion_scale = @MOTION_SCALE@;
static const double sp_var_range = @VAR_RANGE@, sp_var_bearing = @VAR_BEARING@;
static const int sp_invariant = @INVARIANT@;           /* filter.kind: 1 inekf, 0 ekf */

typedef struct {
    double mu[SP_D], P[SP_D * SP_D];      /* pose, then one (x, y) per slot; P dense, row-major */
    double work[7 * SP_D];
    int64_t slot_of[SP_MAX_LANDMARKS];    /* landmark -> slot, -1 unseen */
    int64_t lm_of_slot[SP_MAX_LANDMARKS];
    int64_t n_seen;
    double gate;                          /* chi-square gate on re-sightings (INFINITY: none) */
} sp_ekf_t;

#define SP_P(f, a, b) ((f)->P[(a) * SP_D + (b)])
#define SP_W(f, r, k) ((f)->work[(r) * SP_D + (k)])

/* A filter at `pose` with pose covariance `pose_cov` (3 x 3, row-major), no landmark seen. */
static inline void sp_ekf_init(sp_ekf_t *f, const double pose[3], const double pose_cov[9])
{
    for (int64_t k = 0; k < SP_D; k++) f->mu[k] = 0.0;
    for (int64_t k = 0; k < SP_D * SP_D; k++) f->P[k] = 0.0;
    for (int a = 0; a < 3; a++) {
        f->mu[a] = pose[a];
        for (int b = 0; b < 3; b++) SP_P(f, a, b) = pose_cov[3 * a + b];
    }
    for (int64_t j = 0; j < SP_MAX_LANDMARKS; j++) f->slot_of[j] = f->lm_of_slot[j] = -1;
    f->n_seen = 0;
    f->gate = INFINITY;
}

/* Propagate through a commanded odometry increment (distance, rotation). */
static inline void sp_ekf_predict(sp_ekf_t *f, double dtrans, double drot)
{
    int64_t n = 3 + 2 * f->n_seen;
    double at = fabs(dtrans), ar = fabs(drot);
    double mt = dtrans * (1.0 + sp_motion[4]), mr = drot * (1.0 + sp_motion[5]);
    double st = sp_motion[0] * at + sp_motion[2] * ar, sr = sp_motion[1] * ar + sp_motion[3] * at;
    st *= sp_motion_scale;
    sr *= sp_motion_scale;
    double th = f->mu[2], c = cos(th), s = sin(th);
    f->mu[0] += mt * c;
    f->mu[1] += mt * s;
    f->mu[2] = sp_wrap(th + mr);
    double g02 = -mt * s, g12 = mt * c;
    double p22 = SP_P(f, 2, 2), p02 = SP_P(f, 0, 2), p12 = SP_P(f, 1, 2);
    double t02 = p02 + g02 * p22, t12 = p12 + g12 * p22;
    double r00 = SP_P(f, 0, 0) + g02 * p02, r01 = SP_P(f, 0, 1) + g02 * p12;
    double r11 = SP_P(f, 1, 1) + g12 * p12;
    for (int64_t k = 3; k < n; k++) {
        SP_P(f, 0, k) += g02 * SP_P(f, 2, k);
        SP_P(f, 1, k) += g12 * SP_P(f, 2, k);
    }
    SP_P(f, 0, 2) = t02;
    SP_P(f, 1, 2) = t12;
    double vt = st * st;
    SP_P(f, 0, 0) = r00 + g02 * t02 + c * c * vt;
    SP_P(f, 0, 1) = r01 + g12 * t02 + c * s * vt;
    SP_P(f, 1, 1) = r11 + g12 * t12 + s * s * vt;
    SP_P(f, 2, 2) = p22 + sr * sr;
    for (int64_t k = 0; k < n; k++) SP_P(f, k, 0) = SP_P(f, 0, k);
    for (int64_t k = 1; k < n; k++) SP_P(f, k, 1) = SP_P(f, 1, k);
}

static inline void sp_ekf_mirror(sp_ekf_t *f, int64_t n)
{
    for (int64_t k = 0; k < n; k++)
        for (int64_t m = k + 1; m < n; m++) SP_P(f, m, k) = SP_P(f, k, m);
}

/* Fuse a range-bearing measurement (m, rad) of landmark j (0 .. SP_MAX_LANDMARKS - 1): a
 * landmark seen for the first time is initialised from it.  Returns the update's normalised
 * innovation squared, -1 for an initialisation, -2 for a measurement the gate rejected, -3
 * for a bad landmark index. */
static inline double sp_ekf_observe(sp_ekf_t *f, int64_t j, double r, double b)
{
    if (j < 0 || j >= SP_MAX_LANDMARKS) return -3.0;
    double *mu = f->mu;
    int64_t s_idx = f->slot_of[j], n = 3 + 2 * f->n_seen;
    if (s_idx < 0) {
        int64_t i = n;
        double a = mu[2] + b, ca = cos(a), sa = sin(a);
        mu[i] = mu[0] + r * ca;
        mu[i + 1] = mu[1] + r * sa;
        double g0 = -r * sa, g1 = r * ca;
        for (int64_t k = 0; k < n; k++) {
            double p1k = k >= 1 ? SP_P(f, 1, k) : SP_P(f, 0, 1);
            double p2k = k >= 2 ? SP_P(f, 2, k) : SP_P(f, k, 2);
            double v0 = SP_P(f, 0, k) + g0 * p2k, v1 = p1k + g1 * p2k;
            SP_P(f, i, k) = v0;
            SP_P(f, i + 1, k) = v1;
            SP_P(f, k, i) = v0;
            SP_P(f, k, i + 1) = v1;
        }
        double p00 = SP_P(f, i, 0) + g0 * SP_P(f, i, 2);
        double p01 = SP_P(f, i, 1) + g1 * SP_P(f, i, 2);
        double p11 = SP_P(f, i + 1, 1) + g1 * SP_P(f, i + 1, 2);
        double rr = r * r * sp_var_bearing;
        p00 += ca * ca * sp_var_range + sa * sa * rr;
        p01 += ca * sa * sp_var_range - sa * ca * rr;
        p11 += sa * sa * sp_var_range + ca * ca * rr;
        SP_P(f, i, i) = p00;
        SP_P(f, i, i + 1) = p01;
        SP_P(f, i + 1, i) = p01;
        SP_P(f, i + 1, i + 1) = p11;
        f->slot_of[j] = f->n_seen;
        f->lm_of_slot[f->n_seen] = j;
        f->n_seen += 1;
        sp_ekf_mirror(f, 3 + 2 * f->n_seen);
        return -1.0;
    }
    int64_t i = 3 + 2 * s_idx;
    double dx = mu[i] - mu[0], dy = mu[i + 1] - mu[1], q = dx * dx + dy * dy, sq = sqrt(q);
    double h00 = -dx / sq, h01 = -dy / sq, h10 = dy / q, h11 = -dx / q;
    for (int64_t k = 0; k < n; k++) {
        double pk0 = SP_P(f, 0, k);
        double pk1 = k >= 1 ? SP_P(f, 1, k) : SP_P(f, 0, 1);
        double pk2 = k >= 2 ? SP_P(f, 2, k) : SP_P(f, k, 2);
        double pki = k <= i ? SP_P(f, k, i) : SP_P(f, i, k);
        double pki1 = k <= i + 1 ? SP_P(f, k, i + 1) : SP_P(f, i + 1, k);
        SP_W(f, 0, k) = h00 * (pk0 - pki) + h01 * (pk1 - pki1);
        SP_W(f, 1, k) = h10 * (pk0 - pki) + h11 * (pk1 - pki1) - pk2;
    }
    double s00 = h00 * (SP_W(f, 0, 0) - SP_W(f, 0, i)) + h01 * (SP_W(f, 0, 1) - SP_W(f, 0, i + 1))
                 + sp_var_range;
    double s01 = h00 * (SP_W(f, 1, 0) - SP_W(f, 1, i)) + h01 * (SP_W(f, 1, 1) - SP_W(f, 1, i + 1));
    double s11 = h10 * (SP_W(f, 1, 0) - SP_W(f, 1, i)) + h11 * (SP_W(f, 1, 1) - SP_W(f, 1, i + 1))
                 - SP_W(f, 1, 2) + sp_var_bearing;
    double det = s00 * s11 - s01 * s01;
    double i00 = s11 / det, i01 = -s01 / det, i11 = s00 / det;
    double nu0 = r - sq, nu1 = sp_wrap(b - (atan2(dy, dx) - mu[2]));
    double nis = nu0 * (i00 * nu0 + i01 * nu1) + nu1 * (i01 * nu0 + i11 * nu1);
    if (nis > f->gate) return -2.0;
    for (int64_t k = 0; k < n; k++) {
        if (sp_invariant) SP_W(f, 4, k) = mu[k];
        double k0 = SP_W(f, 0, k) * i00 + SP_W(f, 1, k) * i01;
        double k1 = SP_W(f, 0, k) * i01 + SP_W(f, 1, k) * i11;
        SP_W(f, 2, k) = k0;
        SP_W(f, 3, k) = k1;
        mu[k] += k0 * nu0 + k1 * nu1;
    }
    mu[2] = sp_wrap(mu[2]);
    int64_t k = 0;
    if (!sp_invariant) {  /* P -= K (P H^T)^T on the upper triangle, two rows at a time */
        for (; k + 1 < n; k += 2) {
            double a0 = SP_W(f, 2, k), a1 = SP_W(f, 3, k), b0 = SP_W(f, 2, k + 1);
            double b1 = SP_W(f, 3, k + 1);
            SP_P(f, k, k) = SP_P(f, k, k) - (a0 * SP_W(f, 0, k) + a1 * SP_W(f, 1, k));
            for (int64_t m = k + 1; m < n; m++) {
                double w0 = SP_W(f, 0, m), w1 = SP_W(f, 1, m);
                SP_P(f, k, m) = SP_P(f, k, m) - (a0 * w0 + a1 * w1);
                SP_P(f, k + 1, m) = SP_P(f, k + 1, m) - (b0 * w0 + b1 * w1);
            }
        }
        if (k < n)
            SP_P(f, k, k) = SP_P(f, k, k) - (SP_W(f, 2, k) * SP_W(f, 0, k)
                                             + SP_W(f, 3, k) * SP_W(f, 1, k));
        sp_ekf_mirror(f, n);
        return nis;
    }
    /* the right-invariant update: the mean through the exponential, the anchor vector c */
    double phi = sp_wrap(mu[2] - SP_W(f, 4, 2)), cp = cos(phi), sp = sin(phi), v0, v1;
    if (fabs(phi) > 1e-9) {
        v0 = sp / phi;
        v1 = -(1.0 - cp) / phi;
    } else {
        v0 = 1.0 - phi * phi / 6.0;
        v1 = -phi / 2.0;
    }
    SP_W(f, 5, 2) = 0.0;
    for (int64_t a = 0; a < n; a = a == 0 ? 3 : a + 2) {
        double ox = SP_W(f, 4, a), oy = SP_W(f, 4, a + 1);
        double ex = (mu[a] - ox) + phi * oy, ey = (mu[a + 1] - oy) - phi * ox;
        double nx = cp * ox - sp * oy + v0 * ex + v1 * ey;
        double ny = sp * ox + cp * oy - v1 * ex + v0 * ey;
        mu[a] = nx;
        mu[a + 1] = ny;
        SP_W(f, 5, a) = -(ny - oy);
        SP_W(f, 5, a + 1) = nx - ox;
    }
    for (int m = 0; m < 2; m++)
        SP_W(f, 6, m) = SP_P(f, m, 2) - (SP_W(f, 2, m) * SP_W(f, 0, 2)
                                         + SP_W(f, 3, m) * SP_W(f, 1, 2));
    double kk0 = SP_W(f, 2, 2), kk1 = SP_W(f, 3, 2);
    for (int64_t m = 2; m < n; m++)
        SP_W(f, 6, m) = SP_P(f, 2, m) - (kk0 * SP_W(f, 0, m) + kk1 * SP_W(f, 1, m));
    double p22 = SP_W(f, 6, 2);
    for (; k + 1 < n; k += 2) {
        double a0 = SP_W(f, 2, k), a1 = SP_W(f, 3, k), ac = SP_W(f, 5, k), ap = SP_W(f, 6, k);
        double aq = p22 * ac;
        double b0 = SP_W(f, 2, k + 1), b1 = SP_W(f, 3, k + 1), bc = SP_W(f, 5, k + 1);
        double bp = SP_W(f, 6, k + 1), bq = p22 * bc;
        double v = SP_P(f, k, k) - (a0 * SP_W(f, 0, k) + a1 * SP_W(f, 1, k));
        SP_P(f, k, k) = v + ac * SP_W(f, 6, k) + ap * SP_W(f, 5, k) + aq * SP_W(f, 5, k);
        for (int64_t m = k + 1; m < n; m++) {
            double w0 = SP_W(f, 0, m), w1 = SP_W(f, 1, m), w5 = SP_W(f, 5, m);
            double w6 = SP_W(f, 6, m);
            double vv = SP_P(f, k, m) - (a0 * w0 + a1 * w1);
            SP_P(f, k, m) = vv + ac * w6 + ap * w5 + aq * w5;
            double u = SP_P(f, k + 1, m) - (b0 * w0 + b1 * w1);
            SP_P(f, k + 1, m) = u + bc * w6 + bp * w5 + bq * w5;
        }
    }
    if (k < n) {
        double ac = SP_W(f, 5, k);
        double v = SP_P(f, k, k) - (SP_W(f, 2, k) * SP_W(f, 0, k) + SP_W(f, 3, k) * SP_W(f, 1, k));
        SP_P(f, k, k) = v + ac * SP_W(f, 6, k) + SP_W(f, 6, k) * SP_W(f, 5, k)
                        + (p22 * ac) * SP_W(f, 5, k);
    }
    sp_ekf_mirror(f, n);
    return nis;
}
"""

_FOLLOWER = r"""
/* -- the leg's controller: the engine's P-D follower and hand controller ------------------- */

#define SP_RESOLUTION @SPLINE_RESOLUTION_VALUE@
static const double sp_dtrans = @DTRANS@;            /* m per step while driving */
static const double sp_max_turn = @MAX_TURN@;        /* rad per step */
static const double sp_look = @LOOK@;                /* follower lookahead, m */
static const double sp_kp = @KP@, sp_kd = @KD@;        /* heading P-D gains */
static const double sp_arrival_radius = @ARRIVAL@;   /* m */
static const double sp_step_factor = @STEP_FACTOR@, sp_step_margin = @STEP_MARGIN@;
static const double sp_turn_tol = @TURN_TOL@;        /* the hand controller's tolerance, rad */
static const double sp_search_ahead = @SEARCH_AHEAD@;
static const double sp_pi = 0x1.921fb54442d18p+1, sp_two_pi = 0x1.921fb54442d18p+2;

enum { SP_DRIVING = 0, SP_ARRIVED = 1, SP_FAILED = 2 };

typedef struct {
    int action, turning, first;
    int64_t idx, steps, cap;
    double wx, wy, e_prev;
    double pts[SP_RESOLUTION][2], cum[SP_RESOLUTION];
} sp_leg_t;

static inline double sp_wrap(double a)  /* to [-pi, pi) */
{
    double y = a + sp_pi;
    if (0.0 <= y && y < sp_two_pi) return y - sp_pi;
    double r = fmod(y, sp_two_pi);
    if (r != 0.0) { if (r < 0.0) r += sp_two_pi; } else r = 0.0;
    double w = r - sp_pi;
    if (w >= sp_pi) w -= sp_two_pi;
    return w;
}

static inline double sp_heading_error(double x, double y, double th, double tx, double ty)
{
    return sp_wrap(atan2(ty - y, tx - x) - th);
}

static inline double sp_pd_turn(double e, double e_prev)
{
    double u = sp_kp * e + sp_kd * (e - e_prev);
    return u > sp_max_turn ? sp_max_turn : (u < -sp_max_turn ? -sp_max_turn : u);
}

/* Start a leg from the estimate `pose` to `waypoint` with `action` (a spline, or -1 for the
 * hand controller).  SP_ARRIVED if the estimate is already there, -1 for a bad action. */
static inline int sp_leg_start(sp_leg_t *leg, const double pose[3],
                               const double waypoint[2], int action)
{
    if (action < -1 || action >= SP_ACTIONS) return -1;
    double x = pose[0], y = pose[1], th = pose[2], wx = waypoint[0], wy = waypoint[1], total;
    leg->action = action;
    leg->wx = wx;
    leg->wy = wy;
    if (action >= 0) {
        /* sp_spline's terms, but with the leg's length by sqrt, as the engine's
         * spline_polyline takes it (splines.coefficients uses hypot): not shared, so that each
         * stays bit for bit its Python twin. */
        const double *a = sp_action_params + 3 * action;
        double dx = wx - x, dy = wy - y, L = sqrt(dx * dx + dy * dy);
        double phi = atan2(dy, dx) + a[1];
        double t0x = a[0] * L * cos(th), t0y = a[0] * L * sin(th);
        double t1x = a[2] * L * cos(phi), t1y = a[2] * L * sin(phi);
        double ax = 2.0 * (x - wx) + t0x + t1x, ay = 2.0 * (y - wy) + t0y + t1y;
        double bx = 3.0 * (wx - x) - 2.0 * t0x - t1x, by = 3.0 * (wy - y) - 2.0 * t0y - t1y;
        /* The polyline and its cumulative length in one pass: the engine sums the length
         * twice (spline_polyline's total, cumulative_length's cum) by the same additions in
         * the same order, so its total is cum's last entry, bit for bit. */
        leg->cum[0] = 0.0;
        for (int k = 0; k < SP_RESOLUTION; k++) {
            double t = (double)k / (double)(SP_RESOLUTION - 1);
            leg->pts[k][0] = ((ax * t + bx) * t + t0x) * t + x;
            leg->pts[k][1] = ((ay * t + by) * t + t0y) * t + y;
            if (k > 0) {
                double ex = leg->pts[k][0] - leg->pts[k - 1][0];
                double ey = leg->pts[k][1] - leg->pts[k - 1][1];
                leg->cum[k] = leg->cum[k - 1] + sqrt(ex * ex + ey * ey);
            }
        }
        total = leg->cum[SP_RESOLUTION - 1];
    } else {
        total = sqrt((wx - x) * (wx - x) + (wy - y) * (wy - y));
    }
    leg->cap = (int64_t)(sp_step_factor * total / sp_dtrans) + (int64_t)sp_step_margin;
    leg->idx = 0;
    leg->turning = action < 0;
    leg->first = 1;
    leg->e_prev = 0.0;
    leg->steps = 0;
    double d0x = x - wx, d0y = y - wy;
    return d0x * d0x + d0y * d0y <= sp_arrival_radius * sp_arrival_radius ? SP_ARRIVED
                                                                          : SP_DRIVING;
}

/* The odometry command (distance, rotation) for the next robot.dt from the current estimate
 * `pose`: SP_DRIVING with the command, or SP_ARRIVED / SP_FAILED (the step cap) and none. */
static inline int sp_leg_command(sp_leg_t *leg, const double pose[3], double *u_trans,
                                 double *u_rot)
{
    double ex = pose[0], ey = pose[1], eth = pose[2], wx = leg->wx, wy = leg->wy, e;
    double dx = ex - wx, dy = ey - wy;
    if (dx * dx + dy * dy <= sp_arrival_radius * sp_arrival_radius) return SP_ARRIVED;
    if (leg->steps >= leg->cap) return SP_FAILED;
    leg->steps++;
    if (leg->action >= 0) {
        /* the closest polyline vertex, from the last one up to a reach along the spline */
        int64_t start = leg->idx, best = start;
        double qx = leg->pts[start][0] - ex, qy = leg->pts[start][1] - ey;
        double bd = qx * qx + qy * qy, limit = leg->cum[start] + (sp_look + sp_search_ahead);
        for (int64_t k = start + 1; k < SP_RESOLUTION; k++) {
            if (leg->cum[k] > limit) break;
            qx = leg->pts[k][0] - ex;
            qy = leg->pts[k][1] - ey;
            double d = qx * qx + qy * qy;
            if (d < bd) { bd = d; best = k; }
        }
        leg->idx = best;
        /* the point sp_look further along */
        double s = leg->cum[best] + sp_look, gx, gy;
        if (s >= leg->cum[SP_RESOLUTION - 1]) {
            gx = leg->pts[SP_RESOLUTION - 1][0];
            gy = leg->pts[SP_RESOLUTION - 1][1];
        } else {
            int64_t k = best;
            while (k < SP_RESOLUTION - 1 && leg->cum[k + 1] < s) k++;
            double seg = leg->cum[k + 1] - leg->cum[k];
            double f = seg <= 0.0 ? 0.0 : (s - leg->cum[k]) / seg;
            gx = leg->pts[k][0] + f * (leg->pts[k + 1][0] - leg->pts[k][0]);
            gy = leg->pts[k][1] + f * (leg->pts[k + 1][1] - leg->pts[k][1]);
        }
        e = sp_heading_error(ex, ey, eth, gx, gy);
        if (leg->first) leg->e_prev = e;
        *u_trans = sp_dtrans;
        *u_rot = sp_pd_turn(e, leg->e_prev);
    } else {
        e = sp_heading_error(ex, ey, eth, wx, wy);
        if (leg->turning && fabs(e) <= sp_turn_tol) {
            leg->turning = 0;
            leg->first = 1;
        }
        if (leg->turning) {
            *u_trans = 0.0;
            *u_rot = e < -sp_max_turn ? -sp_max_turn : (e > sp_max_turn ? sp_max_turn : e);
        } else {
            if (leg->first) leg->e_prev = e;
            *u_trans = sp_dtrans;
            *u_rot = sp_pd_turn(e, leg->e_prev);
        }
    }
    leg->first = 0;
    leg->e_prev = e;
    return SP_DRIVING;
}
"""

_PER_LINE = 4


def _doubles(a) -> str:
    vals = [float(v).hex() for v in np.asarray(a, dtype=np.float64).ravel()]
    if not vals:
        return "0"  # C forbids an empty initialiser; the length constants say it is unused
    lines = [", ".join(vals[i:i + _PER_LINE]) for i in range(0, len(vals), _PER_LINE)]
    return ",\n    ".join(lines)


def _ints(a) -> str:
    vals = [str(int(v)) for v in np.asarray(a).ravel()]
    lines = [", ".join(vals[i:i + 16]) for i in range(0, len(vals), 16)]
    return ",\n    ".join(lines) or "0"


def policy_header(policy, source: str = "a policy") -> str:
    """The C header of a PSDP ``policy`` (see the module text); ``source`` names it in the
    header's first comment.

    Raises
    ------
    SlampilotError
        The policy is not a PSDP policy of spline actions (a network or continuous policy).
    """
    from .policy import Policy

    if not isinstance(source, str):
        raise SlampilotError(f"source: expected a string naming the policy, got {source!r}")
    # The name goes into a C comment: "*/" would end it and the rest would be compiled, and a
    # line break or a control character has no place in one line of a comment.
    source = "".join(c if c.isprintable() else "?" for c in source).replace("*/", "*?/")
    if getattr(policy, "kind", "psdp") != "psdp" or getattr(policy, "continuous", False):
        raise SlampilotError(f"{source}: only PSDP policies export to C (this one is "
                             f"{getattr(policy, 'kind', 'another kind')})")
    if not isinstance(policy, Policy):
        raise SlampilotError(f"{source}: expected a Policy, got {type(policy).__name__}")
    from .. import __version__

    from ..sim.params import kernel_params

    T, k = policy.horizon, policy.lookahead
    prm = kernel_params(policy.config)
    F = 3 * k
    params = np.asarray(policy.params, dtype=np.float64)
    parts = [f"""/* {source}: a {T}-step slampilot policy over {len(params)} spline actions,
 * {k} waypoint(s) of lookahead; written by slampilot {__version__}.
 *
 * Build without floating-point contraction (GCC, Clang: -O3 -ffp-contract=off) to decide,
 * drive and filter exactly as slampilot does.  The data are static: include it in one file.
 */
#ifndef SLAMPILOT_POLICY_H
#define SLAMPILOT_POLICY_H

#include <math.h>
#include <stdint.h>

#define SP_HORIZON {T}
#define SP_LOOKAHEAD {k}
#define SP_FEATURES {F}
#define SP_ACTIONS {len(params)}

/* (m0, delta, m1) of each spline action: tangent lengths over the leg's length, the arrival
 * heading's offset from the leg's direction (rad). */
static const double sp_action_params[SP_ACTIONS * 3] = {{
    {_doubles(params)}
}};
"""]
    work = 1
    steps = []
    for t, clf in enumerate(policy.steps):
        n, L = clf.n_classes, clf.n_support_vectors
        svT, coefT, starts = kernel_layouts(clf.support_vectors, clf.dual_coef, clf.n_support)
        work = max(work, L + n * max(n - 1, 1) + n)
        parts.append(f"""
/* pi_{t + 1}: {n} classes, {L} support vectors, gamma {clf.gamma!r} */
static const int64_t sp_classes_{t}[{n}] = {{
    {_ints(clf.classes)}
}};
static const int64_t sp_starts_{t}[{n + 1}] = {{
    {_ints(starts)}
}};
static const double sp_sv_{t}[{max(svT.size, 1)}] = {{  /* features-major ({F} x {L}) */
    {_doubles(svT)}
}};
static const double sp_coef_{t}[{max(coefT.size, 1)}] = {{  /* ({L} x {max(n - 1, 0)}) */
    {_doubles(coefT)}
}};
static const double sp_intercept_{t}[{max(clf.intercept.size, 1)}] = {{
    {_doubles(clf.intercept)}
}};
""")
        steps.append(f"    {{{n}, {L}, {float(clf.gamma).hex()}, sp_classes_{t}, sp_starts_{t}, "
                     f"sp_sv_{t}, sp_coef_{t}, sp_intercept_{t}}}")
    steps_text = ",\n".join(steps)
    parts.append(f"""
typedef struct {{
    int64_t n_classes, n_sv;
    double gamma;
    const int64_t *classes, *starts;
    const double *sv, *coef, *intercept;
}} sp_step_t;

static const sp_step_t sp_steps[SP_HORIZON] = {{
{steps_text}
}};

/* Doubles of workspace sp_decide needs. */
#define SP_WORK {work}

/* The learner's features of a state: per waypoint its range and the cosine and sine of its
 * bearing in the robot's frame.  pose: x, y, theta; waypoints: SP_LOOKAHEAD (x, y) pairs. */
static inline void sp_features(const double pose[3], const double waypoints[],
                               double x[SP_FEATURES])
{{
    double c = cos(pose[2]), s = sin(pose[2]);
    for (int i = 0; i < SP_LOOKAHEAD; i++) {{
        double dx = waypoints[2 * i] - pose[0], dy = waypoints[2 * i + 1] - pose[1];
        double lx = c * dx + s * dy, ly = -s * dx + c * dy;
        double r = hypot(lx, ly), safe = r > 0.0 ? r : 1.0;
        x[3 * i] = r;
        x[3 * i + 1] = lx / safe;
        x[3 * i + 2] = ly / safe;
    }}
}}

/* The 0-based step that decides a leg with legs_remaining legs to go, this one included. */
static inline int sp_step_for_remaining(int legs_remaining)
{{
    return legs_remaining <= SP_HORIZON ? SP_HORIZON - legs_remaining : 0;
}}

/* The action (index into sp_action_params) that step `step` chooses at features x: libsvm's
 * one-vs-one vote, ties to the lowest class.  work: SP_WORK doubles.  -1 for a bad step. */
static inline int sp_decide(int step, const double x[SP_FEATURES], double work[SP_WORK])
{{
    if (step < 0 || step >= SP_HORIZON) return -1;
    const sp_step_t *m = &sp_steps[step];
    int64_t n = m->n_classes, L = m->n_sv, R = n - 1;
    if (n == 1) return (int)m->classes[0];
    double *K = work, *G = work + L, *votes = G + n * R;
    for (int64_t k = 0; k < L; k++) K[k] = 0.0;
    for (int f = 0; f < SP_FEATURES; f++)
        for (int64_t k = 0; k < L; k++) {{
            double d = x[f] - m->sv[f * L + k];
            K[k] += d * d;
        }}
    for (int64_t k = 0; k < L; k++) K[k] = exp(-m->gamma * K[k]);
    for (int64_t c = 0; c < n; c++) {{
        double *g = G + c * R;
        for (int64_t r = 0; r < R; r++) g[r] = 0.0;
        int64_t k = m->starts[c], e = m->starts[c + 1];
        for (; k + 4 <= e; k += 4) {{  /* the Python kernel's order of additions */
            const double *c1 = m->coef + k * R, *c2 = c1 + R, *c3 = c2 + R, *c4 = c3 + R;
            double a1 = K[k], a2 = K[k + 1], a3 = K[k + 2], a4 = K[k + 3];
            for (int64_t r = 0; r < R; r++)
                g[r] = g[r] + c1[r] * a1 + c2[r] * a2 + c3[r] * a3 + c4[r] * a4;
        }}
        for (; k < e; k++) {{
            const double *ck = m->coef + k * R;
            for (int64_t r = 0; r < R; r++) g[r] += ck[r] * K[k];
        }}
    }}
    for (int64_t i = 0; i < n; i++) votes[i] = 0.0;
    int64_t p = 0;
    for (int64_t i = 0; i < n; i++) {{
        for (int64_t j = i + 1; j < n; j++) {{
            if (G[i * R + j - 1] + G[j * R + i] + m->intercept[p + j - i - 1] > 0.0)
                votes[i] += 1.0;
            else
                votes[j] += 1.0;
        }}
        p += n - i - 1;
    }}
    int64_t best = 0;
    for (int64_t i = 1; i < n; i++)
        if (votes[i] > votes[best]) best = i;
    return (int)m->classes[best];
}}

/* The cubic coefficients of action `action` from pose to waypoint: x(s) = a s^3 + b s^2 + c s
 * + d for s in [0, 1], coef[0] for x and coef[1] for y, each (a, b, c, d).  0 on success, -1
 * for a waypoint at the robot's position or a bad action. */
static inline int sp_spline(const double pose[3], const double waypoint[2], int action,
                            double coef[2][4])
{{
    if (action < 0 || action >= SP_ACTIONS) return -1;
    const double *a = sp_action_params + 3 * action;
    double x = pose[0], y = pose[1], th = pose[2], wx = waypoint[0], wy = waypoint[1];
    double dx = wx - x, dy = wy - y, L = hypot(dx, dy);
    if (!(L > 0.0)) return -1;
    double phi = atan2(dy, dx) + a[1];
    double t0x = a[0] * L * cos(th), t0y = a[0] * L * sin(th);
    double t1x = a[2] * L * cos(phi), t1y = a[2] * L * sin(phi);
    coef[0][0] = 2.0 * (x - wx) + t0x + t1x;
    coef[1][0] = 2.0 * (y - wy) + t0y + t1y;
    coef[0][1] = 3.0 * (wx - x) - 2.0 * t0x - t1x;
    coef[1][1] = 3.0 * (wy - y) - 2.0 * t0y - t1y;
    coef[0][2] = t0x;
    coef[1][2] = t0y;
    coef[0][3] = x;
    coef[1][3] = y;
    return 0;
}}
""")
    values = {"SPLINE_RESOLUTION_VALUE": str(SPLINE_RESOLUTION),
              "SEARCH_AHEAD": float(SEARCH_AHEAD_M).hex(), "DTRANS": prm.dtrans.hex(),
              "MAX_TURN": prm.max_turn.hex(), "LOOK": prm.look.hex(), "KP": prm.kp.hex(),
              "KD": prm.kd.hex(), "ARRIVAL": prm.arrival_radius.hex(),
              "STEP_FACTOR": prm.step_factor.hex(), "STEP_MARGIN": prm.step_margin.hex(),
              "TURN_TOL": prm.turn_tol.hex()}
    from ..models.motion import OdometryModel
    from ..models.sensor import RangeBearingSensor

    cfg = policy.config
    sensor = RangeBearingSensor.from_config(cfg.sensor)
    coef = OdometryModel.from_config(cfg.noise).as_array()
    values.update({"MAX_LANDMARKS_VALUE": str(cfg.world.landmarks),
                   "MOTION_COEF": ", ".join(float(v).hex() for v in coef),
                   "MOTION_SCALE": float(cfg.noise.filter_scale).hex(),
                   "VAR_RANGE": float(sensor.range_std ** 2).hex(),
                   "VAR_BEARING": float(sensor.bearing_std ** 2).hex(),
                   "INVARIANT": "1" if cfg.filter.kind == "inekf" else "0"})
    text = _FOLLOWER + _FILTER
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    assert "@" not in text, "a template marker without a value"
    parts.append(text + "\n#endif /* SLAMPILOT_POLICY_H */\n")
    return "".join(parts)
