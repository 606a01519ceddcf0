"""The models of the method: geometry, motion, sensor, world, splines, features, EKF-SLAM.

Everything here is a pure function of its inputs (or a small frozen value); nothing drives a
robot.  The compiled leg simulator (:mod:`slampilot.sim`) is built from these pieces.

=================  ===========================================================================
``geometry``       angle wrapping, robot frames
``motion``         the odometry motion model (paper eqs. 5-9), four-coefficient form, bias
``sensor``         range-bearing sensor with range and field of view, inverse model, Jacobians
``world``          the square world: landmark, start-pose and waypoint sampling
``splines``        the cubic-spline action family (eqs. 2-4)
``follower``       the P-D spline follower and the hand controller's turn-then-drive maths
``features``       the learner's features of a decision state
``ekf``            EKF-SLAM as compiled kernels over arrays, and the one-filter ``EKFSLAM``
``metrics``        the judging metrics and the uncertainty a reward measures
``reference``      plain NumPy reference of the filter and of one leg (for tests and benchmarks)
=================  ===========================================================================
"""

from .ekf import EKFSLAM, default_pose_cov, filter_from_config
from .features import features
from .motion import OdometryModel
from .sensor import RangeBearingSensor
from .splines import ActionSet

__all__ = ["ActionSet", "EKFSLAM", "OdometryModel", "RangeBearingSensor", "default_pose_cov",
           "features", "filter_from_config"]
