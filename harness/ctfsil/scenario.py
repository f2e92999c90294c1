"""Scenario files (JSON): the Python loader and validator.

This is the Python twin of config/ctf_scenario.c; both apply the rules of the table `RULES`
below (written from the format of docs/model.md, not from the C code). Units are SI unless a key
names them (_km, _deg, _days); initial rates are non-dimensional (d/dtau).

Every failure raises `ScenarioError` (a ValueError) whose message is one line:

    scenario FILE: key PATH: value V: expected E

PATH is a dotted key path with array indices (``control.Q[3]``, ``srp.enabled``); errors that
concern the whole file use the pseudo-paths ``(file)`` (cannot be read) and ``(document)`` (not
JSON, empty, or not a JSON object). V is the offending JSON text (``(missing)`` for a missing
key).

Rules beyond the table: every key is required except ``control.design`` (default
``"theta_d"``), ``control.sdc`` (default ``"moon"``), ``initial.vel_mps`` and the section
``plant_errors`` with all its keys (truth-side model errors, docs/model.md §11; the defaults
are the nominal plant); unknown keys are rejected; numbers
must be JSON numbers (not booleans, not strings) and finite (``NaN``, ``Infinity`` and
overflowing literals such as ``1e999`` are rejected); arrays must have the exact length;
duplicate keys in one object are rejected (JSON leaves their meaning open); a leading UTF-8
byte-order mark is ignored.
"""

from __future__ import annotations

import functools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from .paths import REPO

__all__ = [
    "ScenarioError",
    "Scenario",
    "Srp",
    "Initial",
    "Target",
    "Control",
    "Limits",
    "SimSettings",
    "PlantErrors",
    "SensorGroup",
    "Sensors",
    "Nav",
    "SENSOR_GROUPS",
    "NAV_DEFAULTS_HEADER",
    "nav_defaults",
    "sensor_steps",
    "RULES",
    "DESIGNS",
    "SDCS",
    "load_scenario",
    "parse_scenario",
    "validate_scenario",
    "substeps",
    "steps",
]

NX = 12  # state size (docs/model.md §3): the harness's one definition (= CTF_NX, state_t.x)
# the names of the state components, in the order of X (docs/model.md §3)
STATE_NAMES = ("x", "y", "z", "alpha", "beta", "eps", "x'", "y'", "z'", "alpha'", "beta'",
               "eps'")
NU = 6  # real controls
ANGLE_BOUND = 1.5707963  # |alpha|, |beta| < this [rad] (90 deg rounded down, as in the C loader)
STEP_RATIO_RTOL = 1e-9  # period_s / rk4_step_s must be an integer to this relative accuracy
DESIGNS = ("theta_d", "lqr", "sdre")
SDCS = ("moon", "target")
# sensor groups of the `sensors` section (docs/navigation.md §2): name -> (id, components);
# the ids are the flight software's (fsw/core/ctf_meas.h) and the RNG's group numbers
SENSOR_GROUPS: dict[str, tuple[int, int]] = {"od": (0, 6), "range": (1, 1), "angles": (2, 2)}
NAV_NXI = 18  # filter state: X and the six empirical accelerations (docs/navigation.md §3.1)
NAV_NA = 6
NAV_NZ = 9  # measured components, OD 6, range 1, angles 2
SEED_MAX = 2 ** 53  # a seed is an integer in [0, 2^53)
REJECT_MAX = 1_000_000  # bound of nav.reject_hold and nav.reject_safe

# The defaults of `sensors` and `nav` are defined once, in this C header; read from it here.
NAV_DEFAULTS_HEADER = REPO / "config" / "ctf_nav_defaults.h"
_NAVDEF = re.compile(r"^#define\s+CTF_NAVDEF_(\w+)\s+([-+0-9.eE]+)\s*(?:/\*.*)?$")


@functools.cache
def nav_defaults() -> dict[str, float]:
    """The #defines of config/ctf_nav_defaults.h: name without CTF_NAVDEF_ -> value."""
    out: dict[str, float] = {}
    for line in NAV_DEFAULTS_HEADER.read_text().splitlines():
        m = _NAVDEF.match(line.strip())
        if m:
            out[m.group(1)] = float(m.group(2))
    if not out:
        raise RuntimeError(f"{NAV_DEFAULTS_HEADER}: no CTF_NAVDEF_* definitions found")
    return out


