"""What the command line prints: plain-text renderings of the library's results."""

from __future__ import annotations

import json

from ..evaluation.report import METRICS


def policy_info(policy, config: bool = True, top: int = 5) -> str:
    """:meth:`Policy.info` as text; ``top`` most frequent training labels per step."""
    d = policy.info()
    if d.get("policy_kind") == "network":
        return network_info(policy, d, config)
    lines = [f"{d['format']} format {d['format_version']} "
             f"(written by slampilot {d['library_version']})",
             f"horizon T = {d['horizon']}, lookahead {d['lookahead']} waypoints "
             f"({d['features']} features), {d['actions']} actions",
             f"svm: C = {d['svm']['C']:g}, gamma = {d['svm']['gamma']:g}",
             "",
             f"{'step':<6}{'kind':<10}{'classes':>8}{'SVs':>8}{'samples':>9}{'seconds':>10}"
             f"  top labels (count)"]
    for s in d["steps"]:
        counts = s["label_counts"] or {}
        try:
            ranked = sorted(counts.items(), key=lambda kv: (-int(kv[1]), int(kv[0])))
            top_txt = ", ".join(f"{a} ({n})" for a, n in ranked[:top])
        except (TypeError, ValueError):
            top_txt = "?"
        samples = "-" if s["samples"] is None else str(s["samples"])
        secs = s["seconds"]
        secs = f"{secs:.2f}" if isinstance(secs, (int, float)) else "-"
        lines.append(f"{'pi_' + str(s['step']):<6}{s['kind']:<10}{s['classes']:>8}"
                     f"{s['support_vectors']:>8}{samples:>9}{secs:>10}  {top_txt or '-'}")
    others = {k: v for k, v in d["training"].items() if k != "steps"}
    if others:
        lines.append("")
        lines.append("training: " + json.dumps(others, sort_keys=True))
    if config:
        lines.append("")
        lines.append("config:")
        lines.extend("  " + ln if ln else "" for ln in policy.config.to_toml().splitlines())
    return "\n".join(lines) + "\n"

def network_info(policy, d: dict, config: bool) -> str:
    """A network policy's :meth:`~slampilot.learning.network_policy.NetworkPolicy.info` as
    text."""
    layers = " -> ".join([str(d["inputs"])] + [f"{o} {a}" for _, o, a in d["layers"]])
    lines = [f"{d['format']} format {d['format_version']}, network policy "
             f"(written by slampilot {d['library_version']})",
             f"trained by {d['algo']}, horizon T = {d['horizon']}, lookahead {d['lookahead']} "
             f"waypoints{', legs remaining in the input' if d['remaining_in_obs'] else ''}",
             f"layers: {layers}; head {d['head']}; {d['parameters']} parameters"]
    if d["bounds"] is not None:
        lines.append(f"spline parameters (m0, delta, m1) in {d['bounds'][0]} .. {d['bounds'][1]}")
    if d["training"]:
        lines.append("training: " + json.dumps(d["training"], sort_keys=True))
    if config:
        lines.append("")
        lines.append("config:")
        lines.extend("  " + ln if ln else "" for ln in policy.config.to_toml().splitlines())
    return "\n".join(lines) + "\n"

# -- saving ---------------------------------------------------------------------------------


