"""``slampilot fit-noise mrclam``: the fragment it writes, the commands that take it, bad logs.

Runs on synthetic logs written in MRCLAM format to ``tmp_path`` (see :func:`write_log`).
"""

from __future__ import annotations

import contextlib
import io
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_noisefit import simulate_log
from test_replay import write_synthetic

from slampilot.cli import main
from slampilot.config import load_config


def write_log(folder: Path, log, robot: int = 1, sightings: bool = True) -> None:
    """Write ``log`` (a :class:`RobotLog`) as an MRCLAM data set folder; barcodes are
    ``100 + subject``.  ``sightings=False`` writes only sightings of another robot."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "Barcodes.dat").write_text(
        "# subject barcode\n" + "".join(f"{s} {100 + s}\n" for s in range(1, 21)))
    (folder / "Landmark_Groundtruth.dat").write_text(
        "# subject x y sx sy\n" + "".join(f"{6 + j} {float(x)!r} {float(y)!r} 0.001 0.001\n"
                                          for j, (x, y) in enumerate(log.landmarks_true)))
    (folder / f"Robot{robot}_Odometry.dat").write_text(
        "# time v w\n" + "".join(f"{float(t)!r} {float(v)!r} {float(w)!r}\n" for t, v, w in log.odometry))
    if sightings:
        rows = zip(log.meas_time, log.meas_landmark, log.meas_range, log.meas_bearing)
        text = "".join(f"{float(t)!r} {106 + j} {float(r)!r} {float(b)!r}\n" for t, j, r, b in rows)
    else:
        text = "".join(f"{float(t)!r} 102 2.0 0.1\n" for t in log.odometry[::50, 0])
    (folder / f"Robot{robot}_Measurement.dat").write_text("# time barcode range bearing\n" + text)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    f = tmp_path_factory.mktemp("noisy") / "data"
    write_log(f, simulate_log(seconds=600.0, seed=11))
    return f


@pytest.fixture(scope="module")
def fitted(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit")
    argv = ["fit-noise", "mrclam", str(folder), "--robot", "1", "--bootstrap", "2",
            "--segments", "20", "--out", str(out / "noise.toml"), "--json",
            str(out / "fit.json"), "--plot", str(out / "fit.png"), "--quiet"]
    with contextlib.redirect_stdout(io.StringIO()) as table:
        rc = main(argv)
    assert rc == 0
    (out / "table.txt").write_text(table.getvalue())
    return out


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line_error(rc, err, *needles):
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slampilot: error:"), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_fit_noise_writes_a_fragment_json_and_plot(fitted):
    frag = tomllib.loads((fitted / "noise.toml").read_text())
    assert set(frag) == {"robot", "noise", "sensor", "provenance"}
    assert frag["provenance"]["robot"] == 1 and frag["provenance"]["dataset"] == "data"
    rep = json.loads((fitted / "fit.json").read_text())
    assert rep["fits"][0]["values"]["trans"] == frag["noise"]["trans"]
    assert rep["fits"][0]["heldout"]["updates"] > 0
    assert (fitted / "fit.png").stat().st_size > 1000


def test_the_table_says_what_the_json_says(fitted):
    from slampilot.realdata.noisefit import PARAMS

    (fit,) = json.loads((fitted / "fit.json").read_text())["fits"]
    lines = (fitted / "table.txt").read_text().splitlines()
    assert ["robot", "1", "SPEC", "default"] in [ln.split() for ln in lines]
    rows = {ln[:16].strip(): ln[16:] for ln in lines}
    for name in PARAMS:  # the estimate, its interval unless not fitted, the default
        iv = fit["intervals"][name]
        cell = [f"{fit['values'][name]:.4g}"] + ([] if iv is None else
                                                 [f"[{iv[0]:.3g},", f"{iv[1]:.3g}]"])
        assert rows[name].split()[:-1] == cell, name
    assert any(iv is not None for iv in fit["intervals"].values())
    held = fit["heldout"]
    assert rows["held-out NIS"].split()[0] == f"{held['mean_nis']:.3f}"
    lo, hi = held["band"]
    assert rows["95% band"].split() == [f"[{lo:.3f},", f"{hi:.3f}]",
                                        "in" if held["inside"] else "OUT"]
    assert rows["with SPEC"].split() == [f"{held['mean_nis_spec']:.3f}"]


def test_the_fragment_merges_onto_the_defaults(fitted):
    cfg = load_config(fitted / "noise.toml")
    frag = tomllib.loads((fitted / "noise.toml").read_text())
    assert cfg.noise.rot == frag["noise"]["rot"]
    assert cfg.sensor.range_std == frag["sensor"]["range_std"]
    assert cfg.world.size == 35.0 and cfg.psdp.horizon == 1 and cfg.svm.C == 5.0


def test_drive_and_config_show_accept_the_fragment(fitted, capsys):
    rc, out, err = _run(capsys, "drive", "--config", fitted / "noise.toml", "--json",
                        fitted / "drive.json")
    assert rc == 0, err
    rc, out, err = _run(capsys, "config", "show", fitted / "noise.toml")
    assert rc == 0 and "provenance" not in out


@pytest.mark.slow
def test_train_and_evaluate_accept_the_fragment(fitted, capsys):
    pol = fitted / "p.policy"
    rc, out, err = _run(capsys, "train", fitted / "noise.toml", "--set", "psdp.m1=4",
                        "--workers", "1", "--out", pol, "--quiet")
    assert rc == 0, err
    rc, out, err = _run(capsys, "evaluate", pol, "--config", fitted / "noise.toml",
                        "--trials", "2", "--landmarks", "15", "--quiet")
    assert rc == 0, err


def test_replay_takes_the_fragment_and_refuses_it_with_noise_flags(folder, fitted, capsys):
    rc, out, err = _run(capsys, "replay", "mrclam", folder, "--robot", "1", "--config",
                        fitted / "noise.toml")
    assert rc == 0, err
    # The fragment's noise per robot.dt step gives the fitted part's consistent NIS of ~2.
    nis = float([ln for ln in out.splitlines() if ln.startswith("mean NIS:")][0].split()[2])
    assert 1.7 < nis < 2.4
    rc, out, err = _run(capsys, "replay", "mrclam", folder, "--robot", "1", "--config",
                        fitted / "noise.toml", "--trans-noise", "0.3")
    _one_line_error(rc, err, "--trans-noise", "--config")
    rc, out, err = _run(capsys, "replay", "mrclam", folder, "--robot", "1", "--config",
                        fitted / "noise.toml", "--latency", "0.1")
    _one_line_error(rc, err, "--latency", "--config")


def test_the_fragment_carries_the_latency_and_replay_applies_it(tmp_path, capsys):
    """A log whose sightings are stamped 0.2 s late: fit-noise writes the latency it finds
    as sensor.latency, and the replay with the fragment is the replay with --latency."""
    data = tmp_path / "late"
    write_log(data, simulate_log(seconds=600.0, seed=11, latency=0.2))
    rc, out, err = _run(capsys, "fit-noise", "mrclam", data, "--robot", "1", "--bootstrap",
                        "0", "--out", tmp_path / "late.toml", "--quiet")
    assert rc == 0, err
    assert "latency (s)" in out
    frag = tomllib.loads((tmp_path / "late.toml").read_text())
    lat = frag["sensor"]["latency"]
    assert abs(lat - 0.2) < 0.03 and frag["provenance"]["latency_identified"]
    assert load_config(tmp_path / "late.toml").sensor.latency == lat
    rc, _, err = _run(capsys, "replay", "mrclam", data, "--robot", "1", "--config",
                      tmp_path / "late.toml", "--json", tmp_path / "a.json")
    assert rc == 0, err
    rc, _, err = _run(capsys, "replay", "mrclam", data, "--robot", "1", "--config",
                      tmp_path / "late.toml", "--set", "sensor.latency=0", "--json",
                      tmp_path / "c.json")
    assert rc == 0, err
    a = json.loads((tmp_path / "a.json").read_text())
    c = json.loads((tmp_path / "c.json").read_text())
    assert a["latency_s"] == lat and c["latency_s"] == 0.0
    # The command's replay is the library's with the fragment's noise and latency ...
    from slampilot.models.motion import OdometryModel
    from slampilot.realdata.mrclam import load_robot
    from slampilot.realdata.replay import replay_log

    n, sn = frag["noise"], frag["sensor"]
    direct = replay_log(load_robot(data, 1), OdometryModel(
        n["trans"], n["rot"], n["trans_from_rot"], n["rot_from_trans"]), sn["range_std"],
        sn["bearing_std"], noise_step=frag["robot"]["dt"], latency=lat)
    assert a["mean_nis"] == direct.mean_nis and a["median_error_m"] == direct.median_error_m
    # ... and the latency matters: without it the same noise is less consistent.
    assert abs(a["mean_nis"] - 2.0) < abs(c["mean_nis"] - 2.0)
    rc, _, err = _run(capsys, "replay", "mrclam", data, "--robot", "1", "--latency", lat,
                      "--json", tmp_path / "b.json")
    assert rc == 0, err
    assert json.loads((tmp_path / "b.json").read_text())["latency_s"] == lat


def test_a_provenance_that_is_not_a_table_is_refused(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text('provenance = "x"\n')
    rc, out, err = _run(capsys, "config", "show", p)
    _one_line_error(rc, err, "provenance must be a table")


# -- bad logs and bad arguments: one line, nothing written ----------------------------------------

def _fit(capsys, folder, out, *extra):
    return _run(capsys, "fit-noise", "mrclam", folder, "--robot", "1", "--out", out,
                "--bootstrap", "0", "--quiet", *extra)


def test_constant_odometry_is_a_one_line_error(tmp_path, capsys):
    write_synthetic(tmp_path / "circle")  # one command throughout
    rc, out, err = _fit(capsys, tmp_path / "circle", tmp_path / "n.toml")
    _one_line_error(rc, err, "odometry is constant")
    assert not (tmp_path / "n.toml").exists()


def test_no_landmark_seen_is_a_one_line_error(tmp_path, capsys):
    write_log(tmp_path / "blind", simulate_log(seconds=60.0), sightings=False)
    rc, out, err = _fit(capsys, tmp_path / "blind", tmp_path / "n.toml")
    _one_line_error(rc, err, "no landmark is seen")
    assert not (tmp_path / "n.toml").exists()


def test_too_short_a_log_is_a_one_line_error(tmp_path, capsys):
    write_log(tmp_path / "short", simulate_log(seconds=15.0))
    rc, out, err = _fit(capsys, tmp_path / "short", tmp_path / "n.toml")
    _one_line_error(rc, err, "too short to fit")


@pytest.mark.parametrize("extra, needle", [
    (("--robots", "2,3"), "must include --robot 1"),
    (("--robots", "1,x"), "--robots"),
    (("--robots", "0,1"), "robot numbers start at 1"),
    (("--fit-fraction", "0.01"), "--fit-fraction"),
    (("--segments", "2"), "--segments"),
    (("--segments", "8", "--interval", "sandwich"), "--segments"),  # too few for it
    (("--bootstrap", "-3"), "--bootstrap"),
    (("--latency", "9"), "--latency"),
    (("--latency", "inf"), "--latency"),
    (("--latency", "nan"), "--latency"),
])
def test_bad_arguments_are_one_line_errors(folder, tmp_path, capsys, extra, needle):
    rc, out, err = _fit(capsys, folder, tmp_path / "n.toml", *extra)
    _one_line_error(rc, err, needle)


def test_output_over_an_input_is_refused(folder, tmp_path, capsys):
    rc, out, err = _run(capsys, "fit-noise", "mrclam", folder, "--robot", "1", "--out",
                        tmp_path / "n.toml", "--json", folder / "Robot1_Odometry.dat")
    _one_line_error(rc, err, "odometry")
    rc, out, err = _fit(capsys, folder, tmp_path / "n.txt")
    _one_line_error(rc, err, ".toml")


def test_missing_robot_is_a_one_line_error(folder, tmp_path, capsys):
    rc, out, err = _run(capsys, "fit-noise", "mrclam", folder, "--robot", "4", "--out",
                        tmp_path / "n.toml")
    _one_line_error(rc, err, "robot 4")
    assert not np.any([p.name == "n.toml" for p in tmp_path.iterdir()])


def test_fit_noise_without_a_data_set_is_its_usage_error(capsys):
    rc, out, err = _run(capsys, "fit-noise")
    assert rc == 2 and out == ""
    assert err.startswith("slampilot fit-noise: error: expected DATASET: mrclam, log")
    assert err.count("\n") == 1


@pytest.mark.parametrize("step", ["20", "1e-7"])
def test_a_step_out_of_range_names_its_flag(folder, tmp_path, capsys, step):
    """The fragment's robot.dt is the step, so a step the config refuses (below 1e-6 s) is
    refused before the fit, and the earlier fragment at --out is kept."""
    out = tmp_path / "n.toml"
    out.write_text("[robot]\ndt = 0.2\n")
    rc, _, err = _fit(capsys, folder, out, "--step", step)
    _one_line_error(rc, err, "--step", "robot.dt")
    assert out.read_text() == "[robot]\ndt = 0.2\n"


def test_a_data_folder_named_with_a_newline_gives_a_fragment_that_loads(tmp_path, capsys):
    """The folder's name is the fragment's provenance: escaped, not written raw into TOML."""
    data = tmp_path / "bad\nname\t\x7f"
    write_log(data, simulate_log(seconds=120.0, seed=11))
    out = tmp_path / "n.toml"
    rc, _, err = _fit(capsys, data, out, "--segments", "10", "--interval", "hessian")
    assert rc == 0, err
    assert tomllib.loads(out.read_text())["provenance"]["dataset"] == data.name
    load_config(out)


def test_a_latency_that_is_not_a_number_is_a_usage_error(folder, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's exit, as for any flag's type
        _fit(capsys, folder, tmp_path / "n.toml", "--latency", "soon")
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.strip().splitlines()) == 1 and "--latency" in err
    assert not (tmp_path / "n.toml").exists()


def _undated(fragment: Path) -> list[str]:
    """A fragment's lines but the date of the fit."""
    return [ln for ln in fragment.read_text().splitlines() if not ln.startswith("date")]


