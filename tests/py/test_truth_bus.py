"""The truth bus (docs/sil.md §2.4): in a harness run the plant sends CTF_TRUTH on a bus of
its own, which the run's logger records and the flight node never hears. A second recorder
on the run's bus alone shows what the nodes hear: every state and command, no truth; the
run's log still holds every truth message, equal to a run with truth on the run's bus."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from ctfsil import logio, sil
from ctfsil.netns import NETNS_LCM_URL, Proc, truth_bus_url

SCENARIO = Path(__file__).resolve().parents[2] / "harness" / "scenarios" / "paper-tuned.json"
STEPS = 200


def test_truth_bus_url_is_the_next_port_of_the_same_group():
    assert truth_bus_url(NETNS_LCM_URL) == "udpm://239.255.76.67:7668?ttl=0"
    assert truth_bus_url("udpm://239.1.2.3:9000") == "udpm://239.1.2.3:9001"
    assert truth_bus_url("udpm://") == "udpm://239.255.76.67:7668"  # LCM's defaults
    for bad in ("memq://", "udpm://239.1.2.3:65535", "tcpq://x:1"):
        with pytest.raises(ValueError, match="LCM URL"):
            truth_bus_url(bad)


def _bus_recorder(log: Path) -> Proc:
    """A second udp-logger on the run's bus alone: what a node subscribed there receives."""
    return Proc("bus-recorder", [sys.executable, "-m", "ctfsil.udplogger", "--lcm-url",
                                 "{LCM_URL}", "--out", str(log)],
                ready={"delay_s": 0.5}, grace_s=0.5)


def test_flight_bus_carries_no_truth_and_the_log_holds_it_all(tmp_path, no_leftovers):
    bus_log = tmp_path / "bus.lcmlog"
    res = sil.run(SCENARIO, tmp_path / "split", steps=STEPS, run_id=4242,
                  extra=[_bus_recorder(bus_log)])
    assert res.ok, res.message
    assert "--truth-url" in res.sim_args
    sil.require_complete_log(res)  # every truth seq in the run's log
    heard = logio.read_raw(str(bus_log), ["CTF_STATE", "CTF_COMMAND", "CTF_TRUTH"])
    assert "CTF_TRUTH" not in heard, "truth reached the flight node's bus"
    assert len(heard["CTF_STATE"][0]) >= STEPS and len(heard["CTF_COMMAND"][0]) >= STEPS

    # the same run with truth on the run's bus: the recorder hears it there (so it would
    # have heard it above), and the run's log holds the same messages
    bus_one = tmp_path / "bus-one.lcmlog"
    same = sil.run(SCENARIO, tmp_path / "one-bus", steps=STEPS, run_id=4243, truth_bus=False,
                   extra=[_bus_recorder(bus_one)])
    assert same.ok, same.message
    assert "--truth-url" not in same.sim_args
    sil.require_complete_log(same)
    assert len(logio.read_raw(str(bus_one), ["CTF_TRUTH"])["CTF_TRUTH"][0]) >= STEPS
    # the first message of each seq (the END_OF_RUN state is re-sent until the final health
    # arrives, as often as the timing makes it), payload fields
    assert logio.first_content_difference(logio.load_npz(res.npz),
                                          logio.load_npz(same.npz)) is None
