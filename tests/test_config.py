"""Configuration: SPEC defaults, overrides, validation and the ``config show`` command."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from slampilot.cli import main
from slampilot.config import Config, config_from_dict, config_from_toml, load_config, toml_value
from slampilot.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]

SPEC_DEFAULTS = {
    "world.size": 35.0, "world.landmarks": 15,
    "robot.speed": 1.0, "robot.dt": 0.2, "robot.omega_max": 2.0,
    "noise.trans": 0.05, "noise.rot": 0.2,
    "sensor.max_range": 10.0, "sensor.fov_deg": 360.0, "sensor.range_std": 0.1,
    "sensor.bearing_std": 0.02,
    "controller.lookahead": 1.0, "controller.kp": 1.0, "controller.kd": 0.2,
    "mdp.min_leg": 7.0, "mdp.max_leg": 15.0,
    "psdp.horizon": 1, "psdp.m1": 1000, "psdp.m2": 1,
    "svm.C": 5.0, "svm.gamma": 0.2,
}


def get(cfg: Config, key: str):
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


@pytest.mark.parametrize("key, value", sorted(SPEC_DEFAULTS.items()))
def test_defaults_match_spec(key, value):
    got = get(load_config(), key)
    assert got == value and type(got) is type(value)


def test_default_model_is_the_papers():
    cfg = load_config()
    assert (cfg.noise.trans_from_rot, cfg.noise.rot_from_trans) == (0.0, 0.0)
    assert (cfg.noise.trans_bias, cfg.noise.rot_bias, cfg.noise.filter_scale) == (0.0, 0.0, 1.0)
    assert cfg.n_actions == 160
    assert cfg.lookahead == cfg.psdp.horizon == 1
    assert load_config() == Config()


def test_set_overrides_apply_and_coerce():
    cfg = load_config(None, ["noise.rot=0.4", "world.landmarks=20", "world.size=40",
                             "mdp.reward=logdet", "actions.arrival_tangent=[1, 2]", "seed=7"])
    assert cfg.noise.rot == 0.4
    assert cfg.world.landmarks == 20 and type(cfg.world.landmarks) is int
    assert cfg.world.size == 40.0 and type(cfg.world.size) is float
    assert cfg.mdp.reward == "logdet"
    assert cfg.actions.arrival_tangent == (1.0, 2.0)
    assert cfg.seed == 7
    assert cfg.n_actions == 5 * 8 * 2
    # untouched keys keep their defaults; the last override wins
    assert cfg.noise.trans == 0.05
    assert load_config(None, ["noise.rot=0.4", "noise.rot=0.3"]).noise.rot == 0.3
    assert Config().with_overrides(["robot.speed=2.5"]).robot.speed == 2.5
    assert Config().replace(robot={"speed": 2.5}).robot.speed == 2.5


def test_file_values_then_overrides(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('seed = 3\n[noise]\nrot = 0.3\ntrans = 0.1\n[sensor]\nfov_deg = 180\n')
    cfg = load_config(p, ["noise.rot=0.5"])
    assert (cfg.seed, cfg.noise.rot, cfg.noise.trans, cfg.sensor.fov_deg) == (3, 0.5, 0.1, 180.0)


BAD_OVERRIDES = [
    ("world.colour=3", "world.colour"),  # unknown key
    ("nosuch.key=1", "nosuch"),  # unknown section
    ("world.size=abc", "world.size"),  # wrong type (string for a number)
    ("world.landmarks=2.5", "world.landmarks"),  # wrong type (fraction for an integer)
    ("robot.speed=true", "robot.speed"),  # wrong type (bool)
    ("mdp.reward=3", "mdp.reward"),  # wrong type (number for a string)
    ("actions.start_tangent=0.5", "actions.start_tangent"),  # wrong type (scalar for a list)
    ("world.size=nan", "world.size"),  # NaN
    ("noise.rot=inf", "noise.rot"),  # infinite
    ("world.landmarks=-1", "world.landmarks"),  # negative landmarks
    ("robot.speed=0", "robot.speed"),  # zero speed
    ("robot.dt=-0.1", "robot.dt"),
    ("sensor.fov_deg=400", "sensor.fov_deg"),
    ("mdp.max_leg=5", "mdp.max_leg"),  # below min_leg
    ("mdp.reward=entropy", "mdp.reward"),
    ("mdp.failure_penalty=-1", "mdp.failure_penalty"),  # a reward for failing
    ("world=3", "world"),  # a section set as a value
]


@pytest.mark.parametrize("override, key", BAD_OVERRIDES)
def test_bad_override_raises_config_error_naming_key(override, key):
    with pytest.raises(ConfigError) as exc:
        load_config(None, [override])
    msg = str(exc.value)
    assert key in msg
    assert "\n" not in msg


@pytest.mark.parametrize("overrides, needle", [
    (["world.size=0.5"], "mdp.max_leg must be < world.size = 0.5, got 15.0"),
    (["mdp.min_leg=50"], "mdp.max_leg must be >= mdp.min_leg = 50.0, got 15"),
    (["mdp.min_leg=0.4"], "mdp.min_leg must be > controller.arrival_radius = 0.5, got 0.4"),
])
def test_a_rule_between_two_keys_names_the_other_value(overrides, needle):
    # The key that breaks a rule between two keys may not be the one the user set.
    with pytest.raises(ConfigError, match=re.escape(needle)):
        load_config(None, overrides)


def test_bad_values_in_file_raise_naming_key(tmp_path):
    cases = {"[world]\nsize = nan\n": "world.size",
             "[world]\nlandmarks = -3\n": "world.landmarks",
             "[robot]\nspeed = 0.0\n": "robot.speed",
             "[robot]\nwheels = 4\n": "robot.wheels",
             "[world]\nsize = \"big\"\n": "world.size",
             "robot = 1\n": "robot"}
    for i, (text, key) in enumerate(cases.items()):
        p = tmp_path / f"bad{i}.toml"
        p.write_text(text)
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_config(p)


def test_override_without_equals_sign_is_rejected():
    with pytest.raises(ConfigError, match="key=value"):
        load_config(None, ["noise.rot"])


def test_broken_toml_and_missing_file_raise_config_error(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[world\nsize = 3\n")
    with pytest.raises(ConfigError, match="broken.toml"):
        load_config(broken)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError):
        load_config(binary)
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError):
        load_config(tmp_path)  # a directory is not a config file


def test_config_from_dict_validates():
    assert config_from_dict({"world": {"landmarks": 5}}).world.landmarks == 5
    with pytest.raises(ConfigError, match="world.landmarks"):
        config_from_dict({"world": {"landmarks": 501}})
    with pytest.raises(ConfigError, match="seed"):
        config_from_dict({"seed": -1})


# -- command line ------------------------------------------------------------------------------

def _cli_error(capsys, argv, key):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert err.endswith("\n")
    assert "Traceback" not in err
    assert key in lines[0]
    assert lines[0].startswith("slampilot: error:")


@pytest.mark.parametrize("override, key", BAD_OVERRIDES)
def test_cli_bad_override_is_one_line_exit_2(capsys, override, key):
    _cli_error(capsys, ["config", "show", "--set", override], key)


def test_cli_broken_and_missing_files_are_one_line_exit_2(capsys, tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[world]\nsize = = 3\n")
    _cli_error(capsys, ["config", "show", str(broken)], "broken.toml")
    _cli_error(capsys, ["config", "show", str(tmp_path / "missing.toml")], "missing.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    _cli_error(capsys, ["config", "show", str(binary)], "binary.toml")


def test_a_positional_config_may_also_be_given_as_a_flag(capsys, tmp_path):
    # `train` and `config show` take their config positionally; every other command takes
    # --config, so they take it too, and refuse it given both ways.
    cfg = tmp_path / "c.toml"
    cfg.write_text("[noise]\nrot = 0.35\n")
    shown = []
    for argv in (["config", "show", str(cfg)], ["config", "show", "--config", str(cfg)],
                 ["config", "show", "-c", str(cfg)]):
        assert main(argv) == 0
        shown.append(capsys.readouterr().out)
    assert shown[0] == shown[1] == shown[2] and "rot = 0.35" in shown[0]
    _cli_error(capsys, ["config", "show", str(cfg), "--config", str(cfg)], "given twice")
    _cli_error(capsys, ["train", str(cfg), "-c", str(cfg), "--out", str(tmp_path / "p.policy")],
               "--config: given twice")
    assert not (tmp_path / "p.policy").exists()


def test_cli_config_show_round_trips(capsys, tmp_path):
    for overrides in ([], ["noise.rot=0.35", "world.landmarks=9", "actions.arrival_tangent=[0.5, 1.5]",
                           "mdp.reward=map_trace", "noise.trans_from_rot=1e-05", "seed=12"]):
        argv = ["config", "show"]
        for o in overrides:
            argv += ["--set", o]
        assert main(argv) == 0
        out, err = capsys.readouterr()
        assert err == ""
        p = tmp_path / "shown.toml"
        p.write_text(out)
        again = load_config(p)
        assert again == load_config(None, overrides)
        # and showing the shown file prints the same text
        assert main(["config", "show", str(p)]) == 0
        assert capsys.readouterr().out == out
    assert "noise" in out and "rot = 0.35" in out


def test_cli_config_show_defaults_contain_spec_values(capsys):
    assert main(["config", "show"]) == 0
    out = capsys.readouterr().out
    for line in ("size = 35.0", "landmarks = 15", "omega_max = 2.0", "bearing_std = 0.02",
                 "gamma = 0.2", "m1 = 1000"):
        assert line in out.splitlines()


def test_paper_config_loads():
    path = REPO / "configs" / "paper.toml"
    if not path.is_file():
        pytest.skip("configs/paper.toml not present")
    cfg = load_config(path)
    assert cfg.world.size > 0 and cfg.n_actions >= 1
    assert all(math.isfinite(get(cfg, k)) for k in SPEC_DEFAULTS)


@pytest.mark.parametrize("old, new", [("actions.m0", "actions.start_tangent"),
                                      ("actions.m1", "actions.arrival_tangent")])
def test_renamed_key_names_the_new_one(old, new, tmp_path, capsys):
    with pytest.raises(ConfigError, match=rf"{old} was renamed {new}"):
        load_config(None, [f"{old}=[1.0]"])
    toml = tmp_path / "old.toml"
    toml.write_text(f"[actions]\n{old.split('.')[1]} = [1.0]\n")
    assert main(["config", "show", str(toml)]) == 2
    err = capsys.readouterr().err
    assert f"{old} was renamed {new}" in err and err.count("\n") == 1


def test_configs_of_earlier_versions_migrate():
    from slampilot.config import migrate_renamed

    old = Config().to_dict()
    old["actions"]["m0"] = old["actions"].pop("start_tangent")
    old["actions"]["m1"] = old["actions"].pop("arrival_tangent")
    assert config_from_dict(migrate_renamed(old)) == Config()


# -- ranges, feasibility, byte-order marks (reliability issue, cases 2, 6 and 19) ------------------

@pytest.mark.parametrize("override, key", [
    ("controller.step_factor=1e12", "controller.step_factor"),
    ("controller.step_margin=9e18", "controller.step_margin"),
    ("actions.start_tangent=[1e300]", "actions.start_tangent"),
    ("actions.arrival_tangent=[1e-300]", "actions.arrival_tangent"),
    ("actions.heading_offsets_deg=[1e300]", "actions.heading_offsets_deg"),
    ("eval.landmarks=[1000000000]", "eval.landmarks"),
    ("eval.landmarks=[5, 5]", "eval.landmarks"),
    ("world.size=1e308", "world.size"),
    ("robot.speed=1e-300", "robot.speed"),
    ("robot.dt=1e300", "robot.dt"),
    ("robot.omega_max=1e300", "robot.omega_max"),
    ("noise.rot=1e300", "noise.rot"),
    ("noise.trans_bias=1e300", "noise.trans_bias"),
    ("noise.filter_scale=1e300", "noise.filter_scale"),
    ("sensor.max_range=1e300", "sensor.max_range"),
    ("sensor.range_std=1e-300", "sensor.range_std"),
    ("sensor.bearing_std=1e300", "sensor.bearing_std"),
    ("sensor.latency=5.5", "sensor.latency"),
    ("sensor.latency=-1e300", "sensor.latency"),
    ("sensor.latency=nan", "sensor.latency"),
    ("controller.kp=1e300", "controller.kp"),
    ("mdp.failure_penalty=1e300", "mdp.failure_penalty"),
    ("mdp.initial_pose_std=[1e-300, 1.0, 1.0]", "mdp.initial_pose_std"),
    ("mdp.lookahead=1000000", "mdp.lookahead"),
    ("psdp.m1=1e18", "psdp.m1"),
    ("psdp.horizon=1000000", "psdp.horizon"),
    ("svm.C=1e300", "svm.C"),
    ("eval.trials=1e15", "eval.trials"),
    ("seed=1e300", "seed"),
])
def test_every_numeric_key_has_a_sane_range(override, key):
    with pytest.raises(ConfigError) as exc:
        load_config(None, [override])
    msg = str(exc.value)
    assert key in msg and "\n" not in msg and "np." not in msg


def test_too_many_actions_are_refused():
    many = "[" + ", ".join(str(0.5 + i / 100) for i in range(100)) + "]"
    with pytest.raises(ConfigError, match="actions"):
        load_config(None, [f"actions.start_tangent={many}", f"actions.arrival_tangent={many}"])


def test_the_papers_and_the_extreme_valid_values_load():
    assert load_config(REPO / "configs" / "paper.toml") == Config()
    load_config(None, ["robot.dt=1e-6", "world.size=10000", "mdp.max_leg=9999",
                       "sensor.range_std=1e-6", "noise.rot=10", "seed=4294967295"])


def test_the_start_std_must_fit_the_world_and_the_circle():
    # A position std past half the world's side, or a heading std past a half turn, ran before
    # with finite, meaningless figures.
    for override, what in (("mdp.initial_pose_std=[1000, 1000, 1000]", "position stds"),
                           ("mdp.initial_pose_std=[0.05, 17.6, 0.02]", "position stds"),
                           ("mdp.initial_pose_std=[0.05, 0.05, 3.2]", "a heading std")):
        with pytest.raises(ConfigError, match=rf"mdp\.initial_pose_std must be {what}"):
            load_config(None, [override])
    load_config(None, ["mdp.initial_pose_std=[17.5, 17.5, 3.14]"])
    with pytest.raises(ConfigError, match=r"<= world\.size / 2 = 5\.0 m"):
        load_config(None, ["world.size=10", "mdp.min_leg=3", "mdp.max_leg=5",
                           "mdp.initial_pose_std=[5.5, 0.05, 0.02]"])


def test_waypoint_spacing_must_fit_the_world():
    # From the centre of a 10 m world no point is 9 m away: sampling would retry forever.
    with pytest.raises(ConfigError, match=r"mdp\.min_leg must be < world\.size / sqrt\(2\)"):
        load_config(None, ["world.size=10", "mdp.min_leg=9", "mdp.max_leg=9.5"])
    load_config(None, ["world.size=10", "mdp.min_leg=7", "mdp.max_leg=9.5"])


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbfseed = 3\n[noise]\nrot = 0.3\n")
    cfg = load_config(p)
    assert (cfg.seed, cfg.noise.rot) == (3, 0.3)


def test_config_that_is_not_a_regular_file(tmp_path):
    import os

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):
        load_config(fifo)  # refused, not waited on
    with pytest.raises(ConfigError, match="folder"):
        load_config(tmp_path)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (2 << 20))
    with pytest.raises(ConfigError, match="larger than"):
        load_config(big)


def test_sensor_latency_is_stored_only_when_set():
    """A config without a latency is stored (in policy files, reports) as before the key
    existed; one with a latency keeps it."""
    from slampilot.config import Config

    assert "latency" not in Config().to_dict()["sensor"]
    cfg = load_config(None, ["sensor.latency=0.21"])
    assert cfg.sensor.latency == 0.21 and cfg.to_dict()["sensor"]["latency"] == 0.21


def test_an_integer_too_long_for_python_is_a_config_error(tmp_path):
    """tomllib raises a plain ValueError for an integer of more than 4300 digits."""
    p = tmp_path / "long.toml"
    p.write_text("seed = " + "1" * 5000 + "\n")
    with pytest.raises(ConfigError, match=r"long.toml: not valid TOML \(Exceeds the limit"):
        load_config(p)
    with pytest.raises(ConfigError, match="override seed: not a value"):
        load_config(None, ["seed=" + "1" * 5000])


@pytest.mark.parametrize("name", ["a\x00b", "a\nb", "a\tb", "a\x7fb"])
@pytest.mark.parametrize("key", ["world.landmark_file", "obstacles.file"])
def test_file_names_with_control_characters_are_refused(tmp_path, key, name):
    """A NUL cannot be opened (Python raises ValueError), a newline breaks a one-line error."""
    with pytest.raises(ConfigError, match=f"config: {key} must not contain control characters"):
        load_config(None, [f"{key}={toml_value(name)}"])
    section, field = key.split(".")
    p = tmp_path / "c.toml"
    p.write_text(f"[{section}]\n{field} = {toml_value(name)}\n")
    with pytest.raises(ConfigError, match="must not contain control characters"):
        load_config(p)


@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",))))
def test_toml_value_of_any_string_reads_back_as_that_string(text):
    """Config fragments and `config show` write strings with toml_value: every character,
    control characters included, must read back as itself."""
    assert tomllib.loads(f"v = {toml_value(text)}")["v"] == text


def test_config_from_toml_names_the_text_in_its_errors():
    assert config_from_toml("seed = 4\n").seed == 4
    with pytest.raises(ConfigError, match="fragment: not valid TOML"):
        config_from_toml("seed = \n", "fragment")
    with pytest.raises(ConfigError, match="config: seed must be >= 0"):
        config_from_toml("seed = -1\n")