@pytest.mark.slow
def test_fits_in_worker_processes_are_those_made_here(tmp_path, capsys):
    """--workers 2 with two robots runs their estimates, then all their bootstrap refits, in
    spawned processes: the same fits, fragment and table as one after another here; only the
    counts of evaluations grow (the refits there do not share one cache)."""
    data = tmp_path / "two"
    log = simulate_log(seconds=400.0, seed=12, latency=0.1)
    write_log(data, log, robot=1)
    write_log(data, log, robot=2)
    out, evaluations = {}, {}
    for w in (1, 2):
        rc, text, err = _run(capsys, "fit-noise", "mrclam", data, "--robot", "2", "--robots",
                             "1,2", "--bootstrap", "2", "--segments", "20", "--workers", w,
                             "--out", tmp_path / f"w{w}.toml", "--json", tmp_path / f"w{w}.json",
                             "--quiet")
        assert rc == 0, err
        fits = json.loads((tmp_path / f"w{w}.json").read_text())["fits"]
        for f in fits:
            f.pop("runtime_s")
        evaluations[w] = [f.pop("evaluations") for f in fits]
        out[w] = (fits, [ln for ln in text.splitlines()
                         if not ln.startswith(("fit time", "wrote")) and "evaluations" not in ln])
    assert out[1] == out[2]
    assert [f["robot"] for f in out[2][0]] == [1, 2]
    # the same log, each robot's own child of the seed: different bootstrap resamples
    assert out[1][0][0]["replicates"] != out[1][0][1]["replicates"]
    assert all(e2 > e1 > 0 for e1, e2 in zip(evaluations[1], evaluations[2]))
    assert _undated(tmp_path / "w1.toml") == _undated(tmp_path / "w2.toml")


