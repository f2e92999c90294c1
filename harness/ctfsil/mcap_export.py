"""A run's LCM log as an MCAP file for Foxglove (docs/tools.md §3).

    python -m ctfsil export-mcap RUN_DIR [--out FILE]      -> RUN_DIR/run.mcap

One MCAP channel per LCM channel of the log whose messages are a ctf type (recognised by
the 8-byte LCM fingerprint, so the fault-injection channels CTF_STATE_FI and
CTF_COMMAND_FI of a faults run are exported as what they are; other channels, such as the
logger's SIL_PROBE, are left out and counted). Topic = the LCM channel name. Messages are
JSON (message encoding "json"), one object per message with the fields of the .lcm
definition; arrays as lists; a non-finite real as null (JSON has no NaN). Each channel has
a JSON Schema ("jsonschema") made from lcm_types/<type>.lcm: every field with its type, array
size, its comment as "description" and, where the comment names one in brackets, its
"unit" (e.g. "N", "N m", "C"; "1" for a field its comment calls non-dimensional,
docs/model.md §1); the flags, mode and valid fields also list their constants.
Log time and publish time of a message = the LCM log's event timestamp (the logger's
receive time, us) in ns.

With the run's scenario (run.json's "scenario", or --scenario), one further channel,
CTF_TRUTH_PHYSICAL, carries what the report's figures show, from each truth message
(ctfsil.report.histories, docs/model.md §1): t_days, pos_km (C from L2), pos_err_km,
alpha_rad, beta_rad, Ld_m and Ld_error_m (Ld - target); the Foxglove layout
docs/foxglove-layout.json plots it beside the commands and charges.
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

from . import lcmtypes, logio, report
from .scenario import ScenarioError, load_scenario

PHYSICAL_CHANNEL = "CTF_TRUTH_PHYSICAL"
# the message types: every lcm_types/*.lcm (package ctf); a new .lcm file is exported as is
TYPES = tuple(sorted(p.stem for p in logio._lcm_types_dir().glob("*.lcm")))  # noqa: SLF001 - the one place that knows the folder

_JSON_TYPE = {"int8_t": "integer", "byte": "integer", "boolean": "integer",
              "int16_t": "integer", "int32_t": "integer", "int64_t": "integer",
              "float": "number", "double": "number"}
# a unit in brackets in a comment: "[N]", "[N m]", "[C]", "[s]", "[ns]", "[rad]", "[m]"
_UNIT_RE = re.compile(r"\[([A-Za-z][A-Za-z ]{0,5})\]")
# which field a family of constants describes
_CONST_FIELD = {"FLAG": "flags", "MODE": "mode", "VALID": "valid"}

__all__ = ["PHYSICAL_CHANNEL", "TYPES", "FieldDoc", "lcm_field_docs", "json_schema",
           "physical_schema", "ExportResult", "export", "main"]


@dataclass
class FieldDoc:
    name: str
    lcm_type: str
    dims: tuple[int, ...]
    description: str
    unit: str | None


@dataclass
class _TypeDoc:
    fields: list[FieldDoc]
    constants: dict[str, list[tuple[str, int, str]]] = field(default_factory=dict)
    header: str = ""


def _parse_lcm_doc(text: str) -> _TypeDoc:
    """Fields, constants and comments of the one struct of an .lcm file: a field's
    description is its trailing comment, preceded by the comment lines right above it."""
    header = " ".join(m.strip() for m in re.findall(r"^\s*//(.*)$", text.split("struct")[0],
                                                     flags=re.M))
    body = text[text.index("{") + 1:text.rindex("}")]
    fields: list[FieldDoc] = []
    consts: dict[str, list[tuple[str, int, str]]] = {}
    above: list[str] = []
    for line in body.splitlines():
        code, _, comment = line.partition("//")
        code, comment = code.strip(), comment.strip()
        if not code:
            above = above + [comment] if comment else []
            continue
        mc = re.fullmatch(r"const\s+\w+\s+(\w+)\s*=\s*(-?\d+)\s*;", code)
        if mc:
            name, value = mc.group(1), int(mc.group(2))
            consts.setdefault(name.split("_")[0], []).append((name, value, comment))
            above = []
            continue
        mf = re.fullmatch(r"(\w+)\s+(\w+)\s*((?:\[\s*\d+\s*\]\s*)*);", code)
        if not mf:
            raise ValueError(f"cannot parse the .lcm line {line.strip()!r}")
        typ, name, dims_s = mf.groups()
        dims = tuple(int(d) for d in re.findall(r"\d+", dims_s))
        desc = " ".join(above + ([comment] if comment else []))
        mu = _UNIT_RE.search(comment)
        unit = mu.group(1) if mu else ("1" if "non-dimensional" in comment else None)
        fields.append(FieldDoc(name, typ, dims, desc, unit))
        above = []
    return _TypeDoc(fields, consts, header)


def lcm_field_docs(type_name: str) -> _TypeDoc:
    """The documented fields of lcm_types/<type_name>.lcm."""
    path = logio._lcm_types_dir() / f"{type_name}.lcm"  # noqa: SLF001 - the one place that knows it
    return _parse_lcm_doc(path.read_text())


def json_schema(type_name: str) -> dict[str, Any]:
    """The JSON Schema of one ctf type's JSON messages (see the module docstring)."""
    doc = lcm_field_docs(type_name)
    props: dict[str, Any] = {}
    for f in doc.fields:
        item: dict[str, Any] = {"type": [_JSON_TYPE[f.lcm_type], "null"]
                                if _JSON_TYPE[f.lcm_type] == "number" else "integer"}
        desc = f.description
        for prefix, fname in _CONST_FIELD.items():
            if f.name == fname and prefix in doc.constants:
                desc += " Constants: " + "; ".join(
                    f"{n} = {v}" + (f" ({c})" if c else "") for n, v, c in doc.constants[prefix])
        p: dict[str, Any] = dict(item)
        for n in reversed(f.dims):
            p = {"type": "array", "items": p, "minItems": n, "maxItems": n}
        p["description"] = desc
        if f.unit:
            p["unit"] = f.unit
        props[f.name] = p
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": f"ctf.{type_name}",
            "description": doc.header, "type": "object", "properties": props,
            "required": [f.name for f in doc.fields]}


