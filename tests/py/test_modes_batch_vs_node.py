"""The batch closed loop flies the flight software exactly as the LCM node does: the same
entry point (ctf_app_update) gives the same modes, reasons and commands for the same states.

A ctf-batch run of a stable scenario with faults injected into the state the flight software
is given (`--inject-state`: a NaN separation, a beta beyond the model's margin, a C at the
Moon's x) goes NOMINAL -> SAFE -> (recover_steps valid states later) NOMINAL twice. The same
states (the batch history's truth with the same injections applied here) are then sent to
the real `ctf-fsw run` node over LCM by the stand-in plant robust_driver.py, in a private
network namespace; the node's commands must carry the batch's mode and reason at every step,
and the same thrust, torques and charges bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctfsil import batch, codes, sil
from test_robust import drive_fsw_node
from test_sil import stable_scenario

STEPS = 40
INJECT = {10: (5, float("nan")), 25: (4, 1.6), 37: (0, 0.0)}  # step: (state index, value)
NAMES = ("x", "y", "z", "alpha", "beta", "eps", "xd", "yd", "zd", "alphad", "betad", "epsd")


def _num(v: float) -> float | str:
    return v if math.isfinite(v) else repr(v)  # "nan", "inf" for the driver


def test_batch_modes_equal_the_lcm_nodes(tmp_path: Path, no_leftovers) -> None:
    scn = stable_scenario(tmp_path / "stable.json")
    table = sil.make_table(scn, tmp_path / "table.bin")
    hist = tmp_path / "h.bin"
    inject = [f"{k}:{NAMES[i]}={v!r}" for k, (i, v) in INJECT.items()]
    r = batch.run(scn, table=table, history=hist, steps=STEPS,
                  extra=[a for s in inject for a in ("--inject-state", s)])
    assert r["returncode"] == 0, r
    h = batch.read_history(hist)
    assert h["records"] == STEPS
    mode, reason = h["mode"].astype(int), h["reason"].astype(int)
    # the batch's own modes follow the rules of fsw/core/ctf_app.h (recover_steps = 10)
    safe = np.zeros(STEPS, bool)
    safe[10:20] = safe[25:35] = safe[37:] = True
    assert np.array_equal(mode == codes.MODE_SAFE, safe), mode
    assert np.all(mode[~safe] == codes.MODE_NOMINAL)
    assert [codes.status_name(reason[k]) for k in (10, 19, 25, 34, 37)] == \
        ["E_INPUT_NONFINITE"] * 2 + ["E_INPUT_DOMAIN"] * 3
    assert np.all(reason[~safe] == 0)
    assert np.all(h["thrust_N"][safe] == 0.0) and np.all(h["q_C"][safe] == 0.0)

    X = h["X"].copy()
    for k, (i, v) in INJECT.items():
        X[k, i] = v
    cases = [{"name": f"k{k}", "seq": k, "tau": float(h["tau"][k]),
              "x": [_num(float(v)) for v in X[k]], "raw": None} for k in range(STEPS)]
    got = drive_fsw_node(tmp_path, table, cases, no_leftovers)["cases"]
    assert all(g["answered"] for g in got), [g["name"] for g in got if not g["answered"]]
    node_mode = np.array([g["mode"] for g in got])
    node_reason = np.array([g["reason"] for g in got])
    first = np.nonzero((node_mode != mode) | (node_reason != reason))[0]
    assert first.size == 0, (f"step {first[0]}: node mode {node_mode[first[0]]} reason "
                             f"{node_reason[first[0]]}, batch mode {mode[first[0]]} reason "
                             f"{reason[first[0]]}")
    assert np.array_equal(np.array([g["flags"] for g in got]), h["flags"].astype(int))
    assert np.array_equal(np.array([g["thrust"] for g in got]), h["thrust_N"])
    assert np.array_equal(np.array([g["torque"] for g in got]), h["torque_Nm"])
    assert np.array_equal(np.array([g["q"] for g in got]), h["q_C"])
    print(f"[ figure ] {STEPS} states with 3 injected faults: batch and LCM node agree on "
          f"every mode, reason, flag and command ({int(safe.sum())} SAFE steps)")