def _sensor_default(group: str, key: str) -> Any:
    d = nav_defaults()
    if key == "enabled":
        return True
    if key == "bias":
        return (d["BIAS"],) * SENSOR_GROUPS[group][1]
    if key == "dropout":
        return d["DROPOUT"]
    if key == "sigma":
        if group == "od":
            return (d["OD_SIGMA_POS_M"],) * 3 + (d["OD_SIGMA_VEL_MPS"],) * 3
        if group == "range":
            return (d["RANGE_SIGMA_M"],)
        return (d["ANGLES_SIGMA_RAD"],) * 2
    if key == "interval_s":  # range and angles: a whole number of control periods (None)
        return d["OD_INTERVAL_S"] if group == "od" else None
    if key == "latency_s":
        return d[f"{group.upper()}_LATENCY_S"]
    raise KeyError(key)


def _nav_default(key: str) -> Any:
    d = nav_defaults()
    sigma_a = (d["SIGMA_A_POS_MPS2"],) * 3 + (d["SIGMA_A_ANGLE_RPS2"],) * 2 + \
        (d["SIGMA_A_EPS_MPS2"],)
    return {
        "p0_sigma": (d["P0_POS_M"],) * 3 + (d["P0_ANGLE_RAD"],) * 2 + (d["P0_EPS_M"],)
        + (d["P0_VEL_MPS"],) * 3 + (d["P0_ANGLE_RATE_RPS"],) * 2 + (d["P0_EPS_RATE_MPS"],)
        + sigma_a,
        "tau_a_s": d["TAU_A_S"],
        "sigma_a": sigma_a,
        "q": (d["Q_POS"],) * 3 + (d["Q_ANGLE"],) * 2 + (d["Q_EPS"],),
        "bias_sigma": (d["BIAS_SIGMA"],) * NAV_NZ,
        "gate": (d["GATE_OD"], d["GATE_RANGE"], d["GATE_ANGLES"]),
        "reject_hold": int(d["REJECT_HOLD"]),
        "reject_safe": int(d["REJECT_SAFE"]),
    }[key]


class ScenarioError(ValueError):
    """A scenario file that cannot be used; str(err) is the one-line message."""

    def __init__(self, name: str, path: str, value: str, expected: str) -> None:
        self.name = name
        self.key = path
        self.value = value
        self.expected = expected
        super().__init__(f"scenario {name}: key {path}: value {value}: expected {expected}")


# --- the validation table ----------------------------------------------------------------------

Pred = Callable[[float], bool]


@dataclass(frozen=True)
class Rule:
    """One key of the format.

    kind: "object" (a nested object; its keys are the rules whose path starts with it),
    "number", "int" (a number with an integer value, checked by `ok`), "bool", "enum" (a
    string of `choices`), "array" (of `length` numbers, each checked by `ok`).  `ok` is the
    range predicate of a number (or of each array element), `expected` its text in messages.
    """

    path: str
    kind: str
    expected: str
    ok: Pred | None = None
    length: int = 0
    choices: tuple[str, ...] = ()
    optional: bool = False
    default: Any = None


def _gt0(v: float) -> bool:
    return v > 0.0


def _ge0(v: float) -> bool:
    return v >= 0.0


def _any(v: float) -> bool:
    return True


def _num(path: str, ok: Pred, expected: str) -> Rule:
    return Rule(path, "number", expected, ok)


def _arr(path: str, length: int, ok: Pred, expected: str) -> Rule:
    return Rule(path, "array", expected, ok, length=length)


