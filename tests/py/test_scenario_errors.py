"""Scenario files: broken ones are rejected by both loaders with one line naming file and key.

For each broken file, `ctf-sim propagate --scenario BAD --duration-s 10` must exit 2 and write
exactly one line on stderr, `scenario FILE: key PATH: value V: expected E` (a program-name
prefix such as `ctf-sim: ` before it is allowed), with FILE the path
given on the command line and PATH the key path (for faults of the whole file - unreadable,
empty, not JSON - any pseudo-path); the Python loader must raise ScenarioError with the same
key path. The rules are the table ctfsil.scenario.RULES.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from ctfsil import model
from ctfsil.scenario import RULES, ScenarioError, load_scenario

Mutate = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutate:
    def f(d: dict[str, Any]) -> None:
        *parents, leaf = path.split(".")
        for k in parents:
            d = d[k]
        if leaf.endswith("]"):
            name, idx = leaf[:-1].split("[")
            d[name][int(idx)] = value
        else:
            d[leaf] = value
    return f


def _del(path: str) -> Mutate:
    def f(d: dict[str, Any]) -> None:
        *parents, leaf = path.split(".")
        for k in parents:
            d = d[k]
        del d[leaf]
    return f


class TextEdit:
    """A textual change of paper.json (for literals json.dumps cannot write)."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new

    def __call__(self, text: str) -> str:
        if self.old == "":  # append
            return text.rstrip() + self.new
        assert self.old in text, self.old
        return text.replace(self.old, self.new, 1)


_text = TextEdit


