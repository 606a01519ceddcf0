"""Configuration: one TOML file, sections and keys as in the specification.

Every default of the model lives here.  A config is loaded with :func:`load_config`, which
applies ``--set key=value`` overrides and validates every value; any problem raises
:class:`~slampilot.errors.ConfigError` with a one-line message that names the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from .errors import ConfigError


@dataclass(frozen=True)
class WorldConfig:
    size: float = 35.0  # side of the square world, m
    landmarks: int = 15
    # A landmark file (models/world.py: one "x y" per line): the same landmarks in every world
    # instead of uniform draws; it must hold `landmarks` of them.
    landmark_file: str = ""


@dataclass(frozen=True)
class RobotConfig:
    speed: float = 1.0  # forward speed while driving, m/s
    dt: float = 0.2  # control period, s
    omega_max: float = 2.0  # turn-rate limit, rad/s


@dataclass(frozen=True)
class NoiseConfig:
    # Std of the executed increment, proportional to the commanded one (paper eqs. 5-6).
    trans: float = 0.05
    rot: float = 0.2
    # The general four-coefficient odometry model: translation noise from rotation and vice versa.
    trans_from_rot: float = 0.0  # m of translation std per rad of commanded rotation
    rot_from_trans: float = 0.0  # rad of rotation std per m of commanded translation
    # Systematic bias: executed = commanded * (1 + bias) before noise.
    trans_bias: float = 0.0
    rot_bias: float = 0.0
    # The filter assumes noise std scaled by this factor (1.0: the true model).
    filter_scale: float = 1.0
    # Where the standard normals come from: "tables" pre-drawn per trial (every seeded figure
    # of the project), or "counter", computed by the kernel from one key per trial when a leg
    # needs them (slampilot.sim.counter_noise: the same statistics, much less work and memory).
    streams: str = "tables"


@dataclass(frozen=True)
class SensorConfig:
    max_range: float = 10.0
    # Landmarks nearer than this are not measured (a camera's or a lidar's blind zone; 0: none).
    min_range: float = 0.0
    fov_deg: float = 360.0
    range_std: float = 0.1
    bearing_std: float = 0.02
    # Seconds by which a real sensor's recorded reading times lag the moment each reading was
    # taken (a camera that stamps an image when its processing ends).  The replay of a log
    # places each reading that long before its stamp; the simulated sensor reads at once, so the
    # simulator, training and evaluation ignore it.  `slampilot fit-noise` estimates it.
    latency: float = 0.0


@dataclass(frozen=True)
class ControllerConfig:
    lookahead: float = 1.0  # m ahead of the closest spline point
    kp: float = 1.0
    kd: float = 0.2
    arrival_radius: float = 0.5
    step_factor: float = 3.0  # a leg fails after step_factor * length / (v dt) + step_margin steps
    step_margin: int = 20
    # The hand controller turns in place until its heading error is below this, then drives.
    turn_tolerance_deg: float = 1.0


@dataclass(frozen=True)
class ActionsConfig:
    # Start tangent magnitude, as a multiple of the straight-line distance L (the paper's m0).
    start_tangent: tuple[float, ...] = (0.25, 0.5, 1.0, 1.5, 2.0)
    # Arrival heading relative to the bearing of the straight line, degrees.
    heading_offsets_deg: tuple[float, ...] = (-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0)
    # Arrival tangent magnitude, as a multiple of L (the paper's m1 of eq. 4, not PSDP's m1).
    arrival_tangent: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class FilterConfig:
    # The EKF update: "inekf" (right-invariant, consistent on this project's legs) or "ekf"
    # (the textbook update); see docs/consistency.md.
    kind: str = "inekf"
    # A fresh filter takes one measurement from its start pose before the first command.
    sense_at_start: bool = True


# The leg reward's uncertainty measures (slampilot.models.metrics.uncertainty).
REWARDS = ("trace", "logdet", "map_trace", "map_uncertainty", "true_error")


@dataclass(frozen=True)
class MdpConfig:
    lookahead: int = 0  # waypoints in the state; 0 means "the policy horizon"
    min_leg: float = 7.0
    max_leg: float = 15.0
    reward: str = "trace"  # trace | logdet | map_trace | map_uncertainty | true_error
    failure_penalty: float = 10.0  # subtracted from the reward of a failed leg
    initial_pose_std: tuple[float, float, float] = (0.05, 0.05, 0.02)


@dataclass(frozen=True)
class PsdpConfig:
    horizon: int = 1
    m1: int = 1000
    m2: int = 1
    chunk: int = 25  # start states per unit of work (checkpoint granularity)
    # Where step t >= 2 starts: "fresh" (the paper: a fresh filter and an empty map) or
    # "hand_rollin" (after driving legs 1 .. t-1 with the hand controller, so the filter has
    # mapped and the robot arrives with a real heading: the states pi_t meets).
    start_states: str = "hand_rollin"
    # Labels from the roll-out values: "argmax" (the paper), "smoothed" (argmax of the values
    # averaged over the smooth_k nearest start states in feature space) or "regret_weighted"
    # (argmax, each sample weighted by its best value minus its mean value).
    labels: str = "argmax"
    smooth_k: int = 50
    # Roll-outs after the first also draw new landmarks (the features cannot see them, so a
    # state's value should average over them).
    resample_landmarks: bool = False


@dataclass(frozen=True)
class SvmConfig:
    C: float = 5.0
    gamma: float = 0.2


@dataclass(frozen=True)
class EvalConfig:
    trials: int = 300
    legs: int = 0  # 0 means "the policy horizon"
    landmarks: tuple[int, ...] = (5, 10, 15, 20, 25, 30)


@dataclass(frozen=True)
class ObstaclesConfig:
    # Discs sampled per world (0: an empty world, the paper's setting), radius U[min, max] m,
    # each at least `clearance` m from every landmark and the start pose.
    count: int = 0
    min_radius: float = 0.5
    max_radius: float = 2.0
    clearance: float = 1.0
    # An obstacle file (models/obstacles.py: one "x y r" per line) used instead of sampling.
    file: str = ""
    # Landmarks behind an obstacle are not measured (line of sight).
    occlusion: bool = False
    # The corridor of a leg (paper sec. IV-D): width w around the straight segment from the
    # leg's start to its waypoint; leaving it (the estimate's distance > w / 2) costs
    # corridor_penalty.  The kernel checks it only when the penalty is > 0 or an exploration
    # counts exits.
    corridor_width: float = 3.0
    corridor_penalty: float = 0.0
    # Subtracted from the reward of a leg whose true path runs into an obstacle.
    collision_penalty: float = 0.0


@dataclass(frozen=True)
class ExploreConfig:
    cell: float = 0.5  # side of a coverage-grid cell, m
    waypoints: int = 0  # waypoints planned ahead (k); 0 means the config's lookahead
    coverage_goal: float = 0.99  # exploration stops at this coverage of the free cells
    min_step: float = 2.0  # a planned waypoint is at least this far from the one before, m
    max_legs: int = 60  # legs of one exploration at most (its noise streams)
    landmark_weight: float = 100.0  # infogain: m^2 of area worth one m^2 of landmark variance
    travel_offset: float = 2.0  # infogain: score = gain / (distance + travel_offset)
    min_gain: float = 10.0  # infogain: a corridor that shows less new area (m^2) is not one
    rings: int = 4  # infogain: candidate rings between mdp.min_leg and mdp.max_leg
    directions: int = 24  # infogain: candidates per ring
    min_frontier: int = 3  # frontier cells in a region the frontier planner considers
    # A spline action is not driven when its path from the leg's start estimate comes nearer
    # to a mapped obstacle than action_clearance + clearance_sigmas x sigma (sigma: the
    # estimate's largest position standard deviation), or than the hand action's path does
    # when that is less; the controller's best allowed action is (the hand action when none
    # is).  exploration/screening.py.
    screen_actions: bool = True
    action_clearance: float = 0.3  # m
    clearance_sigmas: float = 1.0
    # Which path is screened: "driven", the path the follower drives along the spline in the
    # filter's noiseless model (its turn-rate limit included: a spline that doubles back is
    # driven as a loop); "nominal", the spline curve itself, with the corridor's centre line
    # for the hand action (the behaviour before; docs/exploration.md measures both).
    screen_path: str = "driven"
    # Where the map keeps a found obstacle: "latest", where the estimate put it when the robot
    # last had it in range (every leg maps the obstacles it passes again); "first", where the
    # estimate put it when first found, mapped again after a bump.
    obstacle_view: str = "latest"
    # A leg stops (and the plan is made again) after a step whose estimate moved more than
    # this beyond the robot's own step (a re-observation that corrected a drifted estimate);
    # m, 0: never.  With the latest view, a third of the collisions of the first view without
    # cuts (docs/exploration.md).
    stop_jump: float = 1.0


OBSTACLE_VIEWS = ("latest", "first")
SCREEN_PATHS = ("driven", "nominal")


MAX_LATENCY_S = 5.0
"""The largest ``sensor.latency`` either way: beyond it the clocks disagree, not a delay."""

MAX_OBSTACLES = 1000
"""The most discs a world holds (``obstacles.count``, or an obstacle file)."""

MAX_PANELS = 4
"""The most maps an animation draws side by side (``drive --versus``, ``explore --compare
--animate``): the writer holds every frame, and wider frames leave fewer of them."""

MAX_WORLDS = 100_000
"""The most worlds of one exploration comparison (``explore --compare --worlds``): every
world's timelines are kept for the report, so the memory grows with the count (and a million
worlds take days)."""

OPTIONAL_SECTIONS = ("obstacles", "explore")
"""Sections left out of :meth:`Config.to_dict` while they hold their defaults, so that a config
without obstacles is stored (in policy files, checkpoints and reports) exactly as before they
existed."""

OPTIONAL_KEYS = {"world": {"landmark_file": ""}, "sensor": {"min_range": 0.0, "latency": 0.0}}
"""Keys left out of :meth:`Config.to_dict` while they hold these defaults, for the same reason."""


@dataclass(frozen=True)
class Config:
    world: WorldConfig = field(default_factory=WorldConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    actions: ActionsConfig = field(default_factory=ActionsConfig)
    mdp: MdpConfig = field(default_factory=MdpConfig)
    psdp: PsdpConfig = field(default_factory=PsdpConfig)
    svm: SvmConfig = field(default_factory=SvmConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    obstacles: ObstaclesConfig = field(default_factory=ObstaclesConfig)
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    seed: int = 0

    # -- derived values -------------------------------------------------------------------------
    @property
    def lookahead(self) -> int:
        """Waypoints in the decision state (``mdp.lookahead``, or the horizon when 0)."""
        return self.mdp.lookahead or self.psdp.horizon

    @property
    def n_actions(self) -> int:
        a = self.actions
        return len(a.start_tangent) * len(a.heading_offsets_deg) * len(a.arrival_tangent)

    # -- conversion -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if dataclasses.is_dataclass(value):
                if f.name in OPTIONAL_SECTIONS and value == type(value)():
                    continue
                skip = OPTIONAL_KEYS.get(f.name, {})
                out[f.name] = {k: _plain(v) for k, v in dataclasses.asdict(value).items()
                               if not (k in skip and v == skip[k])}
            else:
                out[f.name] = _plain(value)
        return out

    def to_toml(self) -> str:
        d = self.to_dict()
        lines = [f"seed = {toml_value(d.pop('seed'))}"]
        for section, values in d.items():
            lines.append("")
            lines.append(f"[{section}]")
            for key, value in values.items():
                lines.append(f"{key} = {toml_value(value)}")
        return "\n".join(lines) + "\n"

    def replace(self, **changes: Any) -> "Config":
        """A validated copy with some values changed.

        Each keyword is a section name with a dict of its keys' new values (or a whole section
        object), or ``seed``.  Values are Python values, checked like a TOML file's.

        Examples
        --------
        >>> from slampilot import Config
        >>> cfg = Config().replace(psdp={"m1": 400, "horizon": 4}, seed=3)
        >>> cfg.psdp.m1, cfg.psdp.horizon, cfg.seed, cfg.lookahead
        (400, 4, 3, 4)
        >>> Config().replace(psdp={"m1": 0})
        Traceback (most recent call last):
        ...
        slampilot.errors.ConfigError: config: psdp.m1 must be >= 1, got 0
        """
        tree = self.to_dict()
        for name, value in changes.items():
            if name == "seed":
                tree["seed"] = value
                continue
            if name not in _SECTIONS:
                raise ConfigError(f"config: unknown section {name!r}")
            if dataclasses.is_dataclass(value):
                value = {k: _plain(v) for k, v in dataclasses.asdict(value).items()}
            if not isinstance(value, dict):
                raise ConfigError(f"config: {name} must be given as a dict of its keys")
            tree[name] = {**tree.get(name, {}), **value}
        return config_from_dict(tree)

    def with_overrides(self, overrides: Iterable[str]) -> "Config":
        """A copy with ``key=value`` overrides applied (dotted keys, values as TOML text, as
        ``--set`` takes them)."""
        return config_from_dict(self.to_dict(), overrides)


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
                 "\r": "\\r"}


def _toml_char(ch: str) -> str:
    """``ch`` inside a TOML basic string: other control characters as ``\\uXXXX`` (TOML
    allows none of them raw), a lone surrogate (a file name that is not UTF-8) as U+FFFD."""
    code = ord(ch)
    if code < 0x20 or code == 0x7F:
        return f"\\u{code:04x}"
    return "\ufffd" if 0xD800 <= code <= 0xDFFF else ch


def toml_value(value: Any) -> str:
    """One value as TOML writes it: booleans, strings (escaped), floats (``repr``, so they read
    back exactly, NumPy's included), lists; anything else as ``str``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + "".join(_TOML_ESCAPES.get(ch) or _toml_char(ch) for ch in value) + '"'
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return str(value)


RENAMED = {"actions.m0": "actions.start_tangent", "actions.m1": "actions.arrival_tangent"}
"""Keys of earlier versions and their names now (``actions.m1`` was easy to confuse with PSDP's
``psdp.m1``)."""


def migrate_renamed(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (a config as nested dicts) with the keys of :data:`RENAMED` under their new
    names: for configs stored by earlier versions (policy files)."""
    tree = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for old, new in RENAMED.items():
        sec, key = old.split(".")
        _, new_key = new.split(".")
        if isinstance(tree.get(sec), dict) and key in tree[sec] and new_key not in tree[sec]:
            tree[sec][new_key] = tree[sec].pop(key)
    return tree


_SECTIONS: dict[str, type] = {
    f.name: f.default_factory  # type: ignore[misc]
    for f in dataclasses.fields(Config)
    if f.default_factory is not dataclasses.MISSING  # type: ignore[comparison-overlap]
}


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Check ``value`` against the type of ``default``; return it converted."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"config: {key} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"config: {key} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config: {key} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"config: {key} must be finite, got {value!r}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"config: {key} must be a string, got {value!r}")
        if any(ord(ch) < 0x20 or ord(ch) == 0x7F for ch in value):
            # a file name with a NUL cannot be opened, and one with a newline breaks the line
            # it is shown on
            raise ConfigError(f"config: {key} must not contain control characters, got "
                              f"{value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config: {key} must be a list, got {value!r}")
        item = default[0] if default else 0.0
        return tuple(_coerce(f"{key}[{i}]", v, item) for i, v in enumerate(value))
    raise ConfigError(f"config: {key} has an unsupported type")  # pragma: no cover


def parse_override(text: str) -> tuple[str, Any]:
    """``"section.key=value"`` -> ``("section.key", value)``, the value read as TOML (a bare
    word is a string)."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}: expected key=value, e.g. noise.rot=0.4")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key:
        raise ConfigError(f"override {text!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is a string: --set mdp.reward=logdet
    except RecursionError:
        raise ConfigError(f"override {key}: the value is nested too deeply") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise ConfigError(f"override {key}: not a value ({exc})") from None
    return key, value


def _merge(tree: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    if len(parts) == 1:
        if parts[0] in _SECTIONS:
            raise ConfigError(f"config: {key} is a section, set one of its keys")
        tree[parts[0]] = value
        return
    if len(parts) != 2:
        raise ConfigError(f"config: unknown key {key!r}")
    section, name = parts
    sub = tree.setdefault(section, {})
    if not isinstance(sub, dict):
        raise ConfigError(f"config: {section} must be a section")
    sub[name] = value


PROVENANCE = "provenance"
"""A table a config may carry to say where it came from (``slampilot fit-noise`` writes one);
the loader checks that it is a table and otherwise ignores it."""


def config_from_dict(data: dict[str, Any], overrides: Iterable[str] = ()) -> Config:
    """Build and validate a :class:`Config` from nested dicts plus ``key=value`` overrides."""
    tree: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for text in overrides:
        key, value = parse_override(text)
        _merge(tree, key, value)

    kwargs: dict[str, Any] = {}
    for name, value in tree.items():
        if name == "seed":
            seed = _coerce("seed", value, 0)
            if seed < 0:
                raise ConfigError(f"config: seed must be >= 0, got {seed}")
            kwargs["seed"] = seed
            continue
        if name == PROVENANCE:
            # Where a config (fragment) came from: recorded by whoever wrote it, never read.
            if not isinstance(value, dict):
                raise ConfigError(f"config: {PROVENANCE} must be a table")
            continue
        if name not in _SECTIONS:
            raise ConfigError(f"config: unknown key {name!r}")
        if not isinstance(value, dict):
            raise ConfigError(f"config: {name} must be a section")
        cls = _SECTIONS[name]
        defaults = cls()
        known = {f.name for f in dataclasses.fields(cls)}
        fields: dict[str, Any] = {}
        for key, v in value.items():
            if f"{name}.{key}" in RENAMED:
                raise ConfigError(f"config: {name}.{key} was renamed {RENAMED[f'{name}.{key}']}")
            if key not in known:
                raise ConfigError(f"config: unknown key '{name}.{key}'")
            fields[key] = _coerce(f"{name}.{key}", v, getattr(defaults, key))
        kwargs[name] = cls(**fields)
    cfg = Config(**kwargs)
    validate(cfg)
    return cfg


MAX_CONFIG_BYTES = 1 << 20
"""The largest config file read (a config is a few hundred bytes)."""


def config_from_toml(text: str, what: str = "config", overrides: Iterable[str] = ()) -> Config:
    """A validated :class:`Config` from TOML text plus ``key=value`` overrides (``what`` names
    the text in the errors)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{what}: nested too deeply to be a config") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise ConfigError(f"{what}: not valid TOML ({exc})") from None
    return config_from_dict(data, overrides)


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Config:
    """Read a TOML config (or the defaults when ``path`` is None) and apply overrides.

    A UTF-8 byte-order mark at the start of the file is accepted.  Only a regular file of at
    most :data:`MAX_CONFIG_BYTES` is read (a FIFO or a device is refused, not waited on).
    """
    from .fileio import read_input

    if path is None:
        return config_from_dict({}, overrides)
    p = Path(path)
    raw = read_input(p, MAX_CONFIG_BYTES, "config", ConfigError)
    try:
        # utf-8-sig: a byte-order mark (which some editors write) is not TOML's business.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config: {p}: not valid TOML (not UTF-8 text: {exc.reason} at "
                          f"byte {exc.start})") from None
    return config_from_toml(text, f"config: {p}", overrides)


MAX_LIST = 100
"""The longest list a config key takes."""

MAX_ACTIONS = 10_000
"""The most spline actions (the product of the three ``actions`` lists)."""

MAX_SEED = 2**32 - 1
"""The largest seed a config (and every command's ``--seed``) takes: one 32-bit word. NumPy's
``SeedSequence`` reads a seed, and the indices joined after it, as 32-bit words and pads short
entropy with zero words, so a seed of 2**32 or more would name a smaller seed's streams
(``[k * 2**32 + 5, 0]`` is the words of ``[5, k]``: world 0 of seed k * 2**32 + 5 would be world
k of seed 5)."""

MAX_ENV_SEED = 2**63 - 1
"""The largest seed of a Gymnasium sub-environment (what the counter-noise keys hold). Deep-RL
training seeds its sub-environments above the config's range (``learning.deep_rl``), and an
episode's streams join the seed with a fixed constant before its landmark count, which keeps
the large seeds apart from the small ones."""
MAX_M1 = 10_000_000
"""The most start states a PSDP step takes (``psdp.m1``); the deep-RL budgets are held to the
legs PSDP would simulate with it."""


def _require(ok: bool, key: str, rule: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"config: {key} must be {rule}, got {_show(value)}")


def _show(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}" if abs(value) >= 1e16 or (value and abs(value) < 1e-4) else repr(value)
    text = repr(value)
    if isinstance(value, int) and len(text) > 24:
        text = f"{text[:12]}... ({len(text)} digits)"
    return text


def _num(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _in_range(key: str, value: Any, lo: float | None = None, hi: float | None = None,
              lo_open: bool = False, hi_open: bool = False) -> None:
    """``lo <= value <= hi`` (strict where open), with a message naming the bound broken."""
    if lo is not None:
        _require(value > lo if lo_open else value >= lo, key,
                 f"{'>' if lo_open else '>='} {_num(lo)}", value)
    if hi is not None:
        _require(value < hi if hi_open else value <= hi, key,
                 f"{'<' if hi_open else '<='} {_num(hi)}", value)


def _list_in_range(key: str, values: tuple, lo: float, hi: float, lo_open: bool = False,
                   max_len: int = MAX_LIST) -> None:
    _require(0 < len(values) <= max_len, key, f"a non-empty list of at most {max_len} numbers",
             list(values))
    ok = all((v > lo if lo_open else v >= lo) and v <= hi for v in values)
    rule = f"a list of numbers in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}]"
    _require(ok, key, rule, list(values))



MIN_DT, MAX_DT = 1e-6, 10.0
"""The range of ``robot.dt``, seconds (``fit-noise --step`` writes it, so it keeps to it too)."""


def validate(cfg: Config) -> None:
    """Reject impossible values, naming the key.

    Every numeric key has a range wide enough for any sensible experiment and narrow enough
    that nothing downstream overflows; the waypoint spacing must fit in the world.
    """
    w, r, n, s, c, a, m, p, v, e = (cfg.world, cfg.robot, cfg.noise, cfg.sensor, cfg.controller,
                                    cfg.actions, cfg.mdp, cfg.psdp, cfg.svm, cfg.eval)
    _require(cfg.filter.kind in ("ekf", "inekf"), "filter.kind", "one of ekf, inekf",
             cfg.filter.kind)
    _in_range("seed", cfg.seed, 0, MAX_SEED)
    _in_range("world.size", w.size, 0, 1e4, lo_open=True)
    _require(0 <= w.landmarks <= 500, "world.landmarks", "between 0 and 500", w.landmarks)
    _require(not w.landmark_file or w.landmarks > 0, "world.landmarks",
             "> 0 with world.landmark_file", w.landmarks)
    _in_range("robot.speed", r.speed, 0, 100, lo_open=True)
    _in_range("robot.speed", r.speed, 1e-3)
    _in_range("robot.dt", r.dt, 0, MAX_DT, lo_open=True)
    _in_range("robot.dt", r.dt, MIN_DT)
    _in_range("robot.omega_max", r.omega_max, 0, 100, lo_open=True)
    for key in ("trans", "rot", "trans_from_rot", "rot_from_trans"):
        _in_range(f"noise.{key}", getattr(n, key), 0, 10)
    _in_range("noise.trans_bias", n.trans_bias, -1, 10, lo_open=True)
    _in_range("noise.rot_bias", n.rot_bias, -1, 10, lo_open=True)
    _in_range("noise.filter_scale", n.filter_scale, 0, 100, lo_open=True)
    _require(n.streams in ("tables", "counter"), "noise.streams", "one of tables, counter",
             n.streams)
    _in_range("sensor.max_range", s.max_range, 0, 1e4, lo_open=True)
    _require(0 <= s.min_range < s.max_range, "sensor.min_range", "in [0, sensor.max_range)",
             s.min_range)
    _require(0 < s.fov_deg <= 360, "sensor.fov_deg", "in (0, 360]", s.fov_deg)
    _require(math.isfinite(s.latency) and abs(s.latency) <= MAX_LATENCY_S, "sensor.latency",
             f"in [-{MAX_LATENCY_S:g}, {MAX_LATENCY_S:g}] seconds", s.latency)
    _in_range("sensor.range_std", s.range_std, 0, 1e3, lo_open=True)
    _in_range("sensor.range_std", s.range_std, 1e-6)
    _in_range("sensor.bearing_std", s.bearing_std, 0, 10, lo_open=True)
    _in_range("sensor.bearing_std", s.bearing_std, 1e-6)
    _in_range("controller.lookahead", c.lookahead, 0, 1e3, lo_open=True)
    _in_range("controller.kp", c.kp, 0, 1e3, lo_open=True)
    _in_range("controller.kd", c.kd, 0, 1e3)
    _in_range("controller.arrival_radius", c.arrival_radius, 0, 1e3, lo_open=True)
    _in_range("controller.step_factor", c.step_factor, 1, 100)
    _in_range("controller.step_margin", c.step_margin, 0, 100_000)
    _require(0 < c.turn_tolerance_deg < 90, "controller.turn_tolerance_deg", "in (0, 90)",
             c.turn_tolerance_deg)
    for key in ("start_tangent", "arrival_tangent"):
        vals = getattr(a, key)
        _require(len(vals) > 0, f"actions.{key}", "a non-empty list", list(vals))
        _require(all(x > 0 for x in vals), f"actions.{key}", "a list of positive numbers",
                 list(vals))
        _list_in_range(f"actions.{key}", vals, 1e-3, 100)
    _require(len(a.heading_offsets_deg) > 0, "actions.heading_offsets_deg", "a non-empty list",
             list(a.heading_offsets_deg))
    _list_in_range("actions.heading_offsets_deg", a.heading_offsets_deg, -360, 360)
    _require(cfg.n_actions <= MAX_ACTIONS, "actions",
             f"at most {MAX_ACTIONS} actions (the product of the lengths of start_tangent, "
             f"heading_offsets_deg and arrival_tangent)", cfg.n_actions)
    _in_range("mdp.lookahead", m.lookahead, 0, 100)
    _require(m.min_leg > c.arrival_radius, "mdp.min_leg",
             f"> controller.arrival_radius = {_show(c.arrival_radius)}", m.min_leg)
    _require(m.max_leg >= m.min_leg, "mdp.max_leg", f">= mdp.min_leg = {_show(m.min_leg)}",
             m.max_leg)
    _require(m.max_leg < w.size, "mdp.max_leg", f"< world.size = {_show(w.size)}", m.max_leg)
    # From the centre of the world no point lies farther than a corner, size / sqrt(2): a
    # waypoint at least min_leg away could not always be placed.
    reach = w.size / math.sqrt(2.0)
    _require(m.min_leg < reach, "mdp.min_leg",
             f"< world.size / sqrt(2) = {reach:.4g} (a waypoint that far from the centre of the "
             f"world lies outside it)", m.min_leg)
    _require(m.reward in REWARDS, "mdp.reward", "one of " + ", ".join(REWARDS), m.reward)
    _in_range("mdp.failure_penalty", m.failure_penalty, 0, 1e6)
    _require(len(m.initial_pose_std) == 3 and all(x > 0 for x in m.initial_pose_std),
             "mdp.initial_pose_std", "three positive numbers", list(m.initial_pose_std))
    _list_in_range("mdp.initial_pose_std", m.initial_pose_std, 1e-6, 1e3, max_len=3)
    # A start one std off by more than half the world's side lies outside it, and a heading std
    # past a half turn wraps around the circle: the trials would run, with meaningless figures.
    _require(max(m.initial_pose_std[:2]) <= w.size / 2, "mdp.initial_pose_std",
             f"position stds <= world.size / 2 = {_show(w.size / 2)} m", list(m.initial_pose_std))
    _require(m.initial_pose_std[2] <= math.pi, "mdp.initial_pose_std",
             "a heading std <= pi rad", list(m.initial_pose_std))
    _in_range("psdp.horizon", p.horizon, 1, 100)
    _in_range("psdp.m1", p.m1, 1, MAX_M1)
    _in_range("psdp.m2", p.m2, 1, 10_000)
    _in_range("psdp.chunk", p.chunk, 1, 100_000)
    _require(p.start_states in ("fresh", "hand_rollin"), "psdp.start_states",
             "one of fresh, hand_rollin", p.start_states)
    _require(p.labels in ("argmax", "smoothed", "regret_weighted"), "psdp.labels",
             "one of argmax, smoothed, regret_weighted", p.labels)
    _in_range("psdp.smooth_k", p.smooth_k, 1, 100_000)
    # A roll-in builds its map on the first roll-out's landmarks; roll-outs with landmarks of
    # their own would then observe landmarks the map holds elsewhere.
    _require(not (p.resample_landmarks and p.start_states == "hand_rollin" and p.horizon > 1),
             "psdp.resample_landmarks", 'false when psdp.start_states = "hand_rollin" and '
             "psdp.horizon > 1 (a roll-in's map holds the first roll-out's landmarks)",
             p.resample_landmarks)
    _require(not (p.resample_landmarks and w.landmark_file), "psdp.resample_landmarks",
             "false with world.landmark_file (every world has the file's landmarks)",
             p.resample_landmarks)
    _in_range("svm.C", v.C, 0, 1e6, lo_open=True)
    _in_range("svm.C", v.C, 1e-6)
    _in_range("svm.gamma", v.gamma, 0, 1e6, lo_open=True)
    _in_range("svm.gamma", v.gamma, 1e-6)
    _in_range("eval.trials", e.trials, 1, 1_000_000)
    _in_range("eval.legs", e.legs, 0, 1000)
    _require(len(e.landmarks) > 0 and all(x >= 0 for x in e.landmarks), "eval.landmarks",
             "a non-empty list of counts >= 0", list(e.landmarks))
    _require(len(e.landmarks) <= MAX_LIST and all(x <= 500 for x in e.landmarks),
             "eval.landmarks", f"at most {MAX_LIST} counts, each between 0 and 500",
             list(e.landmarks))
    _require(len(set(e.landmarks)) == len(e.landmarks), "eval.landmarks", "distinct counts",
             list(e.landmarks))
    _validate_obstacles(cfg)


def _validate_obstacles(cfg: Config) -> None:
    """The ``[obstacles]`` and ``[explore]`` sections."""
    o, x = cfg.obstacles, cfg.explore
    _in_range("obstacles.count", o.count, 0, MAX_OBSTACLES)
    _in_range("obstacles.min_radius", o.min_radius, 0, 1e3, lo_open=True)
    _in_range("obstacles.max_radius", o.max_radius, o.min_radius, 1e3)
    _in_range("obstacles.clearance", o.clearance, 0, 1e3)
    _in_range("obstacles.corridor_width", o.corridor_width, 0, 1e4, lo_open=True)
    _in_range("obstacles.corridor_penalty", o.corridor_penalty, 0, 1e6)
    _in_range("obstacles.collision_penalty", o.collision_penalty, 0, 1e6)
    _in_range("explore.cell", x.cell, 1e-3, 1e3)
    _in_range("explore.waypoints", x.waypoints, 0, 20)
    _in_range("explore.coverage_goal", x.coverage_goal, 0, 1, lo_open=True)
    _in_range("explore.min_step", x.min_step, 2 * cfg.controller.arrival_radius, 1e4,
              lo_open=True)
    _in_range("explore.max_legs", x.max_legs, 1, 10_000)
    _in_range("explore.landmark_weight", x.landmark_weight, 0, 1e9)
    _in_range("explore.travel_offset", x.travel_offset, 0, 1e3, lo_open=True)
    _in_range("explore.min_gain", x.min_gain, 0, 1e6)
    _in_range("explore.rings", x.rings, 1, 50)
    _in_range("explore.directions", x.directions, 4, 360)
    _in_range("explore.min_frontier", x.min_frontier, 1, 100_000)
    _in_range("explore.action_clearance", x.action_clearance, 0, 1e3)
    _in_range("explore.clearance_sigmas", x.clearance_sigmas, 0, 100)
    _in_range("explore.stop_jump", x.stop_jump, 0, 1e4)
    _require(x.obstacle_view in OBSTACLE_VIEWS, "explore.obstacle_view",
             "one of " + ", ".join(OBSTACLE_VIEWS), x.obstacle_view)
    _require(x.screen_path in SCREEN_PATHS, "explore.screen_path",
             "one of " + ", ".join(SCREEN_PATHS), x.screen_path)