_PHYSICAL_FIELDS: tuple[tuple[str, int, str, str], ...] = (
    ("seq", 0, "", "the truth message's seq (control step k)"),
    ("t_days", 0, "d", "plant time"),
    ("pos_km", 3, "km", "position of the centre of mass C from L2 (X - x_L2, Y, Z) times l"),
    ("pos_err_km", 0, "km", "|r_C - r_L2| (the report's fig06_position_error)"),
    ("alpha_rad", 0, "rad", "in-plane libration angle alpha (fig07)"),
    ("beta_rad", 0, "rad", "out-of-plane libration angle beta (fig07)"),
    ("Ld_m", 0, "m", "tether length Ld = eps l (fig08)"),
    ("Ld_error_m", 0, "m", "Ld minus the scenario's target length"),
)


def physical_schema() -> dict[str, Any]:
    """The JSON Schema of CTF_TRUTH_PHYSICAL."""
    props: dict[str, Any] = {}
    for name, n, unit, desc in _PHYSICAL_FIELDS:
        p: dict[str, Any] = {"type": "integer"} if name == "seq" else {"type": ["number", "null"]}
        if n:
            p = {"type": "array", "items": p, "minItems": n, "maxItems": n}
        p["description"] = desc + " (docs/model.md §1; from CTF_TRUTH and the run's scenario)"
        if unit:
            p["unit"] = unit
        props[name] = p
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "ctf.truth_physical", "type": "object", "properties": props,
            "description": "The truth of each step in physical units, as the report plots it",
            "required": [n for n, *_ in _PHYSICAL_FIELDS]}


def _jsonable(v: Any) -> Any:
    """A decoded value as JSON: lists for arrays, null for a non-finite real."""
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _iter_rows(cols: dict[str, np.ndarray], names: list[str]) -> Iterator[dict[str, Any]]:
    """One dict per message from the decoded columns (numpy -> Python per column)."""
    lists = {n: np.asarray(cols[n]).tolist() for n in names}
    nonfinite = {n for n in names if np.asarray(cols[n]).dtype.kind == "f"
                 and not np.all(np.isfinite(cols[n]))}
    n_msgs = len(lists[names[0]]) if names else 0
    for i in range(n_msgs):
        yield {n: (_jsonable(lists[n][i]) if n in nonfinite else lists[n][i]) for n in names}


def _rows(cols: dict[str, np.ndarray], names: list[str]) -> list[dict[str, Any]]:
    return list(_iter_rows(cols, names))


Event = tuple[int, int, int, bytes]  # (log time ns, channel id, sequence, JSON bytes)


def _events(cid: int, cols: dict[str, np.ndarray], names: list[str],
            times: list[int]) -> Iterator[Event]:
    """The messages of one channel, in the log's order (its receive-time order)."""
    for k, (row, tns) in enumerate(zip(_iter_rows(cols, names), times)):
        yield (tns, cid, k, json.dumps(row, allow_nan=False).encode())


@dataclass
class ExportResult:
    path: str
    messages: dict[str, int]  # MCAP topic -> messages written
    skipped: dict[str, int]  # LCM channels not of a ctf type -> messages


