"""What the simulator refuses before its compiled kernel runs: the kernel indexes without
bounds checks, so a state, scenarios or waypoints that do not fit would read or write past an
array (a segfault, corrupted memory, or plausible-looking numbers) instead of failing."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config
from slampilot.errors import ArgumentError, SlampilotError
from slampilot.models.features import features
from slampilot.models.motion import OdometryModel
from slampilot.models.sensor import RangeBearingSensor
from slampilot.sim import BatchState, LegSimulator, Scenarios
from slampilot.sim.arrays import contiguous_int

CFG = Config().replace(world={"landmarks": 5})


@pytest.fixture(scope="module")
def sim():
    return LegSimulator(CFG, threads=1)


def _sc(count=3, **kw):
    return Scenarios.sample(CFG, seed=0, count=count, legs=2, **kw)


def _edited_state(edit):
    sc = _sc()
    st = BatchState.fresh(CFG, sc)
    edit(st)
    return st, sc


@pytest.mark.parametrize("edit, needle", [
    (lambda st: st.n_seen.__setitem__(slice(None), 10**6), "n_seen must be in 0..5"),
    (lambda st: (st.slot_of.fill(7), st.lm_of_slot.fill(7)), "slot_of and lm_of_slot"),
    (lambda st: setattr(st, "mu", np.ascontiguousarray(st.mu[:, :5])), "mu is (3, 5)"),
    (lambda st: setattr(st, "P", np.ascontiguousarray(st.P[:, :5, :5])), "P is (3, 5, 5)"),
    (lambda st: setattr(st, "P", st.P.astype(np.float32)), "float32"),
    (lambda st: setattr(st, "slot_of", st.slot_of.astype(np.int32)), "int32"),
    (lambda st: setattr(st, "true_pose", np.zeros((3, 2))), "true_pose is (3, 2)"),
    (lambda st: setattr(st, "mu", st.mu[:2].copy()), "mu is (2, 13)"),
    (lambda st: st.scenario.__setitem__(slice(None), 7), "scenario indices must be in 0..2"),
])
def test_a_state_that_does_not_fit_is_refused(sim, edit, needle):
    st, sc = _edited_state(edit)
    with pytest.raises(SlampilotError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        sim.run(st, sc, 0, -1)


def test_a_state_of_other_scenarios_is_refused(sim):
    big = _sc(count=20)
    with pytest.raises(SlampilotError, match="scenario indices must be in 0..2"):
        sim.run(BatchState.fresh(CFG, big), _sc(), 0, -1)
    many = Scenarios.sample(CFG, seed=0, count=3, legs=2, n_landmarks=40)
    with pytest.raises(SlampilotError, match="over scenarios of 40 landmarks"):
        sim.run(BatchState.fresh(CFG, _sc()), many, 0, -1)


@pytest.mark.parametrize("edit, field", [
    (lambda sc: setattr(sc, "eps_meas", np.ascontiguousarray(sc.eps_meas[..., :1, :])),
     "eps_meas"),
    (lambda sc: (setattr(sc, "eps_motion", sc.eps_motion[:1].copy()),
                 setattr(sc, "eps_meas", sc.eps_meas[:1].copy())), "eps_motion"),
    (lambda sc: setattr(sc, "eps_meas", sc.eps_meas[:, :, :1].copy()), "eps_meas"),
    (lambda sc: setattr(sc, "landmarks", sc.landmarks[:1].copy()), "landmarks"),
    (lambda sc: setattr(sc, "obstacles", np.array([[[5.0, 5.0, 1.0]]])), "obstacles"),
    (lambda sc: setattr(sc, "waypoints", sc.waypoints[:, :1].copy()), "waypoints"),
])
def test_scenarios_whose_fields_disagree_are_refused(sim, edit, field):
    sc = _sc()
    st = BatchState.fresh(CFG, sc)
    edit(sc)
    with pytest.raises(SlampilotError, match=f"scenarios: {field} has shape"):
        sim.run(st, sc, 0, -1)


def test_noise_streams_without_rows_and_counter_keys_of_another_length_are_refused(sim):
    sc = _sc()
    st = BatchState.fresh(CFG, sc)
    sc.eps_motion = sc.eps_motion[:, :, :0].copy()
    with pytest.raises(SlampilotError, match="at least one leg and one row"):
        sim.run(st, sc, 0, -1)
    cfg = CFG.replace(noise={"streams": "counter"})
    sc = Scenarios.sample(cfg, seed=0, count=3, legs=2)
    sc.noise_keys = sc.noise_keys[:1].copy()
    with pytest.raises(SlampilotError, match="noise_keys has shape"):
        LegSimulator(cfg, threads=1).run(BatchState.fresh(cfg, sc), sc, 0, -1)


@pytest.mark.parametrize("waypoints, needle", [
    (np.array([[10.0, 10.0]]), "expected shape"), (np.array([10.0, 10.0]), "expected shape"),
    (np.ones((3, 1)), "expected shape"), (np.full((3, 2), np.nan), "finite"),
    (np.full((3, 2), 1e9), "within 35 m"),  # a leg to it would drive for hours
])
def test_bad_waypoints_are_refused(sim, waypoints, needle):
    sc = _sc()
    with pytest.raises(SlampilotError, match=needle):
        sim.run(BatchState.fresh(CFG, sc), sc, 0, -1, waypoints=waypoints)


def test_spline_tangents_beyond_the_configs_range_are_refused(sim):
    sc = _sc(count=1)
    with pytest.raises(SlampilotError, match="at most 100"):
        sim.run(BatchState.fresh(CFG, sc), sc, 0, None,
                spline_params=np.array([[1e6, 0.0, 1e6]]))


@pytest.mark.parametrize("value", [1.5, [0.7, 0.0, 1.0], np.nan, None])
def test_indices_that_are_not_whole_numbers_are_refused(sim, value):
    sc = _sc()
    with pytest.raises(SlampilotError, match="expected whole numbers"):
        sim.run(BatchState.fresh(CFG, sc), sc, value, -1)
    assert contiguous_int(2.0, 3).tolist() == [2, 2, 2]  # a whole float is its integer


@pytest.mark.parametrize("kw, name", [
    ({"count": -1}, "count"), ({"count": 2.5}, "count"), ({"legs": 0}, "legs"),
    ({"extra_waypoints": -2}, "extra_waypoints"), ({"n_landmarks": -1}, "n_landmarks"),
])
def test_scenario_sizes_are_checked(kw, name):
    args = {"count": 3, "legs": 2, **kw}
    with pytest.raises(ArgumentError, match=f"^{name}: must be"):
        Scenarios.sample(CFG, seed=0, **args)


def test_a_huge_count_is_refused_before_its_streams_are_spawned():
    with pytest.raises(SlampilotError, match="more than the memory limit"):
        Scenarios.sample(CFG, seed=0, count=10**12, legs=1)  # spawning first took hours


@pytest.mark.parametrize("idx, needle", [([5], "must be in 0..2"), ([-1], "must be in 0..2"),
                                         (np.array([1.5]), "integers")])
def test_fresh_state_indices_are_checked(idx, needle):
    with pytest.raises(SlampilotError, match=needle):
        BatchState.fresh(CFG, _sc(), idx)


def test_features_refuse_what_would_broadcast():
    with pytest.raises(ArgumentError, match="waypoints: expected shape"):
        features(np.zeros(3), np.array([[3.0]]))
    with pytest.raises(ArgumentError, match="pose: expected shape"):
        features(np.array([5.0]), np.array([[9.0, 1.0]]))


def test_the_oracles_model_legs_check_what_they_hand_the_kernel(sim):
    """model_legs calls advance directly (no run in between), so it checks its own inputs."""
    from slampilot.controllers.oracle import model_legs

    sc = _sc()
    st = BatchState.fresh(CFG, sc)
    wps = sc.waypoints[:, 0]
    with pytest.raises(SlampilotError, match="rows: must be in 0..2"):
        model_legs(sim, st, [0, 5, 1], wps, [0, 0, 0])
    with pytest.raises(SlampilotError, match="actions: must be in -1..159"):
        model_legs(sim, st, [0, 1, 2], wps, [0, 160, 0])
    with pytest.raises(SlampilotError, match="waypoints: expected shape"):
        model_legs(sim, st, [0, 1, 2], wps[:2], [0, 0, 0])
    st.n_seen[:] = 99
    with pytest.raises(SlampilotError, match="n_seen must be in 0..5"):
        model_legs(sim, st, [0, 1, 2], wps, [0, 0, 0])


def test_thread_counts_and_row_indices_are_checked():
    with pytest.raises(ArgumentError, match="threads: must be an integer >= 1, got 0"):
        LegSimulator(CFG, threads=0)
    sc = _sc()
    st = BatchState.fresh(CFG, sc)
    for bad in ([9], [-1], np.array([0.5]), [[0, 1]]):
        with pytest.raises(SlampilotError, match="take: indices must be integers in 0..2"):
            st.take(bad)
        with pytest.raises(SlampilotError, match="subset: indices must be integers in 0..2"):
            sc.subset(bad)
    assert len(st.take([2, 2, 0])) == 3 and len(sc.subset([1, 1])) == 2
    # No rows: an empty list is a float array to NumPy, which was an IndexError.
    assert len(st.take([])) == 0 and len(sc.subset([])) == 0


@pytest.mark.parametrize("cls, kw, name", [
    (OdometryModel, {"trans": -1.0}, "trans"), (OdometryModel, {"rot": float("nan")}, "rot"),
    (OdometryModel, {"rot_bias": -1.0}, "rot_bias"),
    (RangeBearingSensor, {"range_std": -1.0}, "range_std"),
    (RangeBearingSensor, {"max_range": float("nan")}, "max_range"),
    (RangeBearingSensor, {"fov_deg": 0.0}, "fov_deg"),
    (RangeBearingSensor, {"min_range": 20.0}, "min_range"),
])
def test_the_models_refuse_impossible_noise_and_sensors(cls, kw, name):
    with pytest.raises(ArgumentError, match=f"^{name}: must be"):
        cls(**kw)


def test_the_stateful_filter_refuses_what_it_cannot_fuse():
    from slampilot.models.ekf import EKFSLAM

    ekf = EKFSLAM(3, OdometryModel(), RangeBearingSensor())
    with pytest.raises(ArgumentError, match="pose_cov"):
        EKFSLAM(3, OdometryModel(), RangeBearingSensor(), pose_cov=5.0)
    with pytest.raises(ArgumentError, match="n_landmarks"):
        EKFSLAM(-1, OdometryModel(), RangeBearingSensor())
    with pytest.raises(ArgumentError, match="^z: "):
        ekf.observe(0, (float("nan"), 0.1))
    with pytest.raises(ArgumentError, match="^z: "):
        ekf.observe(0, (-5.0, 0.1))
    with pytest.raises(ArgumentError, match="^j: "):
        ekf.observe(1.5, (2.0, 0.1))
    with pytest.raises(ArgumentError, match="^u: "):
        ekf.predict((float("nan"), 0.0))
    assert np.isfinite(ekf.mu_).all()  # nothing reached the state


def test_the_oracle_checks_the_state_and_leg_it_chooses_for(sim):
    """Its choice reads the scenarios' waypoints and landmarks per pair, before any run."""
    from slampilot.controllers import OracleController

    sc = _sc(count=2)
    st = BatchState.fresh(CFG, sc)
    for leg in (-1, 3, 0.5):
        with pytest.raises(SlampilotError, match="leg: must be an integer in 0..1"):
            OracleController().choose(sim, st, sc, leg, 2)
    st.scenario[:] = -1
    with pytest.raises(SlampilotError, match="scenario indices must be in 0..1"):
        OracleController().choose(sim, st, sc, 0, 2)


def test_explore_refuses_a_simulator_of_another_config():
    from slampilot.controllers import HandController
    from slampilot.exploration import explore, planner_from_name

    cfg = Config().replace(obstacles={"count": 3})
    other = LegSimulator(cfg.replace(robot={"speed": 3.0}), corridors=True)
    with pytest.raises(SlampilotError, match="the simulator's config is not the exploration's"):
        explore(cfg, planner_from_name("frontier", cfg), HandController(), 20.0, 1, sim=other)