@pytest.mark.slow
def test_one_robots_refits_in_worker_processes_are_those_made_here(tmp_path, capsys):
    """--workers 2 with one robot runs its bootstrap refits in two spawned processes: the same
    fit, replicates, fragment and table as one after another here; only the count of
    evaluations grows (the refits in workers do not share one cache, and that they ran there
    shows in it)."""
    data = tmp_path / "one"
    write_log(data, simulate_log(seconds=400.0, seed=12, latency=0.1), robot=1)
    out, evaluations = {}, {}
    for w in (1, 2):
        rc, text, err = _run(capsys, "fit-noise", "mrclam", data, "--robot", "1", "--bootstrap",
                             "3", "--segments", "20", "--workers", w, "--out",
                             tmp_path / f"w{w}.toml", "--json", tmp_path / f"w{w}.json",
                             "--quiet")
        assert rc == 0, err
        (fit,) = json.loads((tmp_path / f"w{w}.json").read_text())["fits"]
        fit.pop("runtime_s")
        evaluations[w] = fit.pop("evaluations")
        out[w] = (fit, [ln for ln in text.splitlines()
                        if not ln.startswith(("fit time", "wrote")) and "evaluations" not in ln])
    assert out[1] == out[2]
    assert len(out[2][0]["replicates"]["rows"]) == 3
    assert evaluations[2] > evaluations[1] > 0  # the refits did run in the workers
    assert _undated(tmp_path / "w1.toml") == _undated(tmp_path / "w2.toml")


