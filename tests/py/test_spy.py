"""lcm-spy's message classes (mk/spy.mk, ctfsil.spy, docs/tools.md §1), without a display.

- `make spy-jar` builds build/java/ctf_types.jar with a class for every lcm_types/*.lcm;
- every type decodes with those classes, through lcm.jar's log reader
  (harness/java/CtfDump.java, run with `java -cp`), to the values Python's lcm-gen classes
  decode from the same bytes: the messages a short SIL run recorded (state, command, truth,
  health) and, for every type of lcm_types/ (nav_t too once it exists), a message with a
  distinct value in every field, NaN and -0.0 among them;
- on the bus of a paced run inside its private network namespace (ctfsil.spy.live, the
  wiring of `make spy` with the headless decoder in lcm-spy's place), the decoder receives
  the run's messages, each equal to the recorded one;
- a recorded log played back by lcm-logplayer in a private namespace (`make spy LOG=...`):
  the decoder receives every CTF_* message of the log, in order, equal to the recorded one.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import zipfile
from pathlib import Path
from typing import Any

import lcm
import pytest
from procs import procs_mentioning

import ctf
from ctfsil import logio, sil, spy

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned.json"
TYPES = sorted(p.stem for p in (REPO / "lcm_types").glob("*.lcm"))
RECORDED = {"CTF_STATE": "state_t", "CTF_COMMAND": "command_t", "CTF_TRUTH": "truth_t",
            "CTF_HEALTH": "health_t"}


@pytest.fixture(scope="module")
def types_jar(build_dir: Path) -> Path:
    r = subprocess.run(["make", f"BUILD={build_dir}", "spy-jar"], capture_output=True,
                       text=True, timeout=600, cwd=REPO)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    jar = build_dir / "java" / "ctf_types.jar"
    assert jar.is_file()
    return jar


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("spy") / "run"
    res = sil.run(SCENARIO, out, steps=20)
    assert res.status == "ok", res.message
    sil.require_complete_log(res)
    yield out / "run.lcmlog"
    left = procs_mentioning(str(out))
    assert not left, f"processes left behind: {left}"


def _java_dump(log: Path, jar: Path) -> list[dict[str, Any]]:
    cp = os.pathsep.join([str(spy.lcm_jar()), str(jar)])
    r = subprocess.run(["java", "-cp", cp, "ctftools.CtfDump", "log", str(log), *TYPES],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


def _same(py: Any, java: Any) -> bool:
    """Python's decoded value against Java's printed one, exactly (Double.toString parses
    back to the same double; NaN and infinities come as strings)."""
    if isinstance(py, (list, tuple)):
        return len(py) == len(java) and all(_same(a, b) for a, b in zip(py, java))
    if isinstance(py, float):
        if math.isnan(py):
            return java == "NaN"
        if math.isinf(py):
            return java == ("Infinity" if py > 0 else "-Infinity")
        return isinstance(java, (int, float)) and float(java) == py and \
            math.copysign(1.0, float(java)) == math.copysign(1.0, py)
    return isinstance(java, int) and java == py


def _python_events(log: Path) -> list[tuple[str, int, bytes]]:
    ev = lcm.EventLog(str(log), "r")
    try:
        return [(e.channel, e.timestamp, e.data) for e in ev]
    finally:
        ev.close()


def _compare(log: Path, jar: Path) -> dict[str, int]:
    """Every event of the log decoded by Java and by Python; the decoded count per type."""
    java = _java_dump(log, jar)
    pyev = _python_events(log)
    assert len(java) == len(pyev)
    fps = {getattr(ctf, t)._get_packed_fingerprint(): t  # noqa: SLF001 - lcm-gen's API
           for t in TYPES}
    counts: dict[str, int] = {}
    for (ch, ts, data), j in zip(pyev, java):
        assert (j["channel"], j["utime"]) == (ch, ts)
        t = fps.get(data[:8])
        assert j["type"] == t, (ch, j["type"], t)
        if t is None:
            continue
        m = getattr(ctf, t).decode(data)
        assert list(j["fields"]) == list(m.__slots__), t
        bad = [f for f in m.__slots__ if not _same(getattr(m, f), j["fields"][f])]
        assert not bad, (ch, t, bad, {f: (getattr(m, f), j["fields"][f]) for f in bad})
        counts[t] = counts.get(t, 0) + 1
    return counts


def test_jar_has_a_class_for_every_type(types_jar: Path) -> None:
    names = set(zipfile.ZipFile(types_jar).namelist())
    missing = [t for t in TYPES if f"ctf/{t}.class" not in names]
    assert not missing, f"{types_jar} lacks {missing}"
    assert "ctftools/CtfDump.class" in names
    assert "lcm/spy/Spy.class" in set(zipfile.ZipFile(spy.lcm_jar()).namelist())


def test_every_recorded_message_decodes_in_java(types_jar: Path, recorded: Path) -> None:
    counts = _compare(recorded, types_jar)
    log = logio.read_log(recorded)
    for ch, t in RECORDED.items():
        assert counts.get(t, 0) == log.counts()[ch] > 0, (ch, counts)


def _distinct(t: str) -> Any:
    """A message of type t with a distinct value in every field (NaN, -0.0 and a negative
    integer among them)."""
    m = getattr(ctf, t)()
    v = 1
    for k, f in enumerate(m.__slots__):
        cur = getattr(m, f)
        if isinstance(cur, list):
            if isinstance(cur[0], float):
                vals = [v + 0.25 + i * 1e-7 for i in range(len(cur))]
                vals[0] = float("nan") if k % 2 else -0.0
            else:
                vals = [(v + i) % 100 for i in range(len(cur))]
            setattr(m, f, vals)
            v += len(cur)
        else:
            setattr(m, f, (v + 0.125) * 1e-300 if isinstance(cur, float) else -(v % 100))
            v += 1
    return m


def test_every_type_decodes_in_java(types_jar: Path, tmp_path: Path) -> None:
    log = tmp_path / "all-types.lcmlog"
    w = lcm.EventLog(str(log), "w", overwrite=True)
    for i, t in enumerate(TYPES):
        w.write_event(1000 + i, f"TEST_{t.upper()}", logio.seal(_distinct(t).encode()))
    w.close()
    counts = _compare(log, types_jar)
    assert counts == {t: 1 for t in TYPES}


def test_live_bus_of_a_paced_run(types_jar: Path, tmp_path: Path) -> None:
    out = tmp_path / "live"
    n = 40
    viewer = ["java", "-Djava.net.preferIPv4Stack=true", "-cp", spy.classpath(),
              "ctftools.CtfDump", "live", "{LCM_URL}", "CTF_.*", str(n), "30", *TYPES]
    try:
        o = spy.live(SCENARIO, out, speed=200.0, steps=30, viewer=viewer, viewer_timeout_s=90)
        assert o.ok and o.isolated, o.error
        assert o.links == ["lo"]
        v = o.procs["viewer"]
        assert v.rc == 0, v.stderr_tail
        got = [json.loads(line) for line in Path(v.stdout_path).read_text().splitlines()]
        assert len(got) == n
        recorded = {}
        for ch, _ts, data in _python_events(out / "run.lcmlog"):
            if ch in RECORDED:
                m = getattr(ctf, RECORDED[ch]).decode(data)
                recorded.setdefault((ch, m.seq), []).append(m)
        seen = set()
        for j in got:
            if j["channel"] not in RECORDED:
                continue
            cands = recorded[(j["channel"], j["fields"]["seq"])]
            assert any(all(_same(getattr(m, f), j["fields"][f]) for f in m.__slots__)
                       for m in cands), j
            seen.add(j["channel"])
        assert {"CTF_STATE", "CTF_COMMAND", "CTF_TRUTH"} <= seen, seen
    finally:
        left = procs_mentioning(str(out))
        assert not left, f"processes left behind: {left}"


def test_playback_of_a_recorded_log(types_jar: Path, recorded: Path, tmp_path: Path) -> None:
    """`make spy LOG=...`'s wiring: lcm-logplayer in a private namespace, the decoder on its
    bus receives every message of the log, equal to the recorded one, in the log's order."""
    out = tmp_path / "play"
    want = [(ch, data) for ch, _ts, data in _python_events(recorded) if ch in RECORDED]
    viewer = ["java", "-Djava.net.preferIPv4Stack=true", "-cp", spy.classpath(),
              "ctftools.CtfDump", "live", "{LCM_URL}", "CTF_.*", str(len(want)), "30",
              *TYPES]
    try:
        o = spy.playback(recorded, out, speed=20.0, viewer=viewer, viewer_timeout_s=90)
        assert o.ok and o.isolated and o.links == ["lo"], o.error
        v = o.procs["viewer"]
        assert v.rc == 0, v.stderr_tail
        got = [json.loads(line) for line in Path(v.stdout_path).read_text().splitlines()]
        assert [j["channel"] for j in got] == [ch for ch, _d in want]
        for j, (ch, data) in zip(got, want):
            m = getattr(ctf, RECORDED[ch]).decode(data)
            bad = [f for f in m.__slots__ if not _same(getattr(m, f), j["fields"][f])]
            assert not bad, (ch, m.seq, bad)
    finally:
        left = procs_mentioning(str(out))
        assert not left, f"processes left behind: {left}"


def test_spy_command_line(types_jar: Path) -> None:
    argv = spy.spy_argv("udpm://239.255.76.67:7667?ttl=0")
    assert argv[0] == "java" and spy.SPY_MAIN in argv
    cp = argv[argv.index("-cp") + 1].split(os.pathsep)
    assert cp[:2] == [str(spy.lcm_jar()), str(types_jar)]
    assert argv[-1] == "--lcm-url=udpm://239.255.76.67:7667?ttl=0"
