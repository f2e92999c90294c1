"""`python -m ctfsil export-mcap` (ctfsil.mcap_export, docs/tools.md §3) and the Foxglove layout.

The MCAP file of a short SIL run is read back with the mcap reader and compared with the LCM
log read with LCM's own EventLog and decoded by the lcm-gen classes (not by ctfsil.logio,
which the exporter uses): one channel per LCM channel of a ctf type, the same number of
messages, every field's value (JSON carries every bit of a double), log times = the LCM
event timestamps. The schemas carry every field with the .lcm comment and its unit; the
physical-units channel is checked against x_L2 from `ctf-sim constants` and the scenario's l;
every path of docs/foxglove-layout.json names a topic and a field of the exported file.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import pytest
from mcap.reader import make_reader
from procs import procs_mentioning

import ctf
from ctfsil import mcap_export, sil

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned.json"
LAYOUT = REPO / "docs" / "foxglove-layout.json"
TYPES = sorted(p.stem for p in (REPO / "lcm_types").glob("*.lcm"))
CHANNEL_TYPE = {"CTF_STATE": "state_t", "CTF_COMMAND": "command_t", "CTF_TRUTH": "truth_t",
                "CTF_HEALTH": "health_t"}


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mcap") / "run"
    res = sil.run(SCENARIO, out, steps=30)
    assert res.status == "ok", res.message
    sil.require_complete_log(res)
    r = subprocess.run([sys.executable, "-m", "ctfsil", "export-mcap", str(out)],
                       capture_output=True, text=True, timeout=300, cwd=REPO)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (out / "run.mcap").is_file()
    yield out
    left = procs_mentioning(str(out))
    assert not left, f"processes left behind: {left}"


def _lcm_events(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """channel -> [(timestamp us, decoded message)] for the ctf channels, by lcm-gen classes."""
    out: dict[str, list[tuple[int, Any]]] = {}
    ev = lcm.EventLog(str(path), "r")
    try:
        for e in ev:
            if e.channel in CHANNEL_TYPE:
                cls = getattr(ctf, CHANNEL_TYPE[e.channel])
                out.setdefault(e.channel, []).append((e.timestamp, cls.decode(e.data)))
    finally:
        ev.close()
    return out


def _mcap(path: Path) -> tuple[dict[str, Any], dict[str, list[tuple[int, dict]]]]:
    """(topic -> (schema name, schema encoding, schema, message encoding), topic -> [(log
    time ns, message)])."""
    with open(path, "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        chans = {c.topic: (summ.schemas[c.schema_id].name, summ.schemas[c.schema_id].encoding,
                           json.loads(summ.schemas[c.schema_id].data), c.message_encoding)
                 for c in summ.channels.values()}
        msgs: dict[str, list[tuple[int, dict]]] = {}
        for _s, ch, m in r.iter_messages(log_time_order=False):
            msgs.setdefault(ch.topic, []).append((m.log_time, json.loads(m.data)))
    return chans, msgs


def _same(a: Any, b: Any) -> bool:
    """a (LCM) equals b (JSON) exactly; a non-finite real is null in JSON."""
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and not math.isfinite(a):
        return b is None
    return type(b) in (int, float) and a == b and (not isinstance(a, float) or
                                                    math.copysign(1, a) == math.copysign(1, b))


def test_counts_values_and_times_match_the_lcm_log(exported: Path) -> None:
    lcm_ev = _lcm_events(exported / "run.lcmlog")
    chans, msgs = _mcap(exported / "run.mcap")
    assert set(lcm_ev) == set(CHANNEL_TYPE)
    for ch, events in lcm_ev.items():
        name, senc, _schema, menc = chans[ch]
        assert (name, senc, menc) == (f"ctf.{CHANNEL_TYPE[ch]}", "jsonschema", "json")
        got = sorted(msgs[ch], key=lambda m: m[0])
        assert len(got) == len(events), (ch, len(got), len(events))
        for (ts, m), (tns, j) in zip(sorted(events, key=lambda e: e[0]), got):
            assert tns == ts * 1000
            assert set(j) == set(m.__slots__), ch
            bad = [s for s in m.__slots__ if not _same(getattr(m, s), j[s])]
            assert not bad, (ch, m.seq, bad)


def test_schemas_have_every_field_with_comment_and_unit(exported: Path) -> None:
    chans, _ = _mcap(exported / "run.mcap")
    assert list(mcap_export.TYPES) == TYPES
    in_file = {name: schema for name, _enc, schema, _menc in chans.values()}
    for t in TYPES:
        schema = mcap_export.json_schema(t)
        if f"ctf.{t}" in in_file:  # the file carries the same schema
            assert in_file[f"ctf.{t}"] == schema, t
        text = (REPO / "lcm_types" / f"{t}.lcm").read_text()
        # the fields: every non-const declaration of the .lcm file
        decl = re.findall(r"^\s*(?!const)(?:int8_t|int16_t|int32_t|int64_t|double|float|byte|"
                          r"boolean)\s+(\w+)\s*(?:\[(\d+)\])?\s*;\s*(?://\s*(.*))?$", text,
                          flags=re.M)
        assert [d[0] for d in decl] == list(schema["properties"]), t
        for name, dim, comment in decl:
            p = schema["properties"][name]
            if dim:
                assert p["type"] == "array" and p["minItems"] == p["maxItems"] == int(dim)
            if comment:
                assert comment.strip() in p["description"], (t, name)
    for t in CHANNEL_TYPE.values():
        assert f"ctf.{t}" in in_file, t
    units = {("command_t", "thrust_N"): "N", ("command_t", "torque_Nm"): "N m",
             ("command_t", "q_C"): "C", ("command_t", "coulomb_N"): "N",
             ("truth_t", "srp1_N"): "N", ("state_t", "t_s"): "s", ("state_t", "angles"): "rad",
             ("state_t", "tau"): "1", ("command_t", "u"): "1", ("state_t", "wall_ns"): "ns"}
    for (t, f), unit in units.items():
        assert in_file[f"ctf.{t}"]["properties"][f].get("unit") == unit, (t, f)
    flags = in_file["ctf.command_t"]["properties"]["flags"]["description"]
    assert "FLAG_SAFE = 16" in flags and "FLAG_INPUT_ERROR = 32" in flags


def test_physical_channel(exported: Path) -> None:
    scn = json.loads(SCENARIO.read_text())
    r = subprocess.run([str(sil.binary("ctf-sim")), "constants", "--nu", repr(scn["nu"])],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    x_l2, l_m = json.loads(r.stdout)["x_l2"], scn["l_m"]
    truth = {m.seq: (ts, m) for ts, m in _lcm_events(exported / "run.lcmlog")["CTF_TRUTH"]}
    _, msgs = _mcap(exported / "run.mcap")
    phys = msgs[mcap_export.PHYSICAL_CHANNEL]
    assert len(phys) == len(truth)
    for tns, j in phys:
        ts, m = truth[j["seq"]]
        assert tns == ts * 1000
        pos = np.array([m.x[0] - x_l2, m.x[1], m.x[2]]) * l_m / 1e3
        np.testing.assert_allclose(j["pos_km"], pos, rtol=1e-12, atol=1e-9)
        assert j["pos_err_km"] == pytest.approx(float(np.linalg.norm(pos)), rel=1e-12)
        assert j["Ld_m"] == pytest.approx(m.x[5] * l_m, rel=1e-14)
        assert j["Ld_error_m"] == pytest.approx(m.x[5] * l_m - scn["target"]["Ld_m"], abs=1e-9)
        assert (j["alpha_rad"], j["beta_rad"]) == (m.x[3], m.x[4])
        assert j["t_days"] == pytest.approx(m.t_s / 86400.0, rel=1e-15)


def _layout_paths(cfg: Any) -> list[str]:
    if isinstance(cfg, dict):
        out = [cfg["value"]] if isinstance(cfg.get("value"), str) else []
        if isinstance(cfg.get("topicPath"), str):
            out.append(cfg["topicPath"])
        return out + [p for v in cfg.values() for p in _layout_paths(v)]
    if isinstance(cfg, list):
        return [p for v in cfg for p in _layout_paths(v)]
    return []


def test_layout_names_exported_topics_and_fields(exported: Path) -> None:
    layout = json.loads(LAYOUT.read_text())
    chans, _ = _mcap(exported / "run.mcap")
    panels = set(layout["configById"])

    def leaves(node: Any) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    paths = _layout_paths(layout["configById"])
    assert len(paths) >= 10
    for path in paths:
        m = re.fullmatch(r"(\w+)(?:\.(\w+)(?:\[(\d+)\])?)?", path)
        assert m, path
        topic, fld, idx = m.groups()
        assert topic in chans, path
        if fld is None:
            continue
        prop = chans[topic][2]["properties"][fld]
        if idx is not None:
            assert prop["type"] == "array" and int(idx) < prop["maxItems"], path
        else:
            assert prop["type"] != "array", path
    wanted = {"CTF_TRUTH_PHYSICAL.pos_err_km", "CTF_TRUTH_PHYSICAL.alpha_rad",
              "CTF_TRUTH_PHYSICAL.beta_rad", "CTF_TRUTH_PHYSICAL.Ld_m", "CTF_COMMAND.thrust_N[0]",
              "CTF_COMMAND.q_C[0]", "CTF_COMMAND.q_C[1]"}
    assert wanted <= set(paths)


def test_non_finite_values_become_null() -> None:
    cols = {"a": np.array([1.0, np.nan]), "b": np.array([[np.inf, 2.0], [3.0, -0.0]]),
            "k": np.array([1, 2])}
    rows = mcap_export._rows(cols, ["a", "b", "k"])  # noqa: SLF001 - the row builder itself
    assert rows == [{"a": 1.0, "b": [None, 2.0], "k": 1}, {"a": None, "b": [3.0, -0.0], "k": 2}]
    assert json.dumps(rows, allow_nan=False)


def test_export_bad_input(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "ctfsil", "export-mcap", str(tmp_path)],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 2 and "no such LCM log" in r.stderr, r.stderr