@pytest.mark.slow
def test_a_robots_fit_does_not_depend_on_the_robots_beside_it(tmp_path, capsys):
    """Robot 2's bootstrap draws from its own child of the seed: alone, after robot 1 or before
    it, its fit and its fragment are the same."""
    data = tmp_path / "two"
    write_log(data, simulate_log(seconds=400.0, seed=12), robot=1)
    write_log(data, simulate_log(seconds=400.0, seed=13), robot=2)
    fits = {}
    for robots in ("2", "1,2", "2,1"):
        rc, _, err = _run(capsys, "fit-noise", "mrclam", data, "--robot", "2", "--robots",
                          robots, "--bootstrap", "3", "--segments", "20", "--out",
                          tmp_path / f"r{robots}.toml", "--json", tmp_path / f"r{robots}.json",
                          "--quiet")
        assert rc == 0, err
        fit = next(f for f in json.loads((tmp_path / f"r{robots}.json").read_text())["fits"]
                   if f["robot"] == 2)
        fit.pop("runtime_s")
        fits[robots] = fit
    assert fits["1,2"] == fits["2"] and fits["2,1"] == fits["2"]
    # and the fragment written is robot 2's fit, wherever --robots puts it
    assert _undated(tmp_path / "r1,2.toml") == _undated(tmp_path / "r2.toml") == \
        _undated(tmp_path / "r2,1.toml")