def evaluation_report(rep: dict) -> str:
    """The table ``slampilot evaluate`` prints, from the report's JSON form."""

    def num(x, w=9):
        return f"{'-':>{w}}" if x is None else f"{x:{w}.4g}"

    def ci(c):
        return f"[{'-':>7}, {'-':>7}]" if c[0] is None else f"[{c[0]:7.4g}, {c[1]:7.4g}]"

    lines = [f"{rep['trials']} trials of {rep['legs']} legs, landmarks "
             f"{','.join(map(str, rep['landmark_counts']))}, seed {rep['seed']}; "
             f"mean [95% t-interval]", ""]
    head = f"{'controller':<10}" + "".join(f" {m:>27}" for m in METRICS) + \
        f" {'failures':>8} {'ms/decision':>11}"
    lines += [head, "-" * len(head)]
    for name, c in rep["controllers"].items():
        row = f"{name:<10}" + "".join(f" {num(c[m]['mean'])} {ci(c[m]['ci95'])}" for m in METRICS)
        lines.append(row + f" {c['failures']:8d} {num(c['decision_ms'], 11)}")
    if "fraction_better" in rep:
        lines += ["", "fraction of trials in which learned beats hand [Wilson 95%]:",
                  f"{'landmarks':<10}" + "".join(f" {m:>27}" for m in METRICS)]

        def cell(f):
            # None where no trial has the metric (map NEES with no landmark mapped)
            if f["value"] is None:
                return f"    {'-':>6} [{'-':>5}, {'-':>5}]"
            return f"    {f['value']:6.3f} [{f['ci95'][0]:.3f}, {f['ci95'][1]:.3f}]"

        def frow(label, fb):
            return f"{label:<10}" + "".join(cell(fb[m]) for m in METRICS)

        for n, d in rep["by_landmarks"].items():
            lines.append(frow(f"{n} ({d['trials']})", d["fraction_better"]))
        lines.append(frow("all", rep["fraction_better"]))
        for other, fb in rep.get("learned_beats", {}).items():
            if other != "hand":
                lines.append(frow(f"vs {other}", fb))
        pred = (rep.get("fraction_better_if_consistent") or {}).get("pose_error_sq")
        if pred is not None:
            lines += ["", f"learned beats hand on true pose error in "
                          f"{rep['fraction_better']['pose_error_sq']['value']:.3f} of trials; "
                          f"consistent filters with the final pose covariances would in "
                          f"{pred:.3f} (one error is one draw around the covariance)"]
    if "oracle_gain_fraction" in rep:
        gci = rep.get("oracle_gain_fraction_ci95") or [None, None]
        lines += ["", "learned's share of the oracle's gain over hand, (hand - learned) / "
                      f"(hand - oracle), mean pose uncertainty: "
                      f"{num(rep['oracle_gain_fraction'], 0)} {ci(gci)} (bootstrap); "
                      f"with medians: {num(rep.get('oracle_gain_fraction_median'), 0)}",
                  f"decision time oracle / learned: {num(rep['decision_speedup_vs_oracle'], 0)}x "
                  f"batched, {num(rep.get('decision_speedup_vs_oracle_single'), 0)}x one state "
                  f"at a time"]
    return "\n".join(lines) + "\n"


def replay_report(result) -> str:
    """The per-landmark table of ``slampilot replay``."""
    outliers = set(result.outliers)
    errors = {d["subject"]: d["error_m"] for d in result.per_landmark}
    out = [f"MRCLAM replay, robot {result.robot}", "subject  error_m  flag"]
    seen = result.seen if result.seen is not None else [False] * len(result.subjects)
    for subj, mapped in zip(result.subjects.tolist(), list(seen)):
        if subj in errors:
            flag = "OUTLIER" if subj in outliers else ""
            out.append(f"{subj:7d}  {errors[subj]:7.3f}  {flag}".rstrip())
        elif mapped:
            out.append(f"{subj:7d}  {'-':>7}  mapped, no ground truth")
        else:
            out.append(f"{subj:7d}  {'-':>7}  not mapped")
    out += [f"landmarks mapped: {result.landmarks_mapped}",
            f"median error:     {result.median_error_m:.3f} m",
            f"RMSE:             {result.rmse_m:.3f} m "
            f"(without outliers {result.rmse_inliers_m:.3f} m)",
            f"outliers:         {', '.join(map(str, result.outliers)) or 'none'}",
            f"mean NIS:         {result.mean_nis:.2f} over {result.updates} updates "
            f"(2 dof; {result.kind} filter)",
            f"sensor latency:   {result.latency:.3f} s (sightings placed that long before "
            f"their stamps)",
            f"runtime:          {result.runtime_s:.3f} s "
            f"(filter only; {result.updates} updates, {result.gated} gated)"]
    return "\n".join(out) + "\n"


