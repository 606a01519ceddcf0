"""The config fragment of a noise fit: the TOML file ``slampilot fit-noise`` writes and
``train``, ``evaluate``, ``drive``, ``explore`` and ``replay`` take as a config.

``[robot] dt`` (the step the motion coefficients are per), ``[noise]``, ``[sensor]`` (the fitted
stds, the reach :func:`~slampilot.realdata.noisefit.sensor_geometry` found, the latency) and a
``[provenance]`` table, which the config loader accepts and ignores.
"""

from __future__ import annotations

from ..config import toml_value
from .noisefit import MOTION, PARAMS, NoiseFit


def config_fragment(fit: NoiseFit, dataset: str, date: str) -> str:
    """The TOML config fragment of a fit: ``[robot] dt`` (the step the coefficients are per),
    ``[noise]``, ``[sensor]`` (the fitted stds and the reach :func:`sensor_geometry` found)
    and a ``[provenance]`` table (which the config loader accepts and ignores) with the data,
    the robot, the date and the figures.

    Any key not given keeps its default when the fragment is loaded as a config.
    """
    v = fit.values
    ho = fit.heldout
    prov = {"source": "slampilot fit-noise", "dataset": dataset, "robot": fit.robot,
            "date": date, "filter_kind": fit.kind, "step_s": fit.step_s,
            "fit_fraction": fit.fit_fraction, "updates": fit.updates,
            "loglik": fit.loglik, "loglik_spec_defaults": fit.loglik_spec,
            "loglik_gain": fit.loglik_gain,
            "cross_terms_identified": bool(fit.cross_terms["identified"]),
            "bootstrap": fit.bootstrap, "interval": fit.interval, "segments": fit.segments,
            "geometry_quantile": fit.geometry["quantile"]}
    if fit.cross_terms["lr"] is not None:
        prov["cross_terms_lr"] = fit.cross_terms["lr"]
    if fit.latency_test.get("lr") is not None:
        prov.update(latency_identified=bool(fit.latency_test["identified"]),
                    latency_lr=fit.latency_test["lr"])
    if ho.get("updates"):
        prov.update(heldout_updates=ho["updates"], heldout_mean_nis=ho["mean_nis"],
                    heldout_band=list(ho["band"]), heldout_inside=ho["inside"])
    lines = [f"# Noise of MRCLAM robot {fit.robot}, fitted from its log by slampilot fit-noise "
             f"(maximum innovation likelihood).",
             f"# Motion coefficients are per robot.dt = {fit.step_s:g} s step; use with "
             f"--config.", "", "[robot]", f"dt = {toml_value(fit.step_s)}", "", "[noise]"]
    lines += [f"{n} = {toml_value(v[n])}" for n in MOTION]
    lines += ["", "[sensor]", f"range_std = {toml_value(v['range_std'])}",
              f"bearing_std = {toml_value(v['bearing_std'])}",
              f"max_range = {toml_value(fit.geometry['max_range'])}",
              f"min_range = {toml_value(fit.geometry['min_range'])}",
              f"fov_deg = {toml_value(fit.geometry['fov_deg'])}",
              f"latency = {toml_value(float(fit.latency))}", "", "[provenance]"]
    lines += [f"{k} = {toml_value(x)}" for k, x in prov.items()]
    for n in PARAMS:
        if fit.intervals.get(n) is not None:
            lines.append(f"interval_{n} = {toml_value(list(fit.intervals[n]))}")
    if fit.latency_interval is not None:
        lines.append(f"interval_latency = {toml_value(list(fit.latency_interval))}")
    return "\n".join(lines) + "\n"