def _sensor_rules() -> tuple[Rule, ...]:
    """The optional `sensors` section (docs/navigation.md §2); every key optional."""
    out: list[Rule] = [
        Rule("sensors", "object", "an object", optional=True),
        Rule("sensors.seed", "int", "an integer in [0, 2^53)", lambda v: 0 <= v < SEED_MAX,
             optional=True, default=int(nav_defaults()["SEED"])),
    ]
    for g, (_gid, m) in SENSOR_GROUPS.items():
        p = f"sensors.{g}"
        out += [
            Rule(p, "object", "an object", optional=True),
            Rule(f"{p}.enabled", "bool", "true or false", optional=True,
                 default=_sensor_default(g, "enabled")),
            Rule(f"{p}.sigma", "array", "a finite number > 0", _gt0, length=m, optional=True,
                 default=_sensor_default(g, "sigma")),
            Rule(f"{p}.bias", "array", "a finite number", _any, length=m, optional=True,
                 default=_sensor_default(g, "bias")),
            Rule(f"{p}.interval_s", "number", "a finite number > 0", _gt0, optional=True,
                 default=_sensor_default(g, "interval_s")),
            Rule(f"{p}.latency_s", "number", "a finite number >= 0", _ge0, optional=True,
                 default=_sensor_default(g, "latency_s")),
            Rule(f"{p}.dropout", "number", "a probability in [0, 1)", lambda v: 0.0 <= v < 1.0,
                 optional=True, default=_sensor_default(g, "dropout")),
        ]
    return tuple(out)


def _nav_rules() -> tuple[Rule, ...]:
    """The optional `nav` section: the filter's tuning (docs/navigation.md §3.5)."""
    def opt(path: str, kind: str, expected: str, ok: Pred, length: int = 0) -> Rule:
        return Rule(path, kind, expected, ok, length=length, optional=True,
                    default=_nav_default(path.split(".")[1]))

    return (
        Rule("nav", "object", "an object", optional=True),
        opt("nav.p0_sigma", "array", "a finite number > 0", _gt0, NAV_NXI),
        opt("nav.tau_a_s", "number", "a finite number > 0", _gt0),
        opt("nav.sigma_a", "array", "a finite number >= 0", _ge0, NAV_NA),
        opt("nav.q", "array", "a finite number >= 0", _ge0, NAV_NA),
        opt("nav.bias_sigma", "array", "a finite number >= 0", _ge0, NAV_NZ),
        opt("nav.gate", "array", "a finite number > 0", _gt0, len(SENSOR_GROUPS)),
        opt("nav.reject_hold", "int", "an integer in [1, 1000000]",
            lambda v: 1 <= v <= REJECT_MAX),
        opt("nav.reject_safe", "int", "an integer in [1, 1000000]",
            lambda v: 1 <= v <= REJECT_MAX),
    )