@pytest.mark.parametrize("workers", ["0", "100000"])
def test_workers_below_one_or_past_the_machine_are_one_line_errors(folder, tmp_path, capsys,
                                                                   workers):
    """The training's rule: from 1 to a few processes per core, refused before the work."""
    rc, out, err = _fit(capsys, folder, tmp_path / "n.toml", "--workers", workers)
    _one_line_error(rc, err, "--workers")
    assert not (tmp_path / "n.toml").exists()


def test_interval_choices_are_the_librarys():
    from slampilot.cli.fit_noise import INTERVALS
    from slampilot.realdata.noisefit import INTERVALS as LIBRARY

    assert INTERVALS == LIBRARY


def test_a_bootstrap_interval_draws_replicates_by_default(folder, tmp_path, capsys,
                                                          monkeypatch):
    """``--interval percentile`` without ``--bootstrap`` draws DEFAULT_REPLICATES (2 here, to
    keep the test short); the sandwich draws none; both print their kind and report the
    sandwich's covariance."""
    from slampilot.realdata import noisefit

    monkeypatch.setattr(noisefit, "DEFAULT_REPLICATES", 2)
    for kind, replicates in (("percentile", 2), ("sandwich", 0)):
        rc, out, err = _run(capsys, "fit-noise", "mrclam", folder, "--robot", "1", "--interval",
                            kind, "--segments", "20", "--cross-terms", "none", "--latency",
                            "none", "--out", tmp_path / f"{kind}.toml", "--json",
                            tmp_path / f"{kind}.json", "--quiet")
        assert rc == 0, err
        assert f"[95% {kind} interval]" in out
        fit = json.loads((tmp_path / f"{kind}.json").read_text())["fits"][0]
        assert fit["bootstrap"] == replicates and fit["interval"] == kind
        assert len(fit["covariance"]) == len(fit["free"]) == 4
    # The percentile fit's intervals are its replicates' (the fragment records them too).
    frag = tomllib.loads((tmp_path / "percentile.toml").read_text())
    assert frag["provenance"]["interval"] == "percentile"
    assert frag["provenance"]["bootstrap"] == 2