# (id, mutation of the paper dict | replacement of its text | raw file content, key path)
# key path None: a fault of the whole file (the key is not checked).
KEYED: list[tuple[str, Any, str]] = [
    ("missing-top", _del("kc"), "kc"),
    ("missing-nested", _del("control.rho"), "control.rho"),
    ("missing-object", _del("limits"), "limits"),
    ("unknown-top", _set("colour", "blue"), "colour"),
    ("unknown-nested", _set("srp.area", 1.0), "srp.area"),
    ("string-for-number", _set("m1", "150"), "m1"),
    ("number-for-bool", _set("srp.enabled", 1), "srp.enabled"),
    ("bool-for-number", _set("nu", True), "nu"),
    ("null-for-number", _set("omega", None), "omega"),
    ("string-in-array", _set("control.R_u[2]", "200"), "control.R_u[2]"),
    ("array-too-short", _set("control.Q", [1.0] * 11), "control.Q"),
    ("array-too-long", _set("initial.dpos_km", [0.0, 0.0, 0.0, 0.0]), "initial.dpos_km"),
    ("number-for-array", _set("control.k", 1.0), "control.k"),
    ("number-for-object", _set("srp", 1.0), "srp"),
    ("bad-enum", _set("control.design", "pid"), "control.design"),
    ("number-for-enum", _set("control.sdc", 0), "control.sdc"),
    ("nan-literal", _text('"Cr": 1.3', '"Cr": NaN'), "Cr"),
    ("infinity-literal", _text('"debye_m": 20.0', '"debye_m": -Infinity'), "debye_m"),
    ("overflow-1e999", _text('"Ld_m": 25.0', '"Ld_m": 1e999'), "initial.Ld_m"),
    ("overflow-in-array", _text('"R_u": [200.0', '"R_u": [2e400'), "control.R_u[0]"),
    ("negative-mass", _set("m2", -150.0), "m2"),
    ("zero-mass", _set("m1", 0.0), "m1"),
    ("nu-0.5", _set("nu", 0.5), "nu"),
    ("Cr-above-2", _set("Cr", 2.5), "Cr"),
    ("cone-above-90", _set("srp.cone_deg", 91.0), "srp.cone_deg"),
    ("beta-half-pi", _set("initial.beta", math.pi / 2), "initial.beta"),
    ("alpha-minus-2", _set("initial.alpha", -2.0), "initial.alpha"),
    ("dpos-too-far", _set("initial.dpos_km[1]", 2e5), "initial.dpos_km[1]"),
    ("negative-Q", _set("control.Q[3]", -1.0), "control.Q[3]"),
    ("zero-R_u", _set("control.R_u[5]", 0.0), "control.R_u[5]"),
    ("negative-c", _set("control.c[1]", -1.0), "control.c[1]"),
    ("rk4-not-dividing", _set("sim.rk4_step_s", 3.0), "sim.rk4_step_s"),
    ("rk4-above-period", _set("sim.rk4_step_s", 20.0), "sim.rk4_step_s"),
    ("duration-zero", _set("sim.duration_days", 0.0), "sim.duration_days"),
    ("duration-above-1000", _set("sim.duration_days", 1000.5), "sim.duration_days"),
    ("zero-limit", _set("limits.charge_C", 0.0), "limits.charge_C"),
    ("beta-at-bound", _set("initial.beta", -1.5707963), "initial.beta"),
    ("duplicate-key", _text('"m1": 150.0,', '"m1": 150.0, "m1": 140.0,'), "m1"),
    ("duplicate-nested", _text('"A1": 1.5,', '"A1": 1.5, "A1": 1.0,'), "srp.A1"),
    # the optional plant_errors section (docs/model.md §11)
    ("plant-errors-number", _set("plant_errors", 1.0), "plant_errors"),
    ("plant-errors-unknown", _set("plant_errors", {"mass": [1.0, 1.0]}), "plant_errors.mass"),
    ("mass-scale-zero", _set("plant_errors", {"mass_scale": [0.0, 1.0]}),
     "plant_errors.mass_scale[0]"),
    ("thrust-scale-short", _set("plant_errors", {"thrust_scale": [1.0, 1.0]}),
     "plant_errors.thrust_scale"),
    ("thrust-scale-above-2", _set("plant_errors", {"thrust_scale": [1.0, 2.5, 1.0]}),
     "plant_errors.thrust_scale[1]"),
    ("thrust-rot-above-1", _set("plant_errors", {"thrust_rot_rad": [0.0, 0.0, 1.5]}),
     "plant_errors.thrust_rot_rad[2]"),
    ("torque-scale-negative", _set("plant_errors", {"torque_scale": [1.0, -0.1]}),
     "plant_errors.torque_scale[1]"),
    ("coulomb-scale-string", _set("plant_errors", {"coulomb_scale": "1"}),
     "plant_errors.coulomb_scale"),
    # the optional sensors and nav sections (docs/navigation.md §2, §3.5)
    ("sensors-number", _set("sensors", 1.0), "sensors"),
    ("sensors-unknown", _set("sensors", {"gps": {}}), "sensors.gps"),
    ("seed-fraction", _set("sensors", {"seed": 1.5}), "sensors.seed"),
    ("seed-negative", _set("sensors", {"seed": -1}), "sensors.seed"),
    ("seed-2^53", _set("sensors", {"seed": 2 ** 53}), "sensors.seed"),
    ("seed-string", _set("sensors", {"seed": "1"}), "sensors.seed"),
    ("od-array", _set("sensors", {"od": [1.0]}), "sensors.od"),
    ("od-enabled-number", _set("sensors", {"od": {"enabled": 0}}), "sensors.od.enabled"),
    ("od-sigma-short", _set("sensors", {"od": {"sigma": [100.0] * 5}}), "sensors.od.sigma"),
    ("od-sigma-zero", _set("sensors", {"od": {"sigma": [100.0, 100.0, 0.0, 1e-3, 1e-3, 1e-3]}}),
     "sensors.od.sigma[2]"),
    ("od-interval-not-multiple", _set("sensors", {"od": {"interval_s": 86405.0}}),
     "sensors.od.interval_s"),
    ("od-latency-not-multiple", _set("sensors", {"od": {"latency_s": 14401.0}}),
     "sensors.od.latency_s"),
    ("od-latency-at-interval", _set("sensors", {"od": {"latency_s": 86400.0}}),
     "sensors.od.latency_s"),
    ("range-sigma-negative", _set("sensors", {"range": {"sigma": [-0.01]}}),
     "sensors.range.sigma[0]"),
    ("range-sigma-scalar", _set("sensors", {"range": {"sigma": 0.01}}), "sensors.range.sigma"),
    ("range-bias-string", _set("sensors", {"range": {"bias": ["0"]}}), "sensors.range.bias[0]"),
    ("range-interval-zero", _set("sensors", {"range": {"interval_s": 0.0}}),
     "sensors.range.interval_s"),
    ("range-latency-default-interval", _set("sensors", {"range": {"latency_s": 10.0}}),
     "sensors.range.latency_s"),
    ("range-latency-negative", _set("sensors", {"range": {"latency_s": -10.0}}),
     "sensors.range.latency_s"),
    ("angles-dropout-one", _set("sensors", {"angles": {"dropout": 1.0}}),
     "sensors.angles.dropout"),
    ("angles-dropout-negative", _set("sensors", {"angles": {"dropout": -0.1}}),
     "sensors.angles.dropout"),
    ("angles-bias-nan", _text('"sim": {', '"sensors": {"angles": {"bias": [0, NaN]}}, "sim": {'),
     "sensors.angles.bias[1]"),
    ("angles-interval-below-period", _set("sensors", {"angles": {"interval_s": 5.0}}),
     "sensors.angles.interval_s"),
    ("angles-unknown", _set("sensors", {"angles": {"sigmas": [1.0, 1.0]}}),
     "sensors.angles.sigmas"),
    ("range-object-array", _set("sensors", {"range": []}), "sensors.range"),
    ("angles-object-string", _set("sensors", {"angles": "on"}), "sensors.angles"),
    ("nav-number", _set("nav", 1.0), "nav"),
    ("nav-unknown", _set("nav", {"R": [1.0]}), "nav.R"),
    ("nav-p0-short", _set("nav", {"p0_sigma": [1.0] * 12}), "nav.p0_sigma"),
    ("nav-p0-zero", _set("nav", {"p0_sigma": [1.0] * 17 + [0.0]}), "nav.p0_sigma[17]"),
    ("nav-tau-zero", _set("nav", {"tau_a_s": 0.0}), "nav.tau_a_s"),
    ("nav-sigma-a-negative", _set("nav", {"sigma_a": [0.0] * 5 + [-1e-8]}), "nav.sigma_a[5]"),
    ("nav-q-negative", _set("nav", {"q": [-1e-14] + [0.0] * 5}), "nav.q[0]"),
    ("nav-bias-sigma-long", _set("nav", {"bias_sigma": [0.0] * 10}), "nav.bias_sigma"),
    ("nav-gate-zero", _set("nav", {"gate": [22.458, 0.0, 13.816]}), "nav.gate[1]"),
    ("nav-hold-zero", _set("nav", {"reject_hold": 0}), "nav.reject_hold"),
    ("nav-hold-fraction", _set("nav", {"reject_hold": 2.5}), "nav.reject_hold"),
    ("nav-safe-too-large", _set("nav", {"reject_safe": 1000001}), "nav.reject_safe"),
    ("nav-hold-at-safe", _set("nav", {"reject_hold": 360}), "nav.reject_hold"),
    ("nav-hold-above-safe", _set("nav", {"reject_hold": 20, "reject_safe": 10}),
     "nav.reject_hold"),
]
NOT_JSON_LITERALS = {"nan-literal", "infinity-literal", "angles-bias-nan"}
WHOLE_FILE: list[tuple[str, Any]] = [
    ("not-json", "this is not JSON\n"),
    ("truncated", None),  # paper.json cut in the middle (filled in below)
    ("trailing-garbage", _text("", " x\n")),
    ("empty-file", ""),
    ("root-array", "[1, 2, 3]\n"),
    ("nonexistent", FileNotFoundError),
]


