"""A robot log simulated with known noise, to check a noise fit against the truth.

:func:`simulate_log` drives a robot among landmarks with motion noise drawn from exactly the
model :mod:`slampilot.realdata.noisefit` fits (per ``step`` seconds, scaled to each piece of
the log) and Gaussian range-bearing noise, and returns it as a
:class:`~slampilot.realdata.log.RobotLog`; :func:`slampilot.realdata.textlog.write_log` writes
it as a text log for ``slampilot fit-noise log``.  A fit that does not recover the noise of such
a log cannot be trusted on a real one.
"""

from __future__ import annotations

import math

import numpy as np

from .log import RobotLog

#: The noise a simulated log has unless told otherwise (per ``step`` = 0.2 s).
DEFAULT_NOISE = {"trans": 0.3, "rot": 0.3, "trans_from_rot": 0.0, "rot_from_trans": 0.0,
                 "range_std": 0.05, "bearing_std": 0.02}


def pose_within_step(prev: np.ndarray, pose: np.ndarray, share: float, sd, z) -> np.ndarray:
    """Where the robot is at ``share`` (0 to 1) of a step from ``prev`` to ``pose``, given both.

    On the line between them plus a Brownian bridge's deviation, ``sqrt(share (1 - share))``
    times the step's translation and rotation noise ``sd`` (std) times the standard normal
    ``z`` (2,), the translation along ``prev``'s heading: the deviation from the commanded
    motion then has ``share`` of the step's variance, as the fit's model gives a piece of a
    step (on the line alone it would have ``share^2``).
    """
    bt, br = np.asarray(z, dtype=float) * math.sqrt(share * (1.0 - share)) * np.asarray(sd)
    return prev + share * (pose - prev) + np.array([bt * math.cos(prev[2]),
                                                    bt * math.sin(prev[2]), br])


def simulate_log(rng: np.random.Generator, seconds: float = 900.0, noise: dict | None = None,
                 step: float = 0.2, dt: float = 0.05, every: int = 10, robot: int = 1,
                 latency: float = 0.0, n_landmarks: int = 15,
                 jitter: float = 0.0, between_stamps: bool = False) -> RobotLog:
    """A log of a robot driving varying arcs among ``n_landmarks`` landmarks.

    Parameters
    ----------
    rng : numpy.random.Generator
        Every draw: the landmarks (uniform in a 10 m square), the commands, the noise.
    seconds, dt : float
        The log's length and its odometry period (s).
    noise : dict, optional
        ``trans, rot, trans_from_rot, rot_from_trans`` (per ``step`` seconds, as
        ``robot.dt``) and ``range_std, bearing_std``; default :data:`DEFAULT_NOISE`.
    every : int
        Sightings (360 degrees, 0.5 to 4 m) every ``every`` odometry rows.
    latency : float
        Each sighting is stamped this many seconds after it was taken.
    jitter : float
        Each odometry period is ``dt`` times a uniform factor in ``1 +- jitter`` (0: every
        period ``dt``, and no draw for it), so that stamps fall at irregular times as a real
        robot's do and a latency's shift crosses them at irregular points; in [0, 1).
    between_stamps : bool
        Each batch of sightings is taken at a uniform random moment of the odometry period
        before its row (the first batch: at the first stamp), rather than at the row's stamp,
        as a camera on its own clock.  The robot is then where the motion model puts it
        within a step (:func:`pose_within_step`): at share ``f`` of the period, on the line
        between the two rows' true poses plus a Brownian bridge's deviation, so that it is off
        the commanded motion by ``f`` of the step's variance, as in the fit's model (on the
        line alone: ``f^2``, and the fit would find the motion noise too small).  Taken at the
        stamps (the default), every sighting lies on an odometry stamp at the true latency,
        and the fit's likelihood has a kink there that real logs do not have.

    Returns
    -------
    RobotLog
        With the landmarks' true positions, in the robot's start frame (the map's).
    """
    noise = DEFAULT_NOISE if noise is None else noise
    if not 0.0 <= jitter < 1.0:
        raise ValueError(f"simulate_log: jitter must be in [0, 1), got {jitter}")
    n = int(seconds / dt)
    t = 1000.0 + dt * np.arange(n)
    periods = np.full(n, dt)
    # The stamps' and sightings' moments are drawn apart from the rest, so that a log without
    # them keeps its draws.
    moments = np.random.default_rng(rng.integers(2**63)) if jitter > 0.0 or between_stamps \
        else None
    if jitter > 0.0:
        periods = dt * (1.0 + moments.uniform(-jitter, jitter, n))
        t = 1000.0 + np.concatenate([[0.0], np.cumsum(periods[:-1])])
    # Commands change every 5 s: forward speed and turn rate, with a pull back to the middle.
    lms = rng.uniform(-5.0, 5.0, size=(n_landmarks, 2))
    odo = np.empty((n, 3))
    odo[:, 0] = t
    pose = prev = np.zeros(3)
    prev_sd = (0.0, 0.0)  # the last step's translation and rotation noise (std)
    mt, mj, mr, mb = [], [], [], []
    v = w = 0.0
    for k in range(n):
        if k % int(5.0 / dt) == 0:
            v = rng.uniform(0.05, 0.3)
            to_mid = math.atan2(-pose[1], -pose[0]) - pose[2]
            to_mid = (to_mid + math.pi) % (2 * math.pi) - math.pi
            w = float(np.clip(0.5 * to_mid + rng.normal(0, 0.2), -0.5, 0.5)) \
                if np.hypot(pose[0], pose[1]) > 3.0 else rng.uniform(-0.5, 0.5)
        odo[k, 1:] = v, w
        if k % every == 0:
            seen, taken = pose, t[k]
            if between_stamps and k > 0:
                back = moments.uniform()  # this share of the period before row k
                seen = pose_within_step(prev, pose, 1.0 - back, prev_sd, moments.normal(0, 1, 2))
                taken = t[k] - back * periods[k - 1]
            d = lms - seen[:2]
            r = np.hypot(d[:, 0], d[:, 1])
            b = np.arctan2(d[:, 1], d[:, 0]) - seen[2]
            for j in np.nonzero((r > 0.5) & (r < 4.0))[0]:
                mt.append(taken + latency)
                mj.append(j)
                mr.append(r[j] + rng.normal(0, noise["range_std"]))
                mb.append((b[j] + rng.normal(0, noise["bearing_std"]) + math.pi)
                          % (2 * math.pi) - math.pi)
        dtr, drt = v * periods[k], w * periods[k]
        scale = math.sqrt(step / periods[k])
        st = (noise["trans"] * abs(dtr) + noise["trans_from_rot"] * abs(drt)) * scale
        sr = (noise["rot"] * abs(drt) + noise["rot_from_trans"] * abs(dtr)) * scale
        dtr += rng.normal(0, st)
        drt += rng.normal(0, sr)
        prev_sd = (st, sr)
        prev, pose = pose, np.array([pose[0] + dtr * math.cos(pose[2]),
                                     pose[1] + dtr * math.sin(pose[2]), pose[2] + drt])
    return RobotLog(robot=robot, odometry=odo, meas_time=np.array(mt),
                    meas_landmark=np.array(mj, dtype=np.int64), meas_range=np.array(mr),
                    meas_bearing=np.array(mb), landmarks_true=lms,
                    landmarks_true_std=np.zeros((n_landmarks, 2)))
