"""Trials to drive, with their noise fixed up front (common random numbers).

All noise comes from standard-normal streams owned by a :class:`Scenarios` set, in one of two
layouts (``noise.streams``):

* ``"tables"`` (the default): pre-drawn tables; for scenario ``s`` and leg ``l``,
  ``eps_motion[s, l, k]`` drives the motion noise of time step ``k`` and
  ``eps_meas[s, l, k, j]`` the measurement of landmark ``j`` at that step;
* ``"counter"``: one key per scenario, ``noise_keys[s]``, from which the kernel computes the
  normals of each (leg, step, landmark) when it needs them (:mod:`slampilot.sim.counter_noise`);
  the tables are then one-row placeholders, and the world (landmarks, start, waypoints, true
  start) comes from the trial's key too, in one compiled call for many trials.

Every controller driven on the same scenario sees the same landmarks and the same noise either
way, so differences between them are the controllers'.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..checks import is_integer
from ..config import MAX_SEED, Config
from ..errors import ArgumentError, ConfigError, SlampilotError
from ..models.geometry import wrap_angle
from ..models.obstacles import WALL_STEP_FACTOR, read_obstacle_file, sample_discs
from ..models.world import (MAX_TRIES, fixed_layout, no_waypoint_error, sample_landmarks,
                            sample_pose, sample_waypoints)
from . import memory
from .arrays import check_rows
from .counter_noise import MAX_LANDMARKS, MAX_WAYPOINTS, draw_key, fill_worlds, tables
from .params import max_steps, stream_steps


def check_seed(seed) -> None:
    """Refuse a seed that is not a non-negative integer or a list of them (``SeedSequence``
    takes no other), or that is more than one 32-bit word (:data:`slampilot.config.MAX_SEED`).

    Raises
    ------
    ArgumentError
        For the parameter ``seed``.
    """
    if isinstance(seed, (np.random.SeedSequence, np.random.Generator)):
        return
    for s in (seed if isinstance(seed, (list, tuple)) and seed else [seed]):
        if not is_integer(s):
            raise ArgumentError("seed", f"must be an integer >= 0, got {seed!r}")
        if s < 0:
            raise ArgumentError("seed", f"must be >= 0, got {int(s)}")
        if s > MAX_SEED:  # one 32-bit word: a longer one would alias a list of smaller seeds
            raise ArgumentError("seed", f"must be at most {MAX_SEED} (2**32 - 1), got {int(s)}")


def trial_seed(seed: int, n_landmarks: int, i: int) -> np.random.SeedSequence:
    """The seed of evaluation trial ``i`` over ``n_landmarks`` landmarks (what
    :func:`slampilot.evaluation.comparison.evaluation_scenarios` draws it from; the Gymnasium
    environments draw their episodes the same way)."""
    return np.random.SeedSequence([int(seed), 0xE7A1, int(n_landmarks)], spawn_key=(int(i),))


def check_sizes(count, legs, extra_waypoints, n_landmarks) -> None:
    """Refuse sizes of a set of scenarios that are not integers, or out of range: ``count >=
    0``, ``legs >= 1``, ``extra_waypoints >= 0``, ``n_landmarks >= 0``.

    Raises
    ------
    ArgumentError
        Naming the parameter.
    """
    for name, value, low in (("count", count, 0), ("legs", legs, 1),
                             ("extra_waypoints", extra_waypoints, 0),
                             ("n_landmarks", n_landmarks, 0)):
        if not is_integer(value):
            raise ArgumentError(name, f"must be an integer, got {value!r}")
        if value < low:
            raise ArgumentError(name, f"must be >= {low}, got {int(value)}")


def check_noise_memory(cfg: Config, count: int, legs: int, n_landmarks: int,
                       extra: int = 0) -> None:
    """Refuse noise streams for ``count`` trials (and ``extra`` trials' worth of temporaries)
    that would exceed the memory limit (:mod:`slampilot.sim.memory`)."""
    M = stream_steps(cfg)
    memory.check(memory.noise_bytes(count + extra, legs, M, n_landmarks),
                 f"the noise streams of {count} trial(s) x {legs} leg(s) x {M} steps x "
                 f"{n_landmarks} landmark(s)",
                 f"{memory.STEP_KEYS}, the landmark count or the number of trials")


@dataclass
class Scenarios:
    """Trials to drive: landmarks, start poses, waypoints and the noise streams of every leg.

    Attributes
    ----------
    landmarks : (S, N, 2)
    start : (S, 3)
        The start pose estimate (the filter's prior mean).
    waypoints : (S, K, 2)
        ``K >= legs``: leg ``l`` drives to waypoint ``l``; later ones are the lookahead.
    eps_motion : (S, legs, M, 2)
    eps_meas : (S, legs, M, N, 2)
        The tables of standard normals (``M = max_steps``), or placeholders with ``M = 1``
        under counter noise.
    start_true : (S, 3)
        The true start pose, drawn from the filter's prior N(start, P0) (SPEC: "the true start
        pose of a trial is drawn from the filter's prior"); shared by every controller.
    obstacles : (S, K, 3)
        Disc obstacles ``(x, y, r)`` of every world (``K = 0``: none, the default); see
        :mod:`slampilot.models.obstacles`.
    noise_keys : (S,) uint64 or None
        Each scenario's key under counter noise (``noise.streams = "counter"``); None with
        tables.
    """

    landmarks: np.ndarray
    start: np.ndarray
    waypoints: np.ndarray
    eps_motion: np.ndarray
    eps_meas: np.ndarray
    start_true: np.ndarray
    obstacles: np.ndarray | None = None
    noise_keys: np.ndarray | None = None

    def __post_init__(self):
        if self.obstacles is None:
            self.obstacles = np.zeros((len(self.start), 0, 3))

    @property
    def counter(self) -> bool:
        """Whether the noise is counter-based (keys) rather than tables."""
        return self.noise_keys is not None

    def check(self) -> None:
        """Refuse fields whose shapes or types disagree (a user may edit them): the compiled
        kernel indexes them without bounds checks, so a mismatch would read or write past
        an array instead of failing.  The world's values (starts, landmarks, waypoints,
        obstacles) must also be finite, and every radius > 0.

        Raises
        ------
        SlampilotError
            Naming the field and the shape expected.
        """
        S = len(self.start)
        N = self.landmarks.shape[1] if self.landmarks.ndim == 3 else -1
        L = self.eps_motion.shape[1] if self.eps_motion.ndim == 4 else -1
        M = self.eps_motion.shape[2] if self.eps_motion.ndim == 4 else -1
        K = self.waypoints.shape[1] if self.waypoints.ndim == 3 else -1
        expect = {"start": (S, 3), "start_true": (S, 3), "landmarks": (S, N, 2),
                  "waypoints": (S, max(K, L), 2), "eps_motion": (S, L, M, 2),
                  "eps_meas": (S, L, M, N, 2),
                  "obstacles": (S, self.obstacles.shape[1] if self.obstacles.ndim == 3 else -1,
                                3)}
        if self.noise_keys is not None:
            expect["noise_keys"] = (S,)
        if M == 0 or L == 0:
            raise SlampilotError(f"scenarios: the noise streams need at least one leg and one "
                                 f"row, got {L} leg(s) of {M} row(s)")
        for name, shape in expect.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.shape != shape or min(shape) < 0:
                got = arr.shape if isinstance(arr, np.ndarray) else type(arr).__name__
                raise SlampilotError(f"scenarios: {name} has shape {got}, expected {shape} "
                                     f"(S = {S} scenarios, N = landmarks, legs, M >= 1 noise "
                                     f"rows, at least as many waypoints as legs)")
            want = np.uint64 if name == "noise_keys" else np.float64
            if arr.dtype != want:
                raise SlampilotError(f"scenarios: {name} has dtype {arr.dtype}, expected "
                                     f"{np.dtype(want)}")
        # The world's values, not only its shapes: a NaN landmark, start, waypoint or disc is
        # never what a caller meant, and the kernel would drive it without a word (a NaN disc
        # is no obstacle).  The noise tables are left out: they are most of the bytes, and
        # testing every draw would cost a measurable share of a chunk's legs.
        for name in ("start", "start_true", "landmarks", "waypoints", "obstacles"):
            if not np.isfinite(getattr(self, name)).all():
                raise SlampilotError(f"scenarios: {name} holds values that are not finite")
        if self.obstacles.size and not (self.obstacles[..., 2] > 0.0).all():
            raise SlampilotError("scenarios: every obstacle's radius must be > 0")

    def __len__(self) -> int:
        return len(self.start)

    @property
    def legs(self) -> int:
        return self.eps_motion.shape[1]

    @classmethod
    def sample(cls, cfg: Config, seed, count: int, legs: int, extra_waypoints: int = 0,
               n_landmarks: int | None = None) -> "Scenarios":
        """Draw ``count`` scenarios; scenario ``i`` depends only on ``seed`` and ``i``.

        Parameters
        ----------
        seed : int, numpy.random.SeedSequence or numpy.random.Generator
            Each scenario gets its own child stream, so a scenario does not depend on how many
            others are drawn with it.
        legs : int
            Legs with noise streams.
        extra_waypoints : int
            Waypoints beyond ``legs`` (the lookahead of the last leg).
        n_landmarks : int, optional
            Landmarks per world (default ``world.landmarks``).

        Examples
        --------
        >>> from slampilot import Config, Scenarios
        >>> sc = Scenarios.sample(Config(), seed=1, count=4, legs=2)
        >>> len(sc), sc.legs, sc.landmarks.shape
        (4, 2, (4, 15, 2))
        """
        check_seed(seed)
        N = cfg.world.landmarks if n_landmarks is None else n_landmarks
        check_sizes(count, legs, extra_waypoints, N)
        # Before the children are spawned: 10**12 of them would take hours, not one error.
        check_noise_memory(cfg, count, legs, N)
        if isinstance(seed, np.random.Generator):
            children = seed.spawn(count)
        else:
            ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
            children = [np.random.default_rng(c) for c in ss.spawn(count)]
        return cls.from_generators(cfg, children, legs, extra_waypoints, n_landmarks)

    @classmethod
    def from_generators(cls, cfg: Config, rngs, legs: int, extra_waypoints: int = 0,
                        n_landmarks: int | None = None) -> "Scenarios":
        """One scenario per generator in ``rngs``, each drawn from its own generator only."""
        N = cfg.world.landmarks if n_landmarks is None else n_landmarks
        S = len(rngs)
        check_sizes(S, legs, extra_waypoints, N)
        if cfg.noise.streams == "counter":
            # The trial's key is its generator's first draw; everything else comes from it.
            return cls.from_keys(cfg, np.array([draw_key(r) for r in rngs], dtype=np.uint64),
                                 legs, extra_waypoints, N)
        # One trial's draw is a temporary before it is copied in.
        check_noise_memory(cfg, S, legs, N, extra=min(S, 1))
        out = cls.empty(cfg, S, legs, extra_waypoints, N)
        for i, rng in enumerate(rngs):
            out.draw(cfg, i, rng)
        out.draw_obstacles(cfg, rngs)
        return out

    @classmethod
    def from_keys(cls, cfg: Config, keys, legs: int, extra_waypoints: int = 0,
                  n_landmarks: int | None = None) -> "Scenarios":
        """One counter-noise scenario per key (``noise.streams = "counter"``): its world from
        the key (:func:`~slampilot.sim.counter_noise.fill_worlds`), its noise key the key
        itself, its obstacles (``obstacles.count`` or ``obstacles.file``) from a generator
        seeded with the key.

        Parameters
        ----------
        keys : (S,) uint64
            E.g. :func:`~slampilot.sim.counter_noise.trial_keys` for evaluation trials.
        """
        if cfg.noise.streams != "counter":
            raise ConfigError("Scenarios.from_keys: needs noise.streams = \"counter\"")
        N = cfg.world.landmarks if n_landmarks is None else n_landmarks
        keys = np.ascontiguousarray(keys, dtype=np.uint64).ravel()
        check_sizes(len(keys), legs, extra_waypoints, N)
        check_noise_memory(cfg, len(keys), legs, N)
        out = cls.empty(cfg, len(keys), legs, extra_waypoints, N)
        out.fill_from_keys(cfg, np.arange(len(keys)), keys)
        out.draw_obstacles(cfg, obstacle_generators(cfg, keys))
        return out

    def draw_obstacles(self, cfg: Config, rngs) -> None:
        """The worlds' obstacles from the generators ``rngs`` (one per scenario, after every
        other draw of the scenario): see :func:`world_obstacles`."""
        self.obstacles = world_obstacles(cfg, rngs, self.landmarks, self.start, self.start_true)

    def fill_from_keys(self, cfg: Config, rows, keys) -> None:
        """Make scenarios ``rows`` the counter trials of ``keys`` in place: their worlds from
        the keys, and the keys as their noise keys (obstacles are not redrawn)."""
        if self.noise_keys is None:
            raise ConfigError("Scenarios.fill_from_keys: these scenarios have noise tables")
        if self.landmarks.shape[1] > MAX_LANDMARKS or self.waypoints.shape[1] > MAX_WAYPOINTS:
            raise ConfigError(f"noise.streams = \"counter\": at most {MAX_LANDMARKS} landmarks "
                              f"and {MAX_WAYPOINTS} waypoints a trial")
        rows = np.asarray(rows, dtype=np.int64)
        m = cfg.mdp
        bad = fill_worlds(keys, rows, cfg.world.size, m.min_leg, m.max_leg,
                          m.initial_pose_std, self.landmarks, self.start, self.waypoints,
                          self.start_true)
        if bad >= 0:
            raise no_waypoint_error(m.min_leg, m.max_leg, cfg.world.size, "the one before")
        if cfg.world.landmark_file:  # the key's landmarks replaced, its other draws kept
            self.landmarks[rows] = fixed_layout(cfg.world.landmark_file, cfg.world.size,
                                                self.landmarks.shape[1])
        self.noise_keys[rows] = keys

    @classmethod
    def empty(cls, cfg: Config, count: int, legs: int, extra_waypoints: int,
              n_landmarks: int) -> "Scenarios":
        """Room for ``count`` scenarios (uninitialised; fill each with :meth:`draw`)."""
        M = stream_steps(cfg)
        S, N = int(count), int(n_landmarks)
        keys = np.zeros(S, dtype=np.uint64) if cfg.noise.streams == "counter" else None
        # Counter noise: the kernel never reads the (zeroed) one-row placeholders.
        make = np.zeros if keys is not None else np.empty
        return cls(np.empty((S, N, 2)), np.empty((S, 3)), np.empty((S, legs + extra_waypoints, 2)),
                   make((S, legs, M, 2)), make((S, legs, M, N, 2)), np.empty((S, 3)),
                   noise_keys=keys)

    def draw(self, cfg: Config, i: int, rng: np.random.Generator) -> None:
        """Draw scenario ``i`` in place from ``rng`` alone (the order of the draws is part of
        every seeded result: landmarks, start, waypoints, noise (the tables' motion, then
        measurement normals, or the counter key), true start).

        Under counter noise the trial's key is ``rng``'s first draw and the rest comes from the
        key (:meth:`fill_from_keys`)."""
        if self.noise_keys is not None:
            self.fill_from_keys(cfg, [i], np.array([draw_key(rng)], dtype=np.uint64))
            return
        W = cfg.world.size
        self.landmarks[i] = sample_landmarks(rng, self.landmarks.shape[1], W)
        if cfg.world.landmark_file:  # drawn all the same: every later draw is as without it
            self.landmarks[i] = fixed_layout(cfg.world.landmark_file, W, self.landmarks.shape[1])
        self.start[i] = sample_pose(rng, W)
        self.waypoints[i] = sample_waypoints(rng, self.start[i], self.waypoints.shape[1],
                                             cfg.mdp.min_leg, cfg.mdp.max_leg, W)
        self.redraw_noise(i, rng)
        # Drawn last, so that every draw before it is the same as without it.
        self.start_true[i] = sample_true_start(rng, self.start[i], cfg.mdp.initial_pose_std)

    def redraw_noise(self, i: int, rng: np.random.Generator) -> None:
        """New noise for scenario ``i`` from ``rng``: its tables drawn again, or a new key."""
        if self.noise_keys is not None:
            self.noise_keys[i] = draw_key(rng)
            return
        # Straight into the streams: the same numbers as a fresh array of that shape, without
        # the temporary and its copy (the noise is most of the cost of a scenario).
        rng.standard_normal(out=self.eps_motion[i])
        rng.standard_normal(out=self.eps_meas[i])

    def as_tables(self, cfg: Config) -> "Scenarios":
        """These scenarios with the tables layout: under counter noise, copies whose tables
        hold the numbers the kernel computes from the keys (for the backends that read tables);
        with tables, ``self``."""
        if self.noise_keys is None:
            return self
        M, N = max_steps(cfg), self.landmarks.shape[1]
        memory.check(memory.noise_bytes(len(self), self.legs, M, N),
                     f"the counter noise of {len(self)} trial(s) x {self.legs} leg(s) x {M} steps "
                     f"x {N} landmark(s) as tables",
                     f"{memory.STEP_KEYS}, the landmark count or the number of trials")
        eps_motion, eps_meas = tables(self.noise_keys, self.legs, M, N)
        return Scenarios(self.landmarks.copy(), self.start.copy(), self.waypoints.copy(),
                         eps_motion, eps_meas, self.start_true.copy(), self.obstacles.copy())

    def subset(self, idx) -> "Scenarios":
        """The scenarios ``idx`` (copies; repeats allowed)."""
        idx = check_rows(idx, len(self), "subset")
        M, N = self.eps_meas.shape[2], self.eps_meas.shape[3]
        memory.check(memory.noise_bytes(idx.size, self.legs, M, N),
                     f"copies of the noise streams of {idx.size} trial(s) x {self.legs} leg(s) x "
                     f"{M} steps x {N} landmark(s)",
                     f"{memory.STEP_KEYS}, the landmark count or the number of trials")
        return Scenarios(self.landmarks[idx], self.start[idx], self.waypoints[idx],
                         self.eps_motion[idx], self.eps_meas[idx], self.start_true[idx],
                         self.obstacles[idx],
                         None if self.noise_keys is None else self.noise_keys[idx])


def thinnest_wall(cfg: Config) -> float:
    """The thinnest wall an obstacle file may hold for this robot, m: no true step may cross
    one (:data:`~slampilot.models.obstacles.WALL_STEP_FACTOR` steps)."""
    return WALL_STEP_FACTOR * cfg.robot.speed * cfg.robot.dt


def check_world_files(cfg: Config) -> None:
    """Read the config's landmark and obstacle files now, so that a bad one is reported before
    any work (they are otherwise read when worlds are made, e.g. in a training run's workers).

    Raises
    ------
    DataError, ConfigError
        As :func:`~slampilot.models.world.fixed_layout` and
        :func:`~slampilot.models.obstacles.read_obstacle_file`.
    """
    if cfg.world.landmark_file:
        fixed_layout(cfg.world.landmark_file, cfg.world.size, cfg.world.landmarks)
    if cfg.obstacles.file:
        read_obstacle_file(cfg.obstacles.file, cfg.world.size, thinnest_wall(cfg))


def world_files_digest(cfg: Config) -> str:
    """SHA-256 (hex) of what the config's landmark and obstacle files hold, as read (the
    layout and the discs, walls included); of nothing without files.  A config names its files
    by path only, so this is what tells a run that a file changed under the same name.

    Raises
    ------
    DataError, ConfigError
        As :func:`check_world_files`.
    """
    h = hashlib.sha256()
    if cfg.world.landmark_file:
        h.update(b"landmarks")
        h.update(np.ascontiguousarray(fixed_layout(cfg.world.landmark_file, cfg.world.size,
                                                   cfg.world.landmarks), "<f8").tobytes())
    if cfg.obstacles.file:
        h.update(b"obstacles")
        h.update(np.ascontiguousarray(read_obstacle_file(cfg.obstacles.file, cfg.world.size,
                                                         thinnest_wall(cfg)), "<f8").tobytes())
    return h.hexdigest()


def obstacle_generators(cfg: Config, keys) -> list:
    """The generators a counter trial's obstacles come from: one seeded with each key (none
    made when the config has no obstacles)."""
    if not cfg.obstacles.file and cfg.obstacles.count == 0:
        return [None] * len(keys)
    return [np.random.default_rng(int(k)) for k in keys]


def sample_true_start(rng: np.random.Generator, start, std) -> np.ndarray:
    """A true pose drawn from N(start, diag(std^2)), heading wrapped; shape (3,)."""
    true = np.asarray(start, dtype=np.float64) + np.asarray(std) * rng.standard_normal(3)
    true[2] = wrap_angle(true[2])
    return true


def world_obstacles(cfg: Config, rngs, landmarks, start, start_true) -> np.ndarray:
    """The obstacles of every world, (S, K, 3): none (``obstacles.count = 0`` and no file), the
    discs of ``obstacles.file`` (the same in every world), or ``obstacles.count`` discs sampled
    from each world's generator after all its other draws (so that a world's landmarks, start,
    waypoints and noise are the same with obstacles as without).

    With a file, a start pose within ``obstacles.clearance`` of a disc is drawn again (and its
    true pose with it) from the world's generator.
    """
    o, W = cfg.obstacles, cfg.world.size
    S = len(rngs)
    if not o.file and o.count == 0:
        return np.zeros((S, 0, 3))
    if o.file:
        discs = read_obstacle_file(o.file, W, thinnest_wall(cfg))
        for i, rng in enumerate(rngs):
            for _ in range(MAX_TRIES):
                gap = np.hypot(*(discs[:, :2] - start[i, :2]).T) - discs[:, 2]
                if not len(discs) or gap.min() >= o.clearance:
                    break
                start[i] = sample_pose(rng, W)
                redrawn = sample_true_start(rng, start[i], cfg.mdp.initial_pose_std)
                start_true[i] = redrawn
            else:
                raise ConfigError(f"config: no start pose clear of the obstacles of {o.file} "
                                  f"after {MAX_TRIES} draws; lower obstacles.clearance")
        return np.ascontiguousarray(np.broadcast_to(discs, (S,) + discs.shape))
    out = np.empty((S, o.count, 3))
    for i, rng in enumerate(rngs):
        keep = np.concatenate([landmarks[i], start[i, None, :2], start_true[i, None, :2]])
        out[i] = sample_discs(rng, o.count, W, o.min_radius, o.max_radius, keep, o.clearance)
    return out