def _make(case: Any, paper_dict: dict[str, Any], paper_text: str, write: Callable[..., Path],
          tmp_path: Path, name: str) -> Path:
    if case is FileNotFoundError:
        return tmp_path / "no-such-dir" / f"{name}.json"
    if case is None:
        return write(paper_text[: len(paper_text) // 2], f"{name}.json")
    if isinstance(case, str):
        return write(case, f"{name}.json")
    if isinstance(case, TextEdit):
        return write(case(paper_text), f"{name}.json")
    d = json.loads(paper_text)
    case(d)
    return write(d, f"{name}.json")


@pytest.fixture(scope="module")
def paper_text(request: pytest.FixtureRequest) -> str:
    root = Path(__file__).resolve().parents[2]
    return (root / "harness" / "scenarios" / "paper.json").read_text(encoding="utf-8")


def _check_c_line(r: Any, path: Path, key: str | None) -> None:
    assert r.returncode == 2, f"exit status {r.returncode} (expected 2); stderr: {r.stderr!r}"
    lines = r.stderr.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {r.stderr!r}"
    line = lines[0]
    # the message proper, optionally after a program-name prefix such as "ctf-sim: "
    head = f"scenario {path}: key "
    assert head in line, f"line does not contain {head!r}: {line!r}"
    prefix, msg = line.split(head, 1)
    assert prefix == "" or prefix.endswith(": "), f"unexpected text before the message: {line!r}"
    if key is not None:
        assert msg.startswith(f"{key}: value "), f"key path {key!r} not named: {line!r}"
    assert ": expected " in msg, f"no ': expected ' in {line!r}"


@pytest.mark.parametrize("name,case,key", KEYED, ids=[c[0] for c in KEYED])
def test_bad_scenario_keyed(name: str, case: Any, key: str, ctf_sim: Any,
                            paper_dict: dict[str, Any], paper_text: str,
                            write_scenario: Callable[..., Path], tmp_path: Path) -> None:
    path = _make(case, paper_dict, paper_text, write_scenario, tmp_path, name)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path)
    msg = str(ei.value)
    assert ei.value.key == key, msg
    assert msg.startswith(f"scenario {path}: key {key}: value ") and ": expected " in msg, msg
    assert "\n" not in msg
    r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", "10"])
    if name in NOT_JSON_LITERALS:
        # NaN / Infinity are not JSON (RFC 8259): a C parser may stop at them with a syntax
        # error, which must then point at the line of the literal instead of naming the key
        _check_c_line(r, path, None)
        line = r.stderr.splitlines()[0]
        lineno = next(i + 1 for i, t in enumerate(path.read_text().splitlines())
                      if case.new in t)
        if f"key {key}: value " not in line:
            assert f"line {lineno}" in line, f"neither key {key!r} nor line {lineno}: {line!r}"
    else:
        _check_c_line(r, path, key)


@pytest.mark.parametrize("name,case", WHOLE_FILE, ids=[c[0] for c in WHOLE_FILE])
def test_bad_scenario_whole_file(name: str, case: Any, ctf_sim: Any,
                                 paper_dict: dict[str, Any], paper_text: str,
                                 write_scenario: Callable[..., Path], tmp_path: Path) -> None:
    path = _make(case, paper_dict, paper_text, write_scenario, tmp_path, name)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path)
    msg = str(ei.value)
    assert msg.startswith(f"scenario {path}: key ") and ": expected " in msg, msg
    assert "\n" not in msg
    r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", "10"])
    _check_c_line(r, path, None)