# The table. Order = the order in which keys are checked (and documented).
RULES: tuple[Rule, ...] = (
    _num("nu", lambda v: 0.0 < v < 0.5, "a number in (0, 0.5)"),
    _num("l_m", _gt0, "a number > 0"),
    _num("omega", _gt0, "a number > 0"),
    _num("omega_B", _ge0, "a number >= 0"),
    _num("m1", _gt0, "a number > 0"),
    _num("m2", _gt0, "a number > 0"),
    _num("kc", _gt0, "a number > 0"),
    _num("Cr", lambda v: 0.0 <= v <= 2.0, "a number in [0, 2]"),
    _num("solar_flux", _gt0, "a number > 0"),
    _num("c_light", _gt0, "a number > 0"),
    Rule("srp", "object", "an object"),
    Rule("srp.enabled", "bool", "true or false"),
    _num("srp.A1", _ge0, "a number >= 0"),
    _num("srp.A2", _ge0, "a number >= 0"),
    _num("srp.cone_deg", lambda v: abs(v) <= 90.0, "a number with |v| <= 90"),
    _num("srp.clock_deg", lambda v: abs(v) <= 360.0, "a number with |v| <= 360"),
    _num("debye_m", _gt0, "a number > 0"),
    Rule("initial", "object", "an object"),
    _arr("initial.dpos_km", 3, lambda v: abs(v) <= 1e5, "a number with |v| <= 1e5"),
    _num("initial.alpha", lambda v: abs(v) < ANGLE_BOUND, "a number with |v| < 1.5707963 (pi/2)"),
    _num("initial.beta", lambda v: abs(v) < ANGLE_BOUND, "a number with |v| < 1.5707963 (pi/2)"),
    _num("initial.Ld_m", _gt0, "a number > 0"),
    _arr("initial.rates", NU, _any, "a finite number"),
    Rule("initial.vel_mps", "array", "a number with |v| <= 1e3 (m/s)", lambda v: abs(v) <= 1e3,
         length=3, optional=True, default=(0.0, 0.0, 0.0)),
    Rule("target", "object", "an object"),
    _num("target.Ld_m", _gt0, "a number > 0"),
    Rule("control", "object", "an object"),
    _arr("control.Q", NX, _ge0, "a number >= 0"),
    _arr("control.R_u", NU, _gt0, "a number > 0"),
    _num("control.rho", _gt0, "a number > 0"),
    _arr("control.k", 2, _any, "a finite number"),
    _arr("control.c", 2, _ge0, "a number >= 0"),
    _num("control.period_s", _gt0, "a number > 0"),
    _num("control.debye_m", _gt0, "a number > 0"),
    Rule("control.feedforward", "bool", "true or false"),
    Rule("control.design", "enum", "one of " + ", ".join(f'"{c}"' for c in DESIGNS),
         choices=DESIGNS, optional=True, default="theta_d"),
    Rule("control.sdc", "enum", "one of " + ", ".join(f'"{c}"' for c in SDCS),
         choices=SDCS, optional=True, default="moon"),
    Rule("limits", "object", "an object"),
    _num("limits.thrust_N", _gt0, "a number > 0"),
    _num("limits.torque_Nm", _gt0, "a number > 0"),
    _num("limits.charge_C", _gt0, "a number > 0"),
    Rule("sim", "object", "an object"),
    # the cross-key rule (<= period_s, integer ratio) is applied after the table
    _num("sim.rk4_step_s", _gt0, "a number > 0"),
    _num("sim.duration_days", lambda v: 0.0 < v <= 1000.0, "a number in (0, 1000]"),
    # truth-side model errors the flight software does not know (docs/model.md §11)
    Rule("plant_errors", "object", "an object", optional=True),
    Rule("plant_errors.mass_scale", "array", "a number in (0, 10]", lambda v: 0.0 < v <= 10.0,
         length=2, optional=True, default=(1.0, 1.0)),
    Rule("plant_errors.thrust_scale", "array", "a number in [0, 2]", lambda v: 0.0 <= v <= 2.0,
         length=3, optional=True, default=(1.0, 1.0, 1.0)),
    Rule("plant_errors.thrust_rot_rad", "array", "a number in [-1, 1] (rad)",
         lambda v: abs(v) <= 1.0, length=3, optional=True, default=(0.0, 0.0, 0.0)),
    Rule("plant_errors.torque_scale", "array", "a number in [0, 2]", lambda v: 0.0 <= v <= 2.0,
         length=2, optional=True, default=(1.0, 1.0)),
    Rule("plant_errors.coulomb_scale", "number", "a number in [0, 2]", lambda v: 0.0 <= v <= 2.0,
         optional=True, default=1.0),
    *_sensor_rules(),
    *_nav_rules(),
)

_RULE_BY_PATH: dict[str, Rule] = {r.path: r for r in RULES}


def _children(prefix: str) -> list[Rule]:
    """Rules directly inside the object at `prefix` ("" = root)."""
    out = []
    for r in RULES:
        parent, _, _leaf = r.path.rpartition(".")
        if parent == prefix:
            out.append(r)
    return out


# --- the values --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Srp:
    enabled: bool
    A1: float
    A2: float
    cone_deg: float
    clock_deg: float


@dataclass(frozen=True)
class Initial:
    dpos_km: tuple[float, float, float]
    alpha: float
    beta: float
    Ld_m: float
    rates: tuple[float, ...]  # x' y' z' alpha' beta' eps' (non-dimensional)
    vel_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x' y' z' in m/s instead


@dataclass(frozen=True)
class Target:
    Ld_m: float


@dataclass(frozen=True)
class Control:
    Q: tuple[float, ...]
    R_u: tuple[float, ...]
    rho: float
    k: tuple[float, float]
    c: tuple[float, float]
    period_s: float
    debye_m: float
    feedforward: bool
    design: str = "theta_d"
    sdc: str = "moon"


@dataclass(frozen=True)
class Limits:
    thrust_N: float
    torque_Nm: float
    charge_C: float


@dataclass(frozen=True)
class SimSettings:
    rk4_step_s: float
    duration_days: float


