"""Campaign statistics against hand-computed answers (ctfsil.campaign is_success, summarize,
mode_counts; docs/montecarlo.md): records written here, no ctf-batch run, so each expected
value is the definition applied by hand, not the code's output.

- is_success: only a run that ended normally (status ok) can succeed; "max" and "min" are
  inclusive bounds, "abs_max" bounds |v|; a missing or non-numeric metric fails;
- summarize: statistics over the runs that ended normally or at a guard (not invalid,
  timeout, error, lost), population std (numpy's default, ddof 0), percentiles by linear
  interpolation between order statistics, success rate = successes / runs;
- mode_counts: a run that starts in SAFE has entered SAFE once.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctfsil import campaign


def _spec(success: dict[str, dict[str, float]], metrics: list[str]) -> campaign.Spec:
    return campaign.Spec(file="t.json", name="t", scenario="/nonexistent.json", runs=0, seed=0,
                         overrides={}, dispersions=[], history_every=0, metrics=metrics,
                         success=success, timeout_s=1.0)


def test_stats_is_success_bounds_are_inclusive_and_abs_max_is_absolute() -> None:
    sp = _spec({"a": {"max": 2.0}, "b": {"min": -1.0}, "c": {"abs_max": 0.5}}, ["a", "b", "c"])
    edge = {"status": "ok", "a": 2.0, "b": -1.0, "c": -0.5}
    assert campaign.is_success(edge, sp)  # every bound met with equality
    assert not campaign.is_success({**edge, "a": 2.0 + 1e-12}, sp)
    assert not campaign.is_success({**edge, "b": -1.0 - 1e-12}, sp)
    assert not campaign.is_success({**edge, "c": -0.6}, sp)  # |c| > 0.5 though c < 0.5
    assert not campaign.is_success({**edge, "c": float("nan")}, sp)
    assert not campaign.is_success({k: v for k, v in edge.items() if k != "a"}, sp)


@pytest.mark.parametrize("status", ["guard", "invalid", "timeout", "error", "lost"])
def test_stats_only_a_normally_ended_run_succeeds(status: str) -> None:
    sp = _spec({"a": {"max": 2.0}}, ["a"])
    assert campaign.is_success({"status": "ok", "a": 1.0}, sp)
    assert not campaign.is_success({"status": status, "a": 1.0}, sp)


def test_stats_summarize_by_hand() -> None:
    sp = _spec({"a": {"max": 3.0}}, ["a"])
    recs = [{"status": "ok", "a": 1.0}, {"status": "ok", "a": 2.0},
            {"status": "guard", "a": 4.0}, {"status": "ok", "a": 3.0},
            {"status": "invalid", "a": 100.0}, {"status": "timeout", "a": -100.0},
            {"status": "ok", "a": float("nan")}]
    s = campaign.summarize(recs, sp)
    assert s["runs"] == 7
    assert s["status_counts"] == {"ok": 4, "guard": 1, "invalid": 1, "timeout": 1,
                                  "error": 0, "lost": 0}
    # the ok and guard runs with a finite value: 1, 2, 4, 3
    st = s["metrics"]["a"]
    assert st["n"] == 4
    assert st["mean"] == pytest.approx(2.5, rel=1e-15)
    assert st["std"] == pytest.approx(math.sqrt(1.25), rel=1e-15)  # sum (x - 2.5)^2 / 4
    assert st["min"] == 1.0 and st["max"] == 4.0
    # sorted 1, 2, 3, 4 at positions 0..3: p5 at 0.15 -> 1.15, p50 at 1.5 -> 2.5,
    # p95 at 2.85 -> 3.85, p1 at 0.03 -> 1.03, p99 at 2.97 -> 3.97
    for p, v in ((1, 1.03), (5, 1.15), (50, 2.5), (95, 3.85), (99, 3.97)):
        assert st[f"p{p}"] == pytest.approx(v, rel=1e-12), p
    # successes: a = 1, 2, 3 with status ok (the guard run and the NaN do not count)
    assert s["success"] == 3
    assert s["success_rate"] == pytest.approx(3 / 7, rel=1e-15)


def test_stats_mode_counts_a_run_that_starts_in_safe() -> None:
    mode = np.array([2, 2, 0, 0, 2], dtype=float)
    c = campaign.mode_counts(mode, np.zeros(5, dtype=int))
    assert c["safe_entries"] == 2  # at the start and at step 4
    assert c["mode_changes"] == 2 and c["safe_steps_hist"] == 3