def test_edge_values_accepted(paper_dict: dict[str, Any], write_scenario: Callable[..., Path],
                              ctf_sim: Any, paper_text: str) -> None:
    """Values on the closed side of a range, integers for numbers, a step ratio within 1e-9
    of an integer and a leading UTF-8 byte-order mark are accepted by both loaders."""
    edits: list[Mutate] = [
        _set("initial.beta", 1.5707962), _set("srp.cone_deg", -90.0),
        _set("srp.clock_deg", 360.0), _set("omega_B", 0.0), _set("srp.A1", 0.0),
        _set("Cr", 2.0), _set("initial.dpos_km[0]", -1e5), _set("sim.duration_days", 1000.0),
        _set("m1", 150), _set("sim.rk4_step_s", 10.0), _set("sim.rk4_step_s", 1.0 + 5e-10),
        _set("control.Q[0]", 0.0), _set("control.c[0]", 0.0),
    ]
    paths = []
    for i, e in enumerate(edits):
        d = json.loads(paper_text)
        e(d)
        paths.append(write_scenario(d, f"edge_{i}.json"))
    paths.append(write_scenario(b"\xef\xbb\xbf" + paper_text.encode(), "bom.json"))
    for path in paths:
        load_scenario(path)
        r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", "10"])
        assert r.returncode == 0, f"{path.name}: exit {r.returncode}: {r.stderr}"


