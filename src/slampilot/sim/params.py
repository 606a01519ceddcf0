"""The leg kernel's parameters, as one typed structure, and the length of its noise streams."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from ..config import Config
from ..errors import ConfigError
from ..models.splines import ActionSet, coefficients, length
from .memory import STEP_KEYS

MAX_LEG_STEPS = 1_000_000
"""The most time steps one leg may take with counter noise (:func:`check_leg_steps`); the
defaults take 417.  With noise tables the memory limit bounds the steps (a leg's tables hold
every step's draws); counter noise needs no tables, and a config whose legs take 8e10 steps
(``robot.dt = 1e-6`` at 1 mm/s) drove one leg without a word until a 60 s limit stopped it."""


class KernelParams(NamedTuple):
    """Everything the compiled leg kernel reads from a config, as plain floats.

    A ``NamedTuple`` so that the kernel (and the torch backend) read named fields; numba passes
    it by value.  Build it with :func:`kernel_params`.
    """

    dtrans: float  #: distance per time step while driving, m (speed * dt)
    max_turn: float  #: turn-rate limit per time step, rad (omega_max * dt)
    look: float  #: follower lookahead along the spline, m
    kp: float  #: P gain of the heading controller
    kd: float  #: D gain of the heading controller
    arrival_radius: float  #: a leg ends when the estimate is this close to its waypoint, m
    step_factor: float  #: step cap factor (see models.follower.step_cap)
    step_margin: float  #: step cap margin, steps
    turn_tol: float  #: the hand controller's turn-in-place tolerance, rad
    max_range: float  #: sensor range, m
    half_fov: float  #: half the sensor's field of view, rad
    range_std: float  #: range noise std, m
    bearing_std: float  #: bearing noise std, rad
    var_range: float  #: range noise variance the filter assumes
    var_bearing: float  #: bearing noise variance the filter assumes
    filter_scale: float  #: multiplier on the filter's motion noise std
    gate: float  #: chi-square gate on re-sightings (inf: none)
    invariant: float  #: 1.0 for the right-invariant update (filter.kind = "inekf"), else 0.0
    sense_at_start: float  #: 1.0: a filter that has not sensed yet does so before moving
    corridor_half: float = 0.0  #: half the corridor width, m; 0.0: corridors not checked
    occlude: float = 0.0  #: 1.0: obstacles hide the landmarks behind them
    min_range: float = 0.0  #: landmarks nearer than this are not measured, m


def kernel_params(cfg: Config) -> KernelParams:
    """The kernel's parameters for a config."""
    r, c, s = cfg.robot, cfg.controller, cfg.sensor
    return KernelParams(
        dtrans=float(r.speed * r.dt), max_turn=float(r.omega_max * r.dt),
        look=float(c.lookahead), kp=float(c.kp), kd=float(c.kd),
        arrival_radius=float(c.arrival_radius), step_factor=float(c.step_factor),
        step_margin=float(c.step_margin), turn_tol=float(np.deg2rad(c.turn_tolerance_deg)),
        max_range=float(s.max_range), half_fov=float(np.deg2rad(s.fov_deg) / 2.0),
        range_std=float(s.range_std), bearing_std=float(s.bearing_std),
        var_range=float(s.range_std**2), var_bearing=float(s.bearing_std**2),
        filter_scale=float(cfg.noise.filter_scale), gate=float(np.inf),
        invariant=1.0 if cfg.filter.kind == "inekf" else 0.0,
        sense_at_start=1.0 if cfg.filter.sense_at_start else 0.0,
        corridor_half=(float(cfg.obstacles.corridor_width / 2.0)
                       if cfg.obstacles.corridor_penalty > 0.0 else 0.0),
        occlude=1.0 if cfg.obstacles.occlusion else 0.0, min_range=float(s.min_range))


@functools.lru_cache(maxsize=64)
def max_steps(cfg: Config) -> int:
    """Length ``M`` of the noise streams of one leg.

    An upper bound of :func:`~slampilot.models.follower.step_cap` over every leg a config can
    drive: the longest action on the longest leg, with room for legs that start up to twice the
    arrival radius beyond ``mdp.max_leg`` (rounded up, plus one).
    """
    params = ActionSet.from_config(cfg.actions).params
    rel = np.linspace(-np.pi, np.pi, 73)
    poses = np.stack([np.zeros_like(rel), np.zeros_like(rel), rel], axis=-1)
    coef = coefficients(poses[:, None, :], np.array([1.0, 0.0]), params[None, :, :])
    ratio = max(float(length(coef).max()), 1.0)
    longest = ratio * (cfg.mdp.max_leg + 2.0 * cfg.controller.arrival_radius)
    c, r = cfg.controller, cfg.robot
    return int(np.ceil(c.step_factor * longest / (r.speed * r.dt))) + c.step_margin + 1


def check_leg_steps(cfg: Config) -> None:
    """Refuse counter-noise legs of more than :data:`MAX_LEG_STEPS` steps (noise tables are
    bounded by the memory limit instead, which names the same keys).

    Raises
    ------
    ConfigError
    """
    steps = max_steps(cfg)
    if cfg.noise.streams == "counter" and steps > MAX_LEG_STEPS:
        raise ConfigError(f"a leg of this config may take {steps:,} time steps, more than "
                          f"{MAX_LEG_STEPS:,}: a larger robot.dt or robot.speed or a shorter "
                          f"mdp.max_leg (the keys that set it: {STEP_KEYS})")


def stream_steps(cfg: Config) -> int:
    """Rows per leg of a trial's noise tables: :func:`max_steps` with ``noise.streams =
    "tables"``, 1 (zeroed placeholders the kernel never reads) with ``"counter"``."""
    return 1 if cfg.noise.streams == "counter" else max_steps(cfg)