@dataclass(frozen=True)
class PlantErrors:
    """Truth-side model errors (docs/model.md §11): the plant's masses are m_i x mass_scale[i];
    the thrust that acts is R(thrust_rot_rad) (thrust_scale o T), the torques
    torque_scale o T, the Coulomb force coulomb_scale x T_L. The defaults are the nominal
    plant; the flight software's table never sees these."""

    mass_scale: tuple[float, float] = (1.0, 1.0)
    thrust_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    thrust_rot_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_scale: tuple[float, float] = (1.0, 1.0)
    coulomb_scale: float = 1.0


@dataclass(frozen=True)
class SensorGroup:
    """One sensor group (docs/navigation.md §2), physical units: OD sigma and bias in m
    (x y z) and m/s (x' y' z'), range in m, angles in rad; intervals and latency in s."""

    enabled: bool
    sigma: tuple[float, ...]
    bias: tuple[float, ...]
    interval_s: float
    latency_s: float
    dropout: float


@dataclass(frozen=True)
class Sensors:
    """The `sensors` section: the RNG's seed and the groups by name (SENSOR_GROUPS)."""

    seed: int
    od: SensorGroup
    range: SensorGroup
    angles: SensorGroup

    def group(self, name: str) -> SensorGroup:
        return {"od": self.od, "range": self.range, "angles": self.angles}[name]


@dataclass(frozen=True)
class Nav:
    """The `nav` section, the filter's tuning in physical units (docs/navigation.md §3.5);
    the defaults of config/ctf_nav_defaults.h for absent keys."""

    p0_sigma: tuple[float, ...] = field(default_factory=lambda: _nav_default("p0_sigma"))
    tau_a_s: float = field(default_factory=lambda: _nav_default("tau_a_s"))
    sigma_a: tuple[float, ...] = field(default_factory=lambda: _nav_default("sigma_a"))
    q: tuple[float, ...] = field(default_factory=lambda: _nav_default("q"))
    bias_sigma: tuple[float, ...] = field(default_factory=lambda: _nav_default("bias_sigma"))
    gate: tuple[float, ...] = field(default_factory=lambda: _nav_default("gate"))
    reject_hold: int = field(default_factory=lambda: _nav_default("reject_hold"))
    reject_safe: int = field(default_factory=lambda: _nav_default("reject_safe"))


@dataclass(frozen=True)
class Scenario:
    path: str  # the file it came from (or the name given to parse_scenario)
    nu: float
    l_m: float
    omega: float
    omega_B: float
    m1: float
    m2: float
    kc: float
    Cr: float
    solar_flux: float
    c_light: float
    srp: Srp
    debye_m: float
    initial: Initial
    target: Target
    control: Control
    limits: Limits
    sim: SimSettings
    plant_errors: PlantErrors = PlantErrors()
    # the sensors the plant flies (None: no `sensors` section, the perfect state is sent)
    sensors: Sensors | None = None
    nav: Nav = field(default_factory=Nav)

    @property
    def has_sensors(self) -> bool:
        return self.sensors is not None


# --- parsing -----------------------------------------------------------------------------------


class _JsonFloat(float):
    """A float that remembers its JSON text (for messages: 1e999 stays '1e999')."""

    text: str

    def __new__(cls, text: str) -> "_JsonFloat":
        obj = super().__new__(cls, float(text))
        obj.text = text
        return obj


class _Dup(Exception):
    def __init__(self, key: str) -> None:
        self.key = key


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _Dup(k)
        out[k] = v
    return out


def _show(v: Any, limit: int = 60) -> str:
    """JSON text of a value for a message (one line, abbreviated)."""
    if isinstance(v, _JsonFloat):
        s = v.text
    elif isinstance(v, float) and not math.isfinite(v):
        s = "NaN" if math.isnan(v) else ("Infinity" if v > 0 else "-Infinity")
    else:
        try:
            s = json.dumps(v, separators=(",", ":"), allow_nan=True)
        except (TypeError, ValueError):
            s = repr(v)
    s = " ".join(s.split())
    return s if len(s) <= limit else s[: limit - 3] + "..."