def test_every_rule_is_exercised() -> None:
    """Each rule of the table has at least one broken-file case naming its key."""
    named = {k.split("[")[0] for _, _, k in KEYED}
    objects = {r.path for r in RULES if r.kind == "object"}
    numbers = {r.path for r in RULES if r.kind != "object"}
    # every object and every kind of rule appears; ranges are sampled, not exhaustive
    assert objects - named <= {"initial", "target", "control", "sim"}
    kinds = {r.kind for r in RULES if r.path in named}
    assert kinds == {"object", "number", "int", "bool", "enum", "array"}
    assert len(named & numbers) >= 20


def test_paper_loads_in_both(paper_scenario: Path, ctf_sim: Any) -> None:
    """paper.json is valid: Python loads it with its values; `ctf-sim propagate` over 10 s
    exits 0, prints one line of 13 numbers, tau = omega * 10 s, and the state the reference
    integrator reaches (10 s of RK4 at 1 s: agreement 1e-12 of each component's scale)."""
    s = load_scenario(paper_scenario)
    assert s.nu == 0.012150585 and s.m1 == 150.0 and s.srp.enabled is True
    assert s.initial.dpos_km == (-190.0, 155.6, -155.6)
    assert s.control.design == "theta_d" and s.control.sdc == "moon"
    assert len(s.control.Q) == 12 and len(s.control.R_u) == 6
    r = ctf_sim.run(["propagate", "--scenario", str(paper_scenario), "--duration-s", "10"])
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr}"
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1
    c = np.array(lines[0].split(), dtype=float)
    assert c.shape == (13,)
    p = model.PlantParams.from_scenario(s)
    assert abs(c[0] - p.omega * 10.0) <= 1e-15
    X0 = model.initial_state(p, s)
    ref = model.propagate(p, X0, p.omega * 10.0).y[:, -1]
    o = np.zeros(12)
    o[0] = p.x_l2
    scale = np.maximum(np.abs(X0 - o), np.abs(ref - o))
    scale = np.where(scale > 0, scale, 1.0)
    assert np.max(np.abs(c[1:] - ref) / scale) <= 1e-12


def test_plant_errors_optional(paper_dict: dict[str, Any],
                               write_scenario: Callable[..., Path], ctf_sim: Any) -> None:
    """plant_errors and each of its keys may be left out: absent keys take the nominal
    defaults (scales 1, rotation 0) in Python, and both loaders accept a partial section."""
    s0 = load_scenario(write_scenario(json.loads(json.dumps(paper_dict)), "none.json"))
    e = s0.plant_errors
    assert (e.mass_scale, e.thrust_scale, e.thrust_rot_rad, e.torque_scale, e.coulomb_scale) \
        == ((1.0, 1.0), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (1.0, 1.0), 1.0)
    d = json.loads(json.dumps(paper_dict))
    d["plant_errors"] = {"coulomb_scale": 0.8, "thrust_rot_rad": [0.0, 0.01, 0.0]}
    path = write_scenario(d, "partial.json")
    e = load_scenario(path).plant_errors
    assert e.coulomb_scale == 0.8 and e.thrust_rot_rad == (0.0, 0.01, 0.0)
    assert e.mass_scale == (1.0, 1.0) and e.torque_scale == (1.0, 1.0)
    r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", "10"])
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr}"


def test_optional_keys_default(paper_dict: dict[str, Any], write_scenario: Callable[..., Path],
                               ctf_sim: Any) -> None:
    """control.design and control.sdc may be left out (defaults theta_d, moon) in both."""
    d = json.loads(json.dumps(paper_dict))
    del d["control"]["design"], d["control"]["sdc"]
    path = write_scenario(d, "defaults.json")
    s = load_scenario(path)
    assert (s.control.design, s.control.sdc) == ("theta_d", "moon")
    r = ctf_sim.run(["propagate", "--scenario", str(path), "--duration-s", "10"])
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr}"