#: The metrics of a drive, one row each in ``drive``'s report and ``drive --versus``'s table:
#: metric, format, what it is.
_DRIVE_ROWS = (("pose_uncertainty", ".5f", "trace of pose covariance"),
               ("map_uncertainty", ".4f", "landmarks' traces, unseen at the prior"),
               ("map_sse", ".4f", "m^2, unseen at the prior"),
               ("pose_error_sq", ".5f", "true, m^2 + rad^2"),
               ("pose_nees", ".3f", "a consistent filter averages 3"),
               ("map_nees", ".3f", "per dof over seen landmarks; consistent: 1"),
               ("path_length_m", ".2f", ""),
               ("steps", "d", ""),
               ("failures", "d", ""))


def _drive_cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def drive_report(summary: dict) -> str:
    """The metrics ``slampilot drive`` prints: a row each, then the actions."""
    s = summary
    lines = [f"controller        {s['controller']}   (seed {s['seed']}, {s['legs']} legs)"]
    for key, fmt, what in _DRIVE_ROWS:
        if key == "pose_error_sq":  # one controller: room for the true error's two parts
            what = (f"true: position {s['position_error_sq']:.5f} m^2 + heading "
                    f"{s['heading_error_sq']:.5f} rad^2")
        lines.append(f"{key:<18}{_drive_cell(s[key], fmt)}" + (f"  ({what})" if what else ""))
    lines.append(f"{'actions':<18}{' '.join(map(str, s['actions']))}")
    return "\n".join(lines) + "\n"


def drive_comparison_report(summary: dict) -> str:
    """What ``slampilot drive --versus`` prints: one column per controller on the same trial,
    the lowest of each uncertainty and error row marked ``*``, then each one's actions."""
    rows = [summary, *summary["versus"]]
    width = max(12, *(len(r["controller"]) + 2 for r in rows))
    lines = [f"seed {summary['seed']}, {summary['legs']} legs: the same trial, world and noise",
             f"{'':<18}" + "".join(f"{r['controller']:>{width}}" for r in rows)]
    lowest = ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq")
    for key, fmt, what in _DRIVE_ROWS:
        vals = [r[key] for r in rows]
        best = min(vals) if key in lowest else None
        cells = "".join(f"{'-':>{width}}" if v is None else
                        f"{_drive_cell(v, fmt) + ('*' if v == best else ' '):>{width}}"
                        for v in vals)
        lines.append((f"{key:<18}{cells}" + (f"   ({what})" if what else "")).rstrip())
    lines += [f"actions {r['controller']}: {' '.join(map(str, r['actions']))}" for r in rows]
    return "\n".join(lines) + "\n"


def num_or_dash(v, width: int = 8) -> str:
    return f"{'-':>{width}}" if v is None else f"{v:>{width}.2f}"


