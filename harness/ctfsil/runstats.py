"""Timing and accuracy of a SIL run: controller compute time, latencies, loop period, real-time
factor and health counters from the log (`timing`, docs/sil.md), and the SIL run against the
reference closed loop (`accuracy`)."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from . import model
from .closedloop import trajectory
from .scenario import NX, STATE_NAMES

ACCURACY_TOL = 1e-6  # SIL vs reference, relative to each component's scale


# ---------------------------------------------------------------------------------------------
# timing


def _stats(a: np.ndarray, scale: float = 1.0) -> dict[str, float] | None:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return None
    a = a * scale
    return {"n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(np.max(a)), "mean": float(np.mean(a))}


def _first_by(key: np.ndarray, values: np.ndarray) -> dict[int, float]:
    """key -> value of the first occurrence of each key (log order)."""
    out: dict[int, float] = {}
    for k, v in zip(key.tolist(), values.tolist()):
        if k not in out:
            out[k] = v
    return out


def timing(log: Any, run: Mapping[str, Any] | None, period_s: float) -> dict[str, Any]:
    """Timing figures of a SIL log (logio.LogData) and its run.json (docs/sil.md, Reading
    the report (b)). The real-time factor is simulated time over wall time: simulated time
    is the count of distinct state seqs (END_OF_RUN aside; a re-sent state is the same
    step) times the control period `period_s`, wall time the plant's summary wall_s, else
    the span of the states' wall_ns."""
    run = run or {}
    st, cm, he = log.state, log.command, log.health
    out: dict[str, Any] = {"mode": run.get("mode", "lockstep"), "speed": run.get("speed")}
    out["compute_us"] = _stats(np.asarray(cm.get("compute_ns", [])), 1e-3)
    seq = np.asarray(st.get("seq", []))
    flags = np.asarray(st.get("flags", []))
    resend = np.asarray(st.get("resend", []))
    normal = (flags & 1) == 0 if flags.size else np.zeros(0, bool)
    first = normal & (resend == 0) if resend.size else normal
    out["states"] = int(normal.sum())  # state messages, re-sends included
    out["state_resends"] = int((normal & (resend > 0)).sum()) if resend.size else 0
    out["end_of_run_messages"] = int((~normal).sum()) if flags.size else 0
    out["commands"] = int(len(cm.get("seq", [])))
    # latency measured by the logger's receive clock (us): state k -> command answering k
    if len(seq) and len(cm.get("state_seq", [])) and "log_us" in st and "log_us" in cm:
        s_t = _first_by(seq[first], np.asarray(st["log_us"])[first])
        c_t = _first_by(np.asarray(cm["state_seq"]), np.asarray(cm["log_us"]))
        ks = sorted(set(s_t) & set(c_t))
        lat = np.array([c_t[k] - s_t[k] for k in ks], dtype=float)
        out["latency_state_to_command_us"] = _stats(lat)
        nxt = [(c_t[k], s_t[k + 1]) for k in ks if k + 1 in s_t]
        if nxt:
            plant = np.array([b - a for a, b in nxt], dtype=float)
            out["plant_step_command_to_next_state_us"] = _stats(plant)
        if run.get("mode", "lockstep") == "lockstep":
            rt = [s_t[k + 1] - s_t[k] for k in ks if k + 1 in s_t]
            out["round_trip_state_to_next_state_us"] = _stats(np.array(rt, dtype=float))
        out["latency_note"] = ("measured with the logger's receive times, which the udp-logger "
                               "takes from the kernel (SO_TIMESTAMPNS: one clock, the same "
                               "loopback path for both messages); lcm-logger's are its own "
                               "read times and include its delivery jitter")
    if len(seq) and "wall_ns" in st:
        w = np.asarray(st["wall_ns"], dtype=float)[first]
        if w.size > 1:
            out["state_publish_interval_us"] = _stats(np.diff(w), 1e-3)
    # real-time factor: one simulated step per distinct seq, however often it was sent
    steps = int(np.unique(seq[normal]).size) if seq.size == normal.size else 0
    out["simulated_steps"] = steps
    sim_s = steps * period_s
    wall = None
    summ = run.get("sim_summary") or {}
    if summ.get("wall_s"):
        wall = float(summ["wall_s"])
    elif len(seq) and "wall_ns" in st and len(st["wall_ns"]) > 1:
        wall = float((np.max(st["wall_ns"]) - np.min(st["wall_ns"])) * 1e-9)
    out["simulated_s"] = sim_s
    out["wall_s"] = wall
    out["real_time_factor"] = (sim_s / wall) if wall else None
    if summ:
        out["plant_summary"] = summ
    # paced: command period jitter
    if run.get("mode") == "paced" and run.get("speed") and len(cm.get("log_us", [])) > 2:
        dtw = period_s / float(run["speed"]) * 1e6
        iv = np.diff(np.asarray(cm["log_us"], dtype=float))
        out["command_interval_us"] = _stats(iv)
        out["command_jitter_us"] = _stats(np.abs(iv - dtw))
        out["nominal_period_us"] = dtw
    # health counters: the last (final) health message
    if len(he.get("seq", [])):
        i = int(np.argmax(np.asarray(he["seq"])))
        out["health"] = {k: int(np.asarray(he[k])[i]) for k in
                         ("steps", "overruns", "deadline_slips", "stale_inputs", "rejected",
                          "duplicates", "last_error", "mode") if k in he}
        if "flags" in he:
            out["health"]["final"] = bool(int(np.asarray(he["flags"])[i]) & 1)
        out["health_messages"] = int(len(he["seq"]))
    if len(cm.get("flags", [])):
        f = np.asarray(cm["flags"])
        out["command_flags"] = {"limit_thrust": int(((f & 1) > 0).sum()),
                                "limit_torque": int(((f & 2) > 0).sum()),
                                "limit_charge": int(((f & 4) > 0).sum()),
                                "stale": int(((f & 8) > 0).sum()),
                                "safe": int(((f & 16) > 0).sum()),
                                "input_error": int(((f & 32) > 0).sum())}
    return out


