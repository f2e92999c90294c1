"""A campaign file (docs/montecarlo.md): its validation (`load_spec`, `parse_spec`; errors name
the file, the key, the value and what was expected) and its draws (`draw`: one list of `--set
key=value` overrides per run, numpy PCG64 from the seed, keys in file order)."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import report, transient
from .design import apply_overrides
from .scenario import ScenarioError, validate_scenario

DISTS = ("uniform", "normal", "list", "choice", "same_as", "index")
APPLY = ("value", "offset", "scale")
# the time histories kept per run (report.histories keys) and the envelope plot's panels
HIST_KEYS = ("pos_err_km", "alpha", "beta", "Ld_m")
# the batch runner's summary (--metrics-json) kept as metrics (ctf-batch run --help)
BATCH_KEYS = ("final_pos_err_m", "final_ld_err_m", "final_alpha_rad", "final_beta_rad",
              "max_thrust_N", "max_torque_Nm", "max_charge_C", "impulse_Ns", "limited_steps",
              "safe_steps", "steps")
TIMING_KEYS = ("wall_s", "batch_wall_s")  # wall-clock costs: not compared by rerun
STATUSES = ("ok", "guard", "invalid", "timeout", "error", "lost")


class CampaignError(ValueError):
    """A campaign file that cannot be used; str(err) names the file, key, value, expected."""

    def __init__(self, name: str, key: str, value: Any, expected: str, *,
                 shown: bool = False) -> None:
        self.name, self.key, self.value, self.expected = name, key, value, expected
        text = str(value) if shown else _show(value)  # shown: already JSON text
        super().__init__(f"campaign {name}: key {key}: value {text}: expected {expected}")


def _show(v: Any, limit: int = 80) -> str:
    if isinstance(v, str) and v.startswith("(") and v.endswith(")"):
        return v  # a description such as "(missing)"
    try:
        s = json.dumps(v, separators=(",", ":"))
    except (TypeError, ValueError):
        s = repr(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


# --- the campaign file ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Dispersion:
    """One dispersed key: `dist` with its parameters, each a scalar or one entry per axis
    (n = the length of the key's value, 1 for a scalar key)."""

    path: str
    dist: str
    apply: str
    n: int  # components (1: a scalar key)
    nominal: Any  # the base scenario's value
    params: dict[str, Any]


@dataclass
class Spec:
    file: str
    name: str
    scenario: str  # absolute path of the base scenario
    runs: int
    seed: int
    overrides: dict[str, Any]
    dispersions: list[Dispersion]
    history_every: int  # control steps between kept history samples; 0: no histories
    metrics: list[str] | None  # None: all
    success: dict[str, dict[str, float]]
    timeout_s: float
    description: str = ""
    doc: dict[str, Any] = field(default_factory=dict)  # the file as read

    def base_doc(self) -> dict[str, Any]:
        return json.loads(Path(self.scenario).read_text())


TOP_KEYS = {"name", "description", "scenario", "runs", "seed", "overrides", "dispersions",
            "history", "metrics", "success", "timeout_s"}


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _lookup(doc: Mapping[str, Any], path: str) -> tuple[bool, Any]:
    cur: Any = doc
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return False, None
        cur = cur[k]
    return True, cur


def _vec(name: str, key: str, v: Any, n: int, what: str) -> np.ndarray:
    """A parameter: a number (broadcast to n) or a list of n numbers."""
    if _is_num(v):
        return np.full(n, float(v))
    if isinstance(v, list) and len(v) == n and all(_is_num(x) for x in v):
        return np.asarray(v, dtype=float)
    raise CampaignError(name, key, v, f"{what}: a finite number or a list of {n} numbers")


def _dispersion(name: str, path: str, d: Any, base: Mapping[str, Any],
                fixed: Mapping[str, Any], earlier: Sequence[str]) -> Dispersion:
    key = f"dispersions.{path}"
    found, nominal = _lookup(base, path)
    if not found:
        raise CampaignError(name, key, "(not in the scenario)",
                            "a key path of the base scenario (e.g. srp.A1, initial.dpos_km)")
    if path in fixed:
        nominal = fixed[path]
    if isinstance(nominal, list):
        if not all(_is_num(x) for x in nominal):
            raise CampaignError(name, key, nominal, "a numeric key (number or numeric array)")
        n = len(nominal)
    elif _is_num(nominal):
        n = 1
    else:
        raise CampaignError(name, key, nominal, "a numeric key (number or numeric array)")
    if not isinstance(d, dict):
        raise CampaignError(name, key, d, 'an object such as {"dist": "uniform", "low": 1, '
                                          '"high": 2}')
    dist = d.get("dist", "(missing)")
    if dist not in DISTS:
        raise CampaignError(name, f"{key}.dist", dist, "one of " + ", ".join(DISTS))
    apply = d.get("apply", "value")
    if apply not in APPLY:
        raise CampaignError(name, f"{key}.apply", apply,
                            "value (the draw is the value), offset (nominal + draw) or "
                            "scale (nominal x draw)")
    allowed = {"dist", "apply"} | {"uniform": {"low", "high"}, "normal": {"mean", "sigma"},
                                   "list": {"values"}, "choice": {"values"},
                                   "same_as": {"key"}, "index": {"base"}}[dist]
    for k in d:
        if k not in allowed:
            raise CampaignError(name, f"{key}.{k}", d[k],
                                f"no such parameter of {dist} (allowed: "
                                + ", ".join(sorted(allowed)) + ")")
    for k in sorted(allowed - {"apply", "dist"}):
        if k not in d and not (dist == "normal" and k == "mean"):
            raise CampaignError(name, f"{key}.{k}", "(missing)", f"the {k} of {dist}")
    p: dict[str, Any] = {}
    if dist == "uniform":
        lo = _vec(name, f"{key}.low", d["low"], n, "low")
        hi = _vec(name, f"{key}.high", d["high"], n, "high")
        if not np.all(hi >= lo):
            raise CampaignError(name, f"{key}.high", d["high"], f">= low ({_show(d['low'])})")
        p = {"low": lo, "high": hi}
    elif dist == "normal":
        default_mean = 0.0 if apply == "offset" else (1.0 if apply == "scale" else nominal)
        mu = _vec(name, f"{key}.mean", d.get("mean", default_mean), n, "mean")
        sg = _vec(name, f"{key}.sigma", d["sigma"], n, "sigma")
        if not np.all(sg >= 0.0):
            raise CampaignError(name, f"{key}.sigma", d["sigma"], "sigma >= 0")
        p = {"mean": mu, "sigma": sg}
    elif dist in ("list", "choice"):
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise CampaignError(name, f"{key}.values", vals, "a non-empty list of values")
        p = {"values": np.stack([_vec(name, f"{key}.values[{i}]", v, n, "each value")
                                 for i, v in enumerate(vals)])}
    elif dist == "index":  # run i gets base + i: a distinct integer per run (a noise seed)
        base = d["base"]
        if isinstance(base, bool) or not isinstance(base, int) or base < 0 or n != 1:
            raise CampaignError(name, f"{key}.base", base,
                                "an integer >= 0, for a key holding one number")
        p = {"base": base}
    else:  # same_as
        other = d["key"]
        if other not in earlier:
            raise CampaignError(name, f"{key}.key", other,
                                "a key dispersed earlier in the file (" +
                                (", ".join(earlier) or "none so far") + ")")
        p = {"key": other}
    return Dispersion(path, dist, apply, n, nominal, p)


def parse_spec(doc: Any, name: str, base_dir: str | os.PathLike = ".") -> Spec:
    """Validates a decoded campaign document; `name` stands for the file in messages and
    the scenario path is relative to `base_dir` (the campaign file's folder)."""
    if not isinstance(doc, dict):
        raise CampaignError(name, "(document)", "(not an object)", "a JSON object")
    for k in doc:
        if k not in TOP_KEYS:
            raise CampaignError(name, k, doc[k], "no such key (allowed: "
                                + ", ".join(sorted(TOP_KEYS)) + ")")
    scn = doc.get("scenario", "(missing)")
    if not isinstance(scn, str) or scn == "(missing)":
        raise CampaignError(name, "scenario", scn, "the base scenario file (a string)")
    scn_path = (Path(base_dir) / scn).resolve()
    try:
        base = json.loads(scn_path.read_text())
    except (OSError, ValueError) as e:
        raise CampaignError(name, "scenario", scn, f"a readable scenario JSON file ({e})") \
            from None
    runs = doc.get("runs", "(missing)")
    if not (isinstance(runs, int) and not isinstance(runs, bool) and runs >= 1):
        raise CampaignError(name, "runs", runs, "an integer >= 1")
    seed = doc.get("seed", "(missing)")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise CampaignError(name, "seed", seed, "an integer >= 0")
    ov = doc.get("overrides", {})
    if not isinstance(ov, dict):
        raise CampaignError(name, "overrides", ov, "an object {key.path: value}")
    for k, v in ov.items():
        found, _ = _lookup(base, k)
        if not found:
            raise CampaignError(name, f"overrides.{k}", v, "a key path of the base scenario")
    disp_doc = doc.get("dispersions", {})
    if not isinstance(disp_doc, dict):
        raise CampaignError(name, "dispersions", disp_doc, "an object {key.path: {dist...}}")
    disps: list[Dispersion] = []
    for path, d in disp_doc.items():
        if path in ov:
            raise CampaignError(name, f"dispersions.{path}", d,
                                "a key not also fixed in overrides")
        disps.append(_dispersion(name, path, d, base, ov, [x.path for x in disps]))
    hist = doc.get("history", {})
    if not isinstance(hist, dict) or set(hist) - {"every"}:
        raise CampaignError(name, "history", hist, '{"every": N} (N control steps between '
                            'kept samples, 0: keep none)')
    every = hist.get("every", 60)
    if not (isinstance(every, int) and not isinstance(every, bool) and every >= 0):
        raise CampaignError(name, "history.every", every, "an integer >= 0")
    mets = doc.get("metrics")
    known = metric_names()
    if mets is not None:
        if not isinstance(mets, list) or not mets:
            raise CampaignError(name, "metrics", mets, "a non-empty list of metric names")
        for i, m in enumerate(mets):
            if m not in known:
                raise CampaignError(name, f"metrics[{i}]", m, "one of " + ", ".join(known))
    succ = doc.get("success", {})
    if not isinstance(succ, dict):
        raise CampaignError(name, "success", succ, '{metric: {"max": x} or {"min": x}}')
    for m, c in succ.items():
        if m not in known:
            raise CampaignError(name, f"success.{m}", c, "a metric name (" + ", ".join(known)
                                + ")")
        if not (isinstance(c, dict) and c and set(c) <= {"min", "max", "abs_max"}
                and all(_is_num(x) for x in c.values())):
            raise CampaignError(name, f"success.{m}", c,
                                '{"max": x}, {"min": x} and/or {"abs_max": x}')
    tmo = doc.get("timeout_s", 600.0)
    if not (_is_num(tmo) and tmo > 0):
        raise CampaignError(name, "timeout_s", tmo, "a number > 0 (seconds per run)")
    nm = doc.get("name", Path(name).stem)
    desc = doc.get("description", "")
    if not isinstance(nm, str) or not isinstance(desc, str):
        raise CampaignError(name, "name", nm, "strings for name and description")
    spec = Spec(file=name, name=nm, scenario=str(scn_path), runs=runs, seed=seed,
                overrides=dict(ov), dispersions=disps, history_every=every, metrics=mets,
                success={k: dict(v) for k, v in succ.items()}, timeout_s=float(tmo),
                description=desc, doc=doc)
    # the fixed overrides must make a valid scenario (the dispersed values are checked per run)
    scenario_of(spec, {})
    return spec


def load_spec(path: str | os.PathLike) -> Spec:
    """Reads and validates a campaign file."""
    name = str(path)
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as e:
        raise CampaignError(name, "(file)", f"(unreadable: {e.strerror or e})",
                            "a readable JSON file") from None
    except ValueError as e:
        raise CampaignError(name, "(document)", f"(not JSON: {e})", "JSON text") from None
    return parse_spec(doc, name, Path(path).resolve().parent)


def scenario_of(spec: Spec, applied: Mapping[str, Any]):
    """The validated scenario (ctfsil.scenario.Scenario) of the base with the fixed overrides
    and `applied` values; raises CampaignError naming the campaign for a bad fixed value."""
    doc = apply_overrides(spec.base_doc(), {**spec.overrides, **applied})
    try:
        return validate_scenario(doc, spec.scenario)
    except ScenarioError as e:
        if not applied:
            raise CampaignError(spec.file, f"overrides.{e.key}", e.value, e.expected,
                                shown=True) from None
        raise


# --- draws ------------------------------------------------------------------------------------


def draw(spec: Spec) -> list[dict[str, Any]]:
    """The applied values of every run: a list (run_id order) of {key path: value} (a float,
    or a list of floats for a vector key). One numpy PCG64 generator seeded with spec.seed
    draws each dispersion for all runs at once, in file order (uniform and normal: an array
    (runs, n); choice: indices); list values are taken in run order, cyclically; index: run
    i gets base + i."""
    rng = np.random.default_rng(spec.seed)
    cols: dict[str, np.ndarray] = {}
    R = spec.runs
    for d in spec.dispersions:
        if d.dist == "uniform":
            x = rng.uniform(d.params["low"], d.params["high"], size=(R, d.n))
        elif d.dist == "normal":
            x = rng.normal(d.params["mean"], d.params["sigma"], size=(R, d.n))
        elif d.dist == "choice":
            x = d.params["values"][rng.integers(0, len(d.params["values"]), size=R)]
        elif d.dist == "list":
            x = d.params["values"][np.arange(R) % len(d.params["values"])]
        elif d.dist == "index":
            x = (d.params["base"] + np.arange(R, dtype=float)).reshape(R, 1)
        else:  # same_as: the other key's applied value
            cols[d.path] = cols[d.params["key"]].copy()
            continue
        nom = np.asarray(d.nominal, dtype=float).reshape(d.n)
        if d.apply == "offset":
            x = nom + x
        elif d.apply == "scale":
            x = nom * x
        cols[d.path] = x
    out: list[dict[str, Any]] = []
    for i in range(R):
        row: dict[str, Any] = {}
        for d in spec.dispersions:
            v = [float(a) for a in cols[d.path][i]]
            row[d.path] = v[0] if d.n == 1 and not isinstance(d.nominal, list) else v
        out.append(row)
    return out


def set_args(spec: Spec, applied: Mapping[str, Any]) -> list[str]:
    """The `--set key=value` strings of a run: the fixed overrides, then the applied values
    (JSON numbers in Python's shortest round-trip form: the C side parses the same doubles)."""
    return [f"{k}={json.dumps(v)}" for k, v in {**spec.overrides, **applied}.items()]


def metric_names() -> list[str]:
    """Every metric a run can have, in table order."""
    t = np.array([0.0, 1.0])
    z = np.zeros(2)
    h = {"t_days": t, "pos_err_km": z, "alpha": z, "beta": z, "Ld_m": z + 35.0,
         "thrust_N": np.zeros((2, 3)), "transverse_N": np.zeros((2, 2)), "coulomb_N": z,
         "q1_C": z}
    names = list(BATCH_KEYS) + ["final_angle_rad"] + list(report.metrics(h))
    names += list(transient.KEYS)
    names += ["mode_changes", "safe_entries", "safe_steps_hist", "hold_steps_hist",
              "stale_steps", "input_error_steps", "claims_reproduced", "claims_evaluated",
              "claims_physical_reproduced", "claims_pass",
              "batch_wall_s", "wall_s"]
    return names