def _fingerprints() -> dict[bytes, str]:
    ctf = lcmtypes.load()
    # the generated classes' fingerprint accessor (lcm-gen names it with an underscore)
    return {getattr(ctf, t)._get_packed_fingerprint(): t  # noqa: SLF001 - lcm-gen's API
            for t in TYPES}


def export(run_dir: str | Path, out: str | Path | None = None,
           scenario: str | Path | None = None) -> ExportResult:
    """Writes the MCAP file of RUN_DIR/run.lcmlog (see the module docstring). ValueError on
    bad input."""
    d = Path(run_dir)
    log_p = d / "run.lcmlog" if d.is_dir() else d
    if not log_p.is_file():
        raise ValueError(f"{log_p}: no such LCM log (give a run folder)")
    out_p = Path(out) if out is not None else log_p.with_name("run.mcap")
    scn = None
    if scenario is None and (log_p.parent / "run.json").is_file():
        scenario = json.loads((log_p.parent / "run.json").read_text()).get("scenario")
    if scenario is not None and Path(scenario).is_file():
        scn = load_scenario(str(scenario))
    raw = logio.read_raw(log_p)
    fps = _fingerprints()
    typed: dict[str, str] = {}
    skipped: dict[str, int] = {}
    for ch, (msgs, _ts) in raw.items():
        t = fps.get(msgs[0][:8]) if msgs else None
        if t is not None and all(len(m) == logio.message_dtype(t).itemsize for m in msgs):
            typed[ch] = t
        else:
            skipped[ch] = len(msgs)
    counts: dict[str, int] = {}
    with open(out_p, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="ctfsil export-mcap")
        schema_ids = {t: w.register_schema(name=f"ctf.{t}", encoding=SchemaEncoding.JSONSchema,
                                           data=json.dumps(json_schema(t)).encode())
                      for t in sorted(set(typed.values()))}
        # every channel's messages, merged into log-time order as they are written
        streams: list[Iterator[Event]] = []
        for ch in sorted(typed):
            t = typed[ch]
            cid = w.register_channel(topic=ch, message_encoding=MessageEncoding.JSON,
                                     schema_id=schema_ids[t],
                                     metadata={"lcm_type": f"ctf.{t}", "lcm_channel": ch})
            msgs, ts = raw[ch]
            cols = logio.decode_messages(t, msgs)
            names = [fd.name for fd in lcm_field_docs(t).fields]
            times = (np.asarray(ts, dtype=np.int64) * 1000).tolist()
            streams.append(_events(cid, cols, names, times))
            counts[ch] = len(msgs)
            if ch == "CTF_TRUTH" and scn is not None and len(msgs):
                streams.append(_physical_events(w, cols, times, scn))
                counts[PHYSICAL_CHANNEL] = len(msgs)
        for tns, cid, k, data in heapq.merge(*streams):
            w.add_message(channel_id=cid, log_time=tns, data=data, publish_time=tns, sequence=k)
        w.finish()
    return ExportResult(str(out_p), counts, skipped)


def _physical_events(w: Writer, cols: dict[str, np.ndarray], times: list[int],
                     scn: Any) -> Iterator[Event]:
    sid = w.register_schema(name="ctf.truth_physical", encoding=SchemaEncoding.JSONSchema,
                            data=json.dumps(physical_schema()).encode())
    cid = w.register_channel(topic=PHYSICAL_CHANNEL, message_encoding=MessageEncoding.JSON,
                             schema_id=sid, metadata={"derived_from": "CTF_TRUTH"})
    # the truth alone (no states: histories then has no END_OF_RUN state to add)
    h = report.histories(logio.LogData(truth=cols, state={"seq": np.zeros(0, np.int64)}), scn)
    phys = {"seq": np.asarray(cols["seq"]), "t_days": h["t_days"], "pos_km": h["pos_km"],
            "pos_err_km": h["pos_err_km"], "alpha_rad": h["alpha"], "beta_rad": h["beta"],
            "Ld_m": h["Ld_m"], "Ld_error_m": h["Ld_m"] - float(scn.target.Ld_m)}
    return _events(cid, phys, [n for n, *_ in _PHYSICAL_FIELDS], times)


def main(a: argparse.Namespace) -> int:
    try:
        res = export(a.run_dir, a.out, getattr(a, "scenario", None))
    except (ValueError, ScenarioError, OSError) as e:
        print(f"ctfsil export-mcap: {e}", file=sys.stderr)
        return 2
    print(f"export-mcap: {res.path}: " + ", ".join(f"{c} {n}" for c, n in res.messages.items())
          + (" (not exported: " + ", ".join(f"{c} {n}" for c, n in res.skipped.items()) + ")"
             if res.skipped else ""))
    return 0