# ---------------------------------------------------------------------------------------------
# accuracy


NO_ACCURACY_WITH_SENSORS = (
    "the scenario has sensors: the flight software flies on its navigation estimate, the "
    "reference closed loop on the perfect state, so their trajectories differ by what the "
    "estimate costs and a tolerance on the difference would judge nothing; the navigation "
    "section judges the estimate against the truth (docs/navigation.md §4), the claims judge "
    "the trajectory")


def accuracy(sil: Any, ref: Any, scenario: Any, window_steps: int | None = None,
             tol: float = ACCURACY_TOL) -> dict[str, Any]:
    """Largest difference between the SIL trajectory and the reference closed loop over the
    first `window_steps` steps (both truth/state arrays), per state component relative to
    the component's scale = max(|X_i - Xr_i|) over the window (both runs; floored at 1e-12
    |Xr_i| + 1e-300), and of the commands relative to their largest magnitude."""
    if getattr(scenario, "has_sensors", False):
        return {"steps": 0, "note": NO_ACCURACY_WITH_SENSORS}
    p = model.PlantParams.from_scenario(scenario)
    Xr = model.target_state(p, scenario)
    s_seq, _, s_X = trajectory(sil)
    r_seq, _, r_X = trajectory(ref)
    n = min(len(s_X), len(r_X))
    if window_steps is not None:
        n = min(n, int(window_steps) + 1)
    if n == 0:
        return {"steps": 0, "note": "no common steps"}
    if not (np.array_equal(s_seq[:n], np.arange(n)) and np.array_equal(r_seq[:n], np.arange(n))):
        return {"steps": 0, "note": "the sequence numbers are not 0..n-1"}
    A, B = s_X[:n], r_X[:n]
    scale = np.maximum(np.max(np.abs(A - Xr), axis=0), np.max(np.abs(B - Xr), axis=0))
    scale = np.maximum(scale, 1e-12 * np.abs(Xr) + 1e-300)
    d = np.abs(A - B)
    rel = d / scale
    worst = np.max(rel, axis=0)
    kw = np.argmax(rel, axis=0)
    comp = {STATE_NAMES[i]: {"max_abs": float(np.max(d[:, i])), "scale": float(scale[i]),
                             "max_rel": float(worst[i]), "at_step": int(kw[i])}
            for i in range(NX)}
    out: dict[str, Any] = {"steps": int(n - 1), "states_compared": int(n), "tol": tol,
                           "components": comp, "max_rel": float(np.max(worst)),
                           "within_tol": bool(np.max(worst) <= tol),
                           "first_step_over_tol": (int(np.nonzero(np.max(rel, axis=1) > tol)[0][0])
                                                   if np.any(rel > tol) else None)}
    # commands
    cs, cr = sil.command, ref.command
    if len(cs.get("state_seq", [])) and len(cr.get("state_seq", [])):
        si = _first_index(np.asarray(cs["state_seq"]))
        ri = _first_index(np.asarray(cr["state_seq"]))
        ks = [k for k in range(n - 1) if k in si and k in ri]
        if ks:
            cmp = {}
            for f in ("thrust_N", "torque_Nm", "q_C", "u"):
                a = np.asarray(cs[f])[[si[k] for k in ks]]
                b = np.asarray(cr[f])[[ri[k] for k in ks]]
                sc = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), 1e-300)
                cmp[f] = {"max_abs": float(np.max(np.abs(a - b))),
                          "max_rel": float(np.max(np.abs(a - b)) / sc), "scale": sc}
            out["commands"] = cmp
    return out


def _first_index(keys: np.ndarray) -> dict[int, int]:
    out: dict[int, int] = {}
    for i, k in enumerate(keys.tolist()):
        out.setdefault(k, i)
    return out