def parse_scenario(text: str, name: str) -> Scenario:
    """Validates the JSON `text`; `name` stands for the file in messages."""
    if text.strip() == "":
        raise ScenarioError(name, "(document)", "(empty)", "a JSON object")
    try:
        doc = json.loads(text, object_pairs_hook=_pairs, parse_float=_JsonFloat,
                         parse_constant=lambda s: _JsonFloat(s))
    except _Dup as e:
        raise ScenarioError(name, _locate_dup(text, e.key), "(duplicate)",
                            "each key once per object") from None
    except json.JSONDecodeError as e:
        snippet = _show(text[max(0, e.pos - 10): e.pos + 10], 30)
        raise ScenarioError(name, "(document)", snippet,
                            f"JSON text (line {e.lineno} column {e.colno}: {e.msg})") from None
    except (RecursionError, ValueError) as e:
        raise ScenarioError(name, "(document)", "(unparsable)", f"JSON text ({e})") from None
    return validate_scenario(doc, name)


def _locate_dup(text: str, key: str) -> str:
    """Dotted path of the duplicated key (searches the object tree with a path-aware hook)."""
    result: list[str] = []

    def search(obj: Any, prefix: str) -> None:
        if isinstance(obj, list):
            for i, item in enumerate(obj):
                search(item, f"{prefix}[{i}]")
        elif isinstance(obj, _DupList):
            keys = [k for k, _ in obj.pairs]
            for k, v in obj.pairs:
                p = f"{prefix}.{k}" if prefix else k
                if keys.count(k) > 1 and not result:
                    result.append(p)
                search(v, p)

    tree = json.loads(text, object_pairs_hook=_DupList, parse_float=_JsonFloat,
                      parse_constant=lambda s: _JsonFloat(s))
    search(tree, "")
    return result[0] if result else key


class _DupList:
    def __init__(self, pairs: list[tuple[str, Any]]) -> None:
        self.pairs = pairs


def load_scenario(path: str | Path) -> Scenario:
    """Reads and validates the scenario file at `path`."""
    name = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise ScenarioError(name, "(file)", f"(unreadable: {e.strerror or e})",
                            "a readable JSON file") from None
    try:
        text = raw.decode("utf-8-sig")  # a leading byte-order mark is ignored (RFC 8259 8.1)
    except UnicodeDecodeError as e:
        raise ScenarioError(name, "(document)", f"(byte {e.start} not UTF-8)",
                            "JSON text in UTF-8") from None
    return parse_scenario(text, name)


# --- validation --------------------------------------------------------------------------------


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _as_finite(name: str, path: str, v: Any, expected: str) -> float:
    if not _is_number(v):
        raise ScenarioError(name, path, _show(v), expected)
    try:
        f = float(v)
    except OverflowError:  # an integer literal too large for a double
        raise ScenarioError(name, path, _show(v), expected) from None
    if not math.isfinite(f):
        raise ScenarioError(name, path, _show(v), expected)
    return f


def _check_value(name: str, rule: Rule, v: Any) -> Any:
    if rule.kind == "number":
        f = _as_finite(name, rule.path, v, rule.expected)
        assert rule.ok is not None
        if not rule.ok(f):
            raise ScenarioError(name, rule.path, _show(v), rule.expected)
        return f
    if rule.kind == "int":
        f = _as_finite(name, rule.path, v, rule.expected)
        assert rule.ok is not None
        if not rule.ok(f) or not f.is_integer():
            raise ScenarioError(name, rule.path, _show(v), rule.expected)
        return int(f)
    if rule.kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(name, rule.path, _show(v), rule.expected)
        return v
    if rule.kind == "enum":
        if not isinstance(v, str) or v not in rule.choices:
            raise ScenarioError(name, rule.path, _show(v), rule.expected)
        return v
    if rule.kind == "array":
        if not isinstance(v, list) or len(v) != rule.length:
            raise ScenarioError(name, rule.path, _show(v),
                                f"an array of {rule.length} numbers")
        out = []
        assert rule.ok is not None
        for i, item in enumerate(v):
            p = f"{rule.path}[{i}]"
            f = _as_finite(name, p, item, rule.expected)
            if not rule.ok(f):
                raise ScenarioError(name, p, _show(item), rule.expected)
            out.append(f)
        return tuple(out)
    raise AssertionError(rule.kind)


