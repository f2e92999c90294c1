"""The timing figures of the report (ctfsil.report.timing, docs/sil.md "Reading the report"
(b)) on synthetic logs whose answers are computed here by hand:

- the statistics of a sample (n, median, p99, max, mean) over its finite values only, with
  numpy's linear-interpolation percentile (p99 of 1..100 is 99.01);
- the paced command jitter is |interval - nominal period|, so a command stream alternating
  0.9 and 1.1 periods has a jitter of 0.1 period in every interval (not 0 on average);
- the state -> command latency is taken from the first command answering a state: a second
  command for the same state (the answer to a re-send) is later and is not the latency.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ctfsil import report, runstats


def test_stats_of_a_sample_by_hand() -> None:
    a = np.r_[np.arange(1.0, 101.0), np.nan, np.inf, -np.inf]
    s = runstats._stats(a)
    assert s is not None
    assert s["n"] == 100  # NaN and the infinities are not samples
    assert s["median"] == pytest.approx(50.5, rel=1e-15)
    assert s["p99"] == pytest.approx(99.01, rel=1e-12)  # 1 + 0.99 * 99 = 99.01
    assert s["max"] == 100.0 and s["mean"] == pytest.approx(50.5, rel=1e-15)
    assert runstats._stats(np.array([np.nan])) is None
    assert runstats._stats(np.array([2.0, 4.0]), 1e-3)["mean"] == pytest.approx(3e-3)


def _log(n: int, cmd_log_us: np.ndarray, cmd_state_seq: np.ndarray) -> SimpleNamespace:
    """n states (seq 0..n-1) received 1000 us apart, no re-sends, and the given commands."""
    st = {"seq": np.arange(n), "resend": np.zeros(n, int), "flags": np.zeros(n, int),
          "log_us": 1000 * np.arange(n), "wall_ns": 1_000_000 * np.arange(n)}
    cm = {"seq": np.arange(len(cmd_log_us)), "state_seq": cmd_state_seq, "log_us": cmd_log_us,
          "compute_ns": np.full(len(cmd_log_us), 5000.0), "flags": np.zeros(len(cmd_log_us),
                                                                            int)}
    return SimpleNamespace(state=st, command=cm, health={}, truth={})


def test_paced_jitter_is_the_absolute_deviation_from_the_period() -> None:
    n = 41
    period_s, speed = 10.0, 10_000.0  # nominal 1000 us between commands
    iv = np.where(np.arange(n - 1) % 2 == 0, 900, 1100)  # 0.9 and 1.1 periods, alternating
    cmd_us = 80 + np.r_[0, np.cumsum(iv)]
    t = report.timing(_log(n, cmd_us, np.arange(n)), {"mode": "paced", "speed": speed},
                      period_s)
    assert t["nominal_period_us"] == pytest.approx(1000.0)
    assert t["command_interval_us"]["median"] == pytest.approx(1000.0)
    j = t["command_jitter_us"]
    assert j["n"] == n - 1
    assert j["median"] == pytest.approx(100.0) and j["mean"] == pytest.approx(100.0)
    assert j["max"] == pytest.approx(100.0)


def test_latency_is_to_the_first_command_answering_a_state() -> None:
    n = 20
    cmd_us = 1000 * np.arange(n) + 80  # each state answered 80 us after it arrived
    seqs = np.arange(n)
    # states 5 and 12 answered a second time, 600 us later (the answer to a re-send)
    cmd_us = np.r_[cmd_us, 5 * 1000 + 680, 12 * 1000 + 680]
    seqs = np.r_[seqs, 5, 12]
    order = np.argsort(cmd_us, kind="stable")
    t = report.timing(_log(n, cmd_us[order], seqs[order]), {"mode": "lockstep"}, 10.0)
    lat = t["latency_state_to_command_us"]
    assert lat["n"] == n
    assert lat["max"] == pytest.approx(80.0) and lat["mean"] == pytest.approx(80.0)
    # command k -> state k + 1: 920 us for each state's first answer
    assert t["plant_step_command_to_next_state_us"]["max"] == pytest.approx(920.0)
