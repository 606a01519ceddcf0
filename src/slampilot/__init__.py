"""slampilot: learned exploration trajectories that keep an EKF-SLAM map accurate.

The method of Kollar & Roy (ICRA 2006): EKF-SLAM with range-bearing landmarks, cubic-spline
actions followed by a P-D controller, and Policy Search by Dynamic Programming with SVM
one-step policies.
"""

__version__ = "0.1.0"

from ._jitcache import configure as _configure_jit_cache  # noqa: E402

_configure_jit_cache()  # before any module with compiled kernels is imported

from .config import Config, load_config  # noqa: E402

__all__ = ["Config", "load_config", "__version__"]