def _check_object(name: str, prefix: str, obj: Any, values: dict[str, Any]) -> None:
    label = prefix if prefix else "(document)"
    if not isinstance(obj, dict):
        raise ScenarioError(name, label, _show(obj), "a JSON object")
    kids = _children(prefix)
    known = {r.path.rpartition(".")[2] for r in kids}
    for k in obj:
        if k not in known:
            p = f"{prefix}.{k}" if prefix else k
            raise ScenarioError(name, p, _show(obj[k]),
                                "no such key (known: " + ", ".join(sorted(known)) + ")")
    for r in kids:
        leaf = r.path.rpartition(".")[2]
        if leaf not in obj:
            if r.optional and r.kind == "object":  # an absent section: its defaults
                _check_object(name, r.path, {}, values)
                continue
            if r.optional:
                values[r.path] = r.default
                continue
            raise ScenarioError(name, r.path, "(missing)", r.expected)
        if r.kind == "object":
            _check_object(name, r.path, obj[leaf], values)
        else:
            values[r.path] = _check_value(name, r, obj[leaf])


def validate_scenario(doc: Any, name: str = "(memory)") -> Scenario:
    """Validates a decoded JSON document against `RULES` and returns the values."""
    v: dict[str, Any] = {}
    _check_object(name, "", doc, v)

    step, period = v["sim.rk4_step_s"], v["control.period_s"]
    if step > period:
        raise ScenarioError(name, "sim.rk4_step_s", _show(step),
                            f"a number <= control.period_s ({_show(period)})")
    ratio = period / step
    n = round(ratio)
    if n < 1 or abs(ratio - n) > STEP_RATIO_RTOL * n:
        raise ScenarioError(name, "sim.rk4_step_s", _show(step),
                            f"a whole fraction of control.period_s ({_show(period)}): "
                            f"period_s/rk4_step_s = {ratio:.12g} is not an integer")

    for i, (vm, r) in enumerate(zip(v["initial.vel_mps"], v["initial.rates"])):
        if vm != 0.0 and r != 0.0:
            raise ScenarioError(name, f"initial.vel_mps[{i}]", _show(vm),
                                "0 where initial.rates gives the same rate (one of the two, "
                                "not both)")

    def f(p: str) -> Any:
        x = v[p]
        return float(x) if isinstance(x, float) else x

    # docs/navigation.md §2: intervals and latencies are whole numbers of control periods,
    # 0 <= latency < interval (at most one measurement of a group in flight)
    groups: dict[str, SensorGroup] = {}
    for g in SENSOR_GROUPS:
        p = f"sensors.{g}"
        iv = v[f"{p}.interval_s"]
        if iv is None:  # range and angles: one control period
            iv = nav_defaults()[f"{g.upper()}_INTERVAL_PERIODS"] * period
        lat = v[f"{p}.latency_s"]
        n, nl = iv / period, lat / period
        nw, lw = round(n), round(nl)
        if nw < 1 or abs(n - nw) > STEP_RATIO_RTOL * nw:
            raise ScenarioError(name, f"{p}.interval_s", _show(iv),
                                f"a whole multiple (>= 1) of control.period_s ({_show(period)})")
        if abs(nl - lw) > STEP_RATIO_RTOL * max(lw, 1):
            raise ScenarioError(name, f"{p}.latency_s", _show(lat),
                                f"a whole multiple (>= 0) of control.period_s ({_show(period)})")
        if lw >= nw:
            raise ScenarioError(name, f"{p}.latency_s", _show(lat),
                                f"a latency below the group's interval_s ({_show(iv)})")
        groups[g] = SensorGroup(enabled=v[f"{p}.enabled"], sigma=tuple(v[f"{p}.sigma"]),
                                bias=tuple(v[f"{p}.bias"]), interval_s=float(iv),
                                latency_s=float(lat), dropout=float(v[f"{p}.dropout"]))
    if v["nav.reject_hold"] >= v["nav.reject_safe"]:
        raise ScenarioError(name, "nav.reject_hold", _show(v["nav.reject_hold"]),
                            f"an integer below nav.reject_safe ({v['nav.reject_safe']})")
    sensors = Sensors(seed=v["sensors.seed"], **groups) if "sensors" in doc else None
    nav = Nav(p0_sigma=tuple(v["nav.p0_sigma"]), tau_a_s=f("nav.tau_a_s"),
              sigma_a=tuple(v["nav.sigma_a"]), q=tuple(v["nav.q"]),
              bias_sigma=tuple(v["nav.bias_sigma"]), gate=tuple(v["nav.gate"]),
              reject_hold=v["nav.reject_hold"], reject_safe=v["nav.reject_safe"])

    return Scenario(
        path=name,
        nu=f("nu"), l_m=f("l_m"), omega=f("omega"), omega_B=f("omega_B"),
        m1=f("m1"), m2=f("m2"), kc=f("kc"), Cr=f("Cr"),
        solar_flux=f("solar_flux"), c_light=f("c_light"),
        srp=Srp(enabled=v["srp.enabled"], A1=f("srp.A1"), A2=f("srp.A2"),
                cone_deg=f("srp.cone_deg"), clock_deg=f("srp.clock_deg")),
        debye_m=f("debye_m"),
        initial=Initial(dpos_km=v["initial.dpos_km"], alpha=f("initial.alpha"),
                        beta=f("initial.beta"), Ld_m=f("initial.Ld_m"),
                        rates=v["initial.rates"], vel_mps=tuple(v["initial.vel_mps"])),
        target=Target(Ld_m=f("target.Ld_m")),
        control=Control(Q=v["control.Q"], R_u=v["control.R_u"], rho=f("control.rho"),
                        k=v["control.k"], c=v["control.c"], period_s=f("control.period_s"),
                        debye_m=f("control.debye_m"), feedforward=v["control.feedforward"],
                        design=v["control.design"], sdc=v["control.sdc"]),
        limits=Limits(thrust_N=f("limits.thrust_N"), torque_Nm=f("limits.torque_Nm"),
                      charge_C=f("limits.charge_C")),
        sim=SimSettings(rk4_step_s=f("sim.rk4_step_s"),
                        duration_days=f("sim.duration_days")),
        plant_errors=PlantErrors(
            mass_scale=tuple(v["plant_errors.mass_scale"]),
            thrust_scale=tuple(v["plant_errors.thrust_scale"]),
            thrust_rot_rad=tuple(v["plant_errors.thrust_rot_rad"]),
            torque_scale=tuple(v["plant_errors.torque_scale"]),
            coulomb_scale=f("plant_errors.coulomb_scale")),
        sensors=sensors,
        nav=nav,
    )