def exploration_report(r: dict) -> str:
    """What ``slampilot explore`` prints: one run's metrics, or a comparison's table."""
    if "pairs" in r:
        hdr = (f"{'pair':<34}{'coverage':>10}{'cov/100m':>10}{'map_sse':>10}{'pose_err':>10}"
               f"{'trace':>9}{'NEES':>8}{'collide':>9}{'exits':>7}{'metres':>8}")
        lines = [f"{r['worlds']} worlds, budget {r['budget_m']:g} m, seed {r['seed']} "
                 f"(means; 95% intervals in the JSON)", hdr]
        for name, p in r["pairs"].items():
            lines.append(f"{name:<34}{p['coverage']['mean']:>10.3f}"
                         f"{100 * p['coverage_per_metre']['mean']:>10.3f}"
                         f"{p['map_sse']['mean']:>10.3f}{p['pose_error_sq']['mean']:>10.4f}"
                         f"{p['pose_trace']['mean']:>9.4f}{num_or_dash(p['pose_nees']['mean'])}"
                         f"{p['collisions_total']:>9}{p['corridor_exits_total']:>7}"
                         f"{p['path_length_m']['mean']:>8.1f}")
        pred = r.get("fraction_better_if_consistent", {})
        for vs, d in r["fraction_better"].items():
            p = (pred.get(vs) or {}).get("pose_error_sq")
            lines.append(f"{vs}: first better on pose_error_sq "
                         f"{d['pose_error_sq']['value']:.2f}"
                         + ("" if p is None else f" (consistent filters: {p:.2f})")
                         + f", pose_trace {d['pose_trace']['value']:.2f}, map_sse "
                           f"{d['map_sse']['value']:.2f}, coverage/m "
                           f"{d['coverage_per_metre']['value']:.2f}")
        return "\n".join(lines) + "\n"
    lines = [f"planner            {r['planner']}   controller {r['controller']}   (seed "
             f"{r['seed']}, stopped: {r['stop_reason']})",
             f"coverage           {r['coverage']:.3f}  of the free cells",
             f"path_length_m      {r['path_length_m']:.1f}  (budget {r['budget_m']:g}, "
             f"{r['legs']} legs)",
             f"landmarks_mapped   {r['landmarks_mapped']}",
             f"map_sse            {r['map_sse']:.4f} m^2",
             f"pose_error_sq      {r['pose_error_sq']:.5f}  (true)",
             f"pose_trace         {r['pose_trace']:.5f}",
             *([f"pose_nees          {r['pose_nees']:.3f}  (3 dof; 3 when the trace is honest)"]
               if "pose_nees" in r else []),
             f"collisions         {r['collisions']}",
             f"corridor_exits     {r['corridor_exits']}",
             f"replans            {r['replans_for_obstacles']}  (plans cut by a found obstacle)",
             *([f"legs_cut           {r['legs_cut']}  (legs ended when the estimate jumped)"]
               if r.get("legs_cut") else []),
             f"decision           {r['decision_ms_per_leg']:.1f} ms per leg (planner + "
             f"controller)"]
    return "\n".join(lines) + "\n"


def legs_lines(r: dict) -> list[str]:
    """The engine-against-reference lines of a bench result (``slampilot bench`` and the full
    harness ``benchmarks/engine.py`` both print them)."""
    L = r["legs"]
    lines = [
        f"legs (default config, {L['landmarks']} landmarks, {L['mean_steps_per_leg']:.1f} "
        f"steps/leg, fresh filters, random actions)",
        f"  engine     {r['legs_per_second']:10.1f} legs/s   ({L['engine_legs']} legs, "
        f"{L['threads']} threads)",
    ]
    if r["reference_legs_per_second"]:
        lines += [f"  reference  {r['reference_legs_per_second']:10.2f} legs/s   "
                  f"({L['reference_legs']} legs, one at a time)",
                  f"  ratio      {r['speedup_vs_reference']:10.1f} x        "
                  f"({'agree' if L['agree'] else 'DISAGREE'}, max |diff| "
                  f"{L['max_abs_diff']:.2g})"]
    return lines


