"""A PSDP policy as one C header: its decisions and splines on a robot without Python.

:func:`policy_header` writes a self-contained C99 header (``<math.h>`` and ``<stdint.h>`` only)
holding every step's frozen SVM and the action set, with the functions a robot's controller
needs at each waypoint:

``sp_features(pose, waypoints, x)``
    the learner's features of the state (:func:`slampilot.models.features.features`);
``sp_step_for_remaining(legs_remaining)``
    which step ``pi_t`` decides a leg (:func:`slampilot.learning.policy.step_for_remaining`);
``sp_decide(step, x, work)``
    the action, by libsvm's one-vs-one vote (:meth:`~slampilot.learning.svm.OneStepClassifier.
    predict`), with ``work`` a caller's array of ``SP_WORK`` doubles (no allocation, reentrant);
``sp_spline(pose, waypoint, action, coef)``
    the chosen spline's cubic coefficients (:func:`slampilot.models.splines.coefficients`),
    which the robot then follows with its own P-D loop (:mod:`slampilot.models.follower`).

Every number goes through the same operations in the same order as the compiled Python path,
so a build without floating-point contraction (``-O3 -ffp-contract=off`` for GCC and Clang; the
header says so) decides exactly as :meth:`slampilot.learning.policy.Policy.act` does and gives
the same coefficients (``tests/learning/test_export_c.py`` compiles it and compares).
"""

from __future__ import annotations

import numpy as np

from ..errors import SlampilotError
from .svm import kernel_layouts

__all__ = ["policy_header"]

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
    if getattr(policy, "kind", "psdp") != "psdp" or getattr(policy, "continuous", False):
        raise SlampilotError(f"{source}: only PSDP policies export to C (this one is "
                             f"{getattr(policy, 'kind', 'another kind')})")
    from .. import __version__

    T, k = policy.horizon, policy.lookahead
    F = 3 * k
    params = np.asarray(policy.params, dtype=np.float64)
    parts = [f"""/* {source}: a {T}-step slampilot policy over {len(params)} spline actions,
 * {k} waypoint(s) of lookahead; written by slampilot {__version__}.
 *
 * Build without floating-point contraction (GCC, Clang: -O3 -ffp-contract=off) to decide exactly
 * as slampilot's Policy.act does.  The data are static: include this header in one file.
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
static void sp_features(const double pose[3], const double waypoints[], double x[SP_FEATURES])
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
static int sp_step_for_remaining(int legs_remaining)
{{
    return legs_remaining <= SP_HORIZON ? SP_HORIZON - legs_remaining : 0;
}}

/* The action (index into sp_action_params) that step `step` chooses at features x: libsvm's
 * one-vs-one vote, ties to the lowest class.  work: SP_WORK doubles.  -1 for a bad step. */
static int sp_decide(int step, const double x[SP_FEATURES], double work[SP_WORK])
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
static int sp_spline(const double pose[3], const double waypoint[2], int action,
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

#endif /* SLAMPILOT_POLICY_H */
""")
    return "".join(parts)