def initial_rates(s: Scenario) -> tuple[float, ...]:
    """The six non-dimensional initial rates: initial.rates with initial.vel_mps (m/s)
    converted (d/dtau = v / (l omega)) and added to x' y' z'."""
    r = list(s.initial.rates)
    for i in range(3):
        r[i] += s.initial.vel_mps[i] / (s.l_m * s.omega)
    return tuple(r)


def substeps(s: Scenario) -> int:
    """RK4 sub-steps per control period (period_s / rk4_step_s, validated integer)."""
    return int(round(s.control.period_s / s.sim.rk4_step_s))


def steps(s: Scenario) -> int:
    """Control steps in the run (rounded to the nearest whole period)."""
    return int(round(s.sim.duration_days * 86400.0 / s.control.period_s))


def sensor_steps(s: Scenario, group: str) -> tuple[int, int]:
    """(N_g, L_g): group `group` measures every N_g control steps and delivers L_g steps
    after the epoch (docs/navigation.md §2)."""
    assert s.sensors is not None
    g = s.sensors.group(group)
    return (int(round(g.interval_s / s.control.period_s)),
            int(round(g.latency_s / s.control.period_s)))


def rule(path: str) -> Rule:
    """The rule of a key path (array paths without the index)."""
    return _RULE_BY_PATH[path]


def as_mapping(s: Scenario) -> Mapping[str, Any]:
    """The scenario as a JSON-ready dict (the format of the files)."""
    from dataclasses import asdict

    d = asdict(s)
    d.pop("path")
    if d["sensors"] is None:
        d.pop("sensors")

    def fix(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: fix(x) for k, x in o.items()}
        if isinstance(o, tuple):
            return [fix(x) for x in o]
        return o

    return fix(d)
