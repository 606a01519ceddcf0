"""Central finite differences for the Jacobian tests."""

import numpy as np

from slampilot.models.geometry import wrap_angle


def fd_jacobian(f, x, angle_out=(), h=1e-6):
    """Central-difference Jacobian of ``f`` at ``x``; output components in ``angle_out`` are
    differenced modulo 2 pi (wrapped)."""
    x = np.asarray(x, dtype=float)
    y0 = np.atleast_1d(np.asarray(f(x), dtype=float))
    J = np.empty((y0.size, x.size))
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        d = np.atleast_1d(np.asarray(f(x + e), dtype=float) - np.asarray(f(x - e), dtype=float))
        for k in angle_out:
            d[k] = wrap_angle(d[k])
        J[:, i] = d / (2 * h)
    return J