def bench_report(r: dict) -> str:
    """The summary of :func:`slampilot.bench.run_bench`."""
    d, p, pol = r["decisions"], r["protocol"], r["policy"]
    lines = legs_lines(r)
    f = r.get("filters")
    if f:
        lines.append(f"  filters    {f['default']['legs_per_second']:10.1f} legs/s default "
                     f"({f['default']['kind']}, first look {f['default']['sense_at_start']}) vs "
                     f"{f['textbook']['legs_per_second']:.1f} textbook ekf on the same legs: "
                     f"{f['cost_ratio']:.2f}x the time")
        t = f["textbook"]
        if t.get("speedup_vs_reference"):
            lines.append(f"  textbook   {t['legs_per_second']:10.1f} legs/s against the "
                         f"reference's {t['reference_legs_per_second']:.2f}: "
                         f"{t['speedup_vs_reference']:.1f} x "
                         f"({'agree' if t['agree'] else 'DISAGREE'}, max |diff| "
                         f"{t['max_abs_diff']:.2g})")
    c = r.get("cost_model")
    if c:
        m = c["machine"]
        lines.append("cost model (one thread; filter flops counted from the kernel)")
        for name in ("default", "textbook"):
            k = c[name]
            lines.append(f"  {name:<10} {k['achieved_gflops']:10.2f} GFLOP/s "
                         f"({k['flops_per_leg']:,.0f} flops/leg at mean n = "
                         f"{k['mean_n_at_update']:.1f}, "
                         f"{k['engine_legs_per_second']:.0f} legs/s): {k['fraction_of_peak']:.1%} "
                         f"of the peak")
        lines.append(f"  peak       {c['default']['peak_gflops_per_core']:10.2f} GFLOP/s per core "
                     f"(the update on whole rows {m['numba_full_rows_update_gflops']:.2f}, dgemm "
                     f"{m['dgemm_small_n']}x{m['dgemm_small_n']} "
                     f"{m['dgemm_small_loop_gflops']:.2f}); "
                     f"the engine's own passes at n = {m['numba_rank2_update_n']}: "
                     f"{m['numba_rank2_update_gflops']:.2f} textbook, "
                     f"{m['numba_invariant_update_gflops']:.2f} invariant")
    src = pol.get("source", "")
    if "seconds" in pol:
        src += f": {pol['seconds']:.1f} s, {pol['fit_seconds']:.2f} s SVM fit"
    cnt = p["counts"]
    lines += [
        f"{r['policy_horizon']}-step policy ({src}; {d['support_vectors']} support vectors, "
        f"{d['classes']} classes, {d['features']} features)",
        f"  single     {r['decision_ms']:10.3f} ms/decision (median of "
        f"{d['single_decisions']} Policy.act calls)",
        f"  batched    {r['batched_decisions_per_second']:10.0f} decisions/s "
        f"(act_batch on {d['batch_states']} states, one core)",
        f"paper protocol (T = {cnt['T']}, m1 = {cnt['m1']}, A = {cnt['actions']}): "
        f"{cnt['legs']:,} legs, {cnt['decisions']:,} batched decisions, {cnt['fits']} SVM fits",
        f"  projected  {r['projected_paper_T4_s']:10.1f} s on {p['cores']} cores, from the "
        f"legs/s and decision rates above (python benchmarks/engine.py projects from real "
        f"chunk times and adds the cost model)",
    ]
    x = r.get("exploration")
    if x:
        f, g = x["frontier"], x["infogain"]
        lines += [
            f"exploration ({x['obstacles']} obstacles, hand controller, {x['budget_m']:g} m)",
            f"  leg        {f['leg_ms']:10.1f} ms/leg with frontier ({f['engine_ms']:.1f} ms "
            f"of it the engine), {g['leg_ms']:.1f} ms/leg with infogain",
            f"  decision   {f['decision_ms']:10.2f} ms frontier, {g['decision_ms']:.2f} ms "
            f"infogain (median planner decision)"]
    lines.append(f"{r['wall_seconds']:.0f} s")
    return "\n".join(lines) + "\n"


def training_log(path) -> tuple[list[str], str | None]:
    """The lines of :func:`training_log_lines` for the log file ``path``, and what is wrong with
    it (None when it is usable): a log that is unreadable, not JSON or not shaped like a
    training log gives no lines and a reason, never an exception."""
    from ..learning.training import read_training_log

    log, problem = read_training_log(path)
    if problem:
        return [], problem
    lines = training_log_lines(log)
    if not lines and log["steps"]:
        return [], "not a training log (malformed steps)"
    return lines, None


def training_log_lines(log: dict) -> list[str]:
    """One line per PSDP step of a training log (``OUT.log.json``); [] for a log without
    usable steps."""
    steps = log.get("steps") if isinstance(log, dict) else None
    if not isinstance(steps, dict):
        return []
    out = []
    for t in sorted(steps, key=lambda k: int(k) if str(k).isdigit() else 0):
        s = steps[t]
        try:
            out.append(f"training log: pi_{int(t)}: {float(s['seconds']):.1f} s wall, "
                       f"{float(s['legs_per_second']):.0f} legs/s, SVM "
                       f"{float(s['svm_seconds']):.2f} s")
        except (KeyError, TypeError, ValueError):
            return []
    return out
