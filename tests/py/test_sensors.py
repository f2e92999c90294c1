"""The plant's sensor models (docs/navigation.md §2) against an independent Python
implementation (ctfsil.sensors, written from the document) and against their configuration.

- the two loaders read the same sensors and nav sections, defaults included (`ctf-sim sensors`
  against ctfsil.scenario), and --set reaches the section;
- the generator is SplitMix64's finaliser (its published first output for seed 0);
- C and Python measure the same truth to 1e-12 of each value's scale, with the same dropouts;
- the statistics of z - h(X) over many steps: mean and sigma against the configured bias and
  sigma (normal and chi-square bounds at a two-sided 1e-6), dropout fraction against its
  probability (binomial bound at 1e-6);
- reproducibility: the same seed gives the same bits, another seed other numbers;
- a lockstep SIL run with sensors (through a fault proxy that drops states, so that some are
  re-sent): every state message carries FLAG_MEASURED, x[] zero and exactly the measurements
  that ctfsil.sensors derives from the run's own truth (epochs, latency, delivery step,
  values), and a re-sent message carries the same; the batch loop's outcome equals the
  node's at every step (with a flight filter, that is the same inputs); a plant resumed
  from its log while a measurement is in flight still sends exactly the measurements of the
  run's truth;
- without sensors the state message is the perfect state and its measurement fields are
  zero.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats

from ctfsil import batch, logio, sensors, sil
from ctfsil.scenario import SENSOR_GROUPS, load_scenario, nav_defaults, parse_scenario

REPO = Path(__file__).resolve().parents[2]
NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
P_TWO_SIDED = 1e-6  # false-alarm probability of each statistical bound


def _sim(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(sil.binary("ctf-sim")), *args], input=stdin,
                          capture_output=True, text=True, timeout=120)


def _write(tmp_path: Path, name: str, d: dict[str, Any]) -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(d, indent=1))
    return p


def _base() -> dict[str, Any]:
    return json.loads(NAV_SCENARIO.read_text())


# --- the loaders ---------------------------------------------------------------------------


def _c_sections(path: Path, *sets: str) -> dict[str, Any]:
    argv = ["sensors", "--scenario", str(path)]
    for s in sets:
        argv += ["--set", s]
    r = _sim(*argv)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _py_sections(path: Path) -> dict[str, Any]:
    s = load_scenario(path)
    groups = {}
    for g in SENSOR_GROUPS:
        if s.sensors is not None:
            c = s.sensors.group(g)
            groups[g] = {"enabled": c.enabled, "sigma": list(c.sigma), "bias": list(c.bias),
                         "interval_s": c.interval_s, "latency_s": c.latency_s,
                         "dropout": c.dropout}
    n = s.nav
    return {"has_sensors": s.has_sensors, "seed": s.sensors.seed if s.sensors else None,
            "groups": groups,
            "nav": {"p0_sigma": list(n.p0_sigma), "tau_a_s": n.tau_a_s,
                    "sigma_a": list(n.sigma_a), "q": list(n.q), "bias_sigma": list(n.bias_sigma),
                    "gate": list(n.gate), "reject_hold": n.reject_hold,
                    "reject_safe": n.reject_safe}}


def _agree(c: dict[str, Any], py: dict[str, Any]) -> None:
    assert c["has_sensors"] == py["has_sensors"]
    assert c["nav"] == py["nav"]
    if py["has_sensors"]:
        assert c["seed"] == py["seed"]
        for g, v in py["groups"].items():
            got = {k: c["groups"][g][k] for k in v}
            assert got == v, g


def test_loaders_read_the_same_sections(tmp_path: Path) -> None:
    """The C loader (as `ctf-sim sensors` prints it) and the Python loader give the same
    values for a full section, an empty one (all defaults), a partial one and none."""
    d = _base()
    cases = {"full": d}
    empty = _base()
    empty["sensors"] = {}
    cases["empty"] = empty
    partial = _base()
    partial["sensors"] = {"seed": 77, "range": {"sigma": [0.002], "interval_s": 30,
                                                "latency_s": 20, "dropout": 0.1},
                          "od": {"enabled": False, "bias": [1, 2, 3, 1e-4, 0, -1e-4]}}
    partial["nav"] = {"gate": [30, 12, 15], "reject_hold": 3, "q": [0, 0, 0, 1e-20, 1e-20, 0]}
    cases["partial"] = partial
    none = _base()
    del none["sensors"]
    cases["none"] = none
    for name, doc in cases.items():
        p = _write(tmp_path, f"{name}.json", doc)
        _agree(_c_sections(p), _py_sections(p))


def test_defaults_are_the_documented_ones(tmp_path: Path) -> None:
    """An empty section takes docs/navigation.md §1-§2 and §3.5's values (written here from
    the document), which is also what paper-tuned-nav.json spells out; the Python loader
    reads them from the C header config/ctf_nav_defaults.h."""
    empty = _base()
    empty["sensors"] = {}
    p = _write(tmp_path, "empty.json", empty)
    c = _c_sections(p)
    assert c == _c_sections(NAV_SCENARIO)
    od, rg, an = (c["groups"][g] for g in ("od", "range", "angles"))
    assert od["sigma"] == [100, 100, 100, 1e-3, 1e-3, 1e-3] and od["bias"] == [0] * 6
    assert (od["interval_s"], od["latency_s"]) == (86400, 14400)
    assert rg["sigma"] == [0.01] and an["sigma"] == [3e-5, 3e-5]
    # range and angles: one control period, latency 0
    assert (rg["interval_s"], rg["latency_s"], an["interval_s"]) == (10, 0, 10)
    assert all(c["groups"][g]["enabled"] and c["groups"][g]["dropout"] == 0 for g in c["groups"])
    assert [c["groups"][g]["rng_group"] for g in ("od", "range", "angles")] == [1, 2, 3]
    n = c["nav"]
    sig_a = [7.6e-8] * 3 + [1.2e-9] * 2 + [4e-8]
    assert n["p0_sigma"] == [1e3] * 3 + [1e-3] * 2 + [1e-2] + [1e-3] * 3 + [1e-6] * 2 + [1e-3] \
        + sig_a
    assert n["sigma_a"] == sig_a
    # tau_a: the header's value, which is 2 / (ws^2 T_od) of the default scenario rounded to
    # four digits (docs/navigation.md §3.5; ws = omega - omega_B, docs/model.md §5)
    assert n["tau_a_s"] == nav_defaults()["TAU_A_S"]
    doc = json.loads(NAV_SCENARIO.read_text())
    ws = doc["omega"] - doc["omega_B"]
    assert abs(n["tau_a_s"] * ws**2 * od["interval_s"] / 2.0 - 1.0) <= 5e-4
    assert n["q"] == [1e-14] * 3 + [1e-22] * 2 + [1e-15]
    assert n["bias_sigma"] == [0] * 9 and n["gate"] == [22.458, 10.828, 13.816]
    assert (n["reject_hold"], n["reject_safe"]) == (30, 360)
    # the gates are chi-square 99.9 % points of 6, 1 and 2 degrees of freedom
    for gate, m in zip(n["gate"], (6, 1, 2)):
        assert abs(gate - stats.chi2.ppf(0.999, m)) < 5e-4
    assert nav_defaults()["SEED"] == 1


def test_set_overrides_reach_the_section(tmp_path: Path) -> None:
    """--set sensors.range.sigma=... (and an index of it, and the seed) reach the C loader;
    a bad value is reported like a value of the file."""
    c = _c_sections(NAV_SCENARIO, "sensors.range.sigma=[0.5]", "sensors.seed=12",
                    "sensors.od.dropout=0.5", "sensors.angles.sigma[1]=1e-4")
    assert c["groups"]["range"]["sigma"] == [0.5] and c["seed"] == 12
    assert c["groups"]["od"]["dropout"] == 0.5 and c["groups"]["angles"]["sigma"] == [3e-5, 1e-4]
    r = _sim("sensors", "--scenario", str(NAV_SCENARIO), "--set", "sensors.range.sigma=[0]")
    assert r.returncode == 2
    assert f"scenario {NAV_SCENARIO}: key sensors.range.sigma[0]: value " in r.stderr
    # ctf-batch takes the same overrides
    out = batch.run(NAV_SCENARIO, steps=2, sets=["sensors.range.latency_s=10"])
    assert out["returncode"] == 2, out
    assert "key sensors.range.latency_s: value 10" in out["stderr"] + json.dumps(out), out


# --- the generator and the measurements ----------------------------------------------------


def test_generator_is_splitmix64() -> None:
    """mix is SplitMix64's output function: its first output for seed 0 is the published
    0xE220A8397B1DCDAF, and a uniform lies strictly inside (0, 1)."""
    assert int(sensors.mix(0)) == 0xE220A8397B1DCDAF
    u = sensors.uniform(3, 1, np.arange(100000), 0)
    assert u.min() > 0.0 and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 5.0 * np.sqrt(1.0 / 12.0 / u.size)


def _truth(n: int, seed: int) -> np.ndarray:
    """n plausible true states (around L2, tether angles and separation of the paper)."""
    rng = np.random.default_rng(seed)
    X = np.zeros((n, 12))
    X[:, 0] = 1.1556 + 1e-3 * rng.standard_normal(n)
    X[:, 1:3] = 1e-3 * rng.standard_normal((n, 2))
    X[:, 3:5] = 0.1 * rng.standard_normal((n, 2))
    X[:, 5] = (25.0 + 10.0 * rng.random(n)) / 3.89e8
    X[:, 6:9] = 1e-4 * rng.standard_normal((n, 3))
    X[:, 9:11] = 0.1 * rng.standard_normal((n, 2))
    X[:, 11] = 1e-9 * rng.standard_normal(n)
    return X


def _c_measure(path: Path, k: np.ndarray, X: np.ndarray, *sets: str) -> dict[int, np.ndarray]:
    """`ctf-sim measure` on the rows (k, X): group -> rows [k, deliver, valid, tau, z...]."""
    lines = "\n".join(" ".join([str(int(kk))] + [repr(float(v)) for v in x])
                      for kk, x in zip(k, X)) + "\n"
    argv = ["measure", "--scenario", str(path)]
    for s in sets:
        argv += ["--set", s]
    r = _sim(*argv, stdin=lines)
    assert r.returncode == 0, r.stderr
    rows: dict[int, list[list[float]]] = {0: [], 1: [], 2: []}
    for ln in r.stdout.splitlines():
        t = ln.split()
        rows[int(t[0])].append([float(v) for v in t[1:]])
    return {g: np.array(v) for g, v in rows.items()}


def _every_step_scenario(tmp_path: Path, seed: int, **group_edits: dict[str, Any]) -> Path:
    """Every group measuring at every step (OD too, latency 0), with a bias and a dropout so
    that every term of the model is exercised."""
    d = _base()
    d["sensors"] = {
        "seed": seed,
        "od": {"interval_s": 10, "latency_s": 0, "bias": [50, -20, 0, 1e-4, 0, -3e-4],
               "dropout": 0.2},
        "range": {"bias": [0.004], "sigma": [0.01], "dropout": 0.05},
        "angles": {"bias": [1e-4, -2e-5], "sigma": [3e-5, 6e-5], "dropout": 0.3},
    }
    for g, e in group_edits.items():
        d["sensors"][g].update(e)
    return _write(tmp_path, f"every{seed}.json", d)


def test_c_and_python_measure_the_same(tmp_path: Path) -> None:
    """On the same truth both give the same valid flags, epochs, delivery steps and values
    (to 1e-12 of each value's scale: the value or its noise sigma, whichever is larger)."""
    path = _every_step_scenario(tmp_path, seed=2024)
    s = load_scenario(path)
    n = 3000
    k = np.arange(n) * 7 + 11  # steps not starting at 0, every one an epoch (N = 1)
    X = _truth(n, 1)
    c = _c_measure(path, k, X)
    for gi, g in enumerate(("od", "range", "angles")):
        py = sensors.measure(s, g, k, X)
        cg = c[gi]
        assert cg.shape == (n, 4 + py.z.shape[1]), g
        assert np.array_equal(cg[:, 0], k) and np.array_equal(cg[:, 1], py.deliver)
        assert np.array_equal(cg[:, 2].astype(bool), py.valid), g
        assert np.array_equal(cg[:, 3], py.tau), g
        scale = np.maximum(np.abs(py.z), np.asarray(s.sensors.group(g).sigma) /
                           sensors.units(s, g))
        assert np.max(np.abs(cg[:, 4:] - py.z) / scale) <= 1e-12, g


@pytest.mark.parametrize("seed", [0, 1, 2 ** 53 - 1])
def test_measurement_statistics(tmp_path: Path, seed: int) -> None:
    """z - h(X), times each component's unit, over N steps: its mean is the bias (normal
    bound), its variance sigma^2 (chi-square bound), neighbouring steps and components are
    uncorrelated (normal bound on the correlation), and the fraction lost is the dropout
    (binomial bound); each at a two-sided false-alarm probability of 1e-6."""
    path = _every_step_scenario(tmp_path, seed=seed)
    s = load_scenario(path)
    N = 40000
    k = np.arange(N)
    X = _truth(N, 2)
    c = _c_measure(path, k, X)
    zq = stats.norm.ppf(1.0 - P_TWO_SIDED / 2.0)
    for gi, g in enumerate(("od", "range", "angles")):
        cfg = s.sensors.group(g)
        idx = list(sensors.X_INDEX[g])
        e = (c[gi][:, 4:] - X[:, idx]) * sensors.units(s, g)  # physical error, all steps
        bias, sigma = np.asarray(cfg.bias), np.asarray(cfg.sigma)
        mean = e.mean(axis=0)
        assert np.all(np.abs(mean - bias) <= zq * sigma / np.sqrt(N)), (g, mean, bias)
        var_ratio = (N - 1) * e.var(axis=0, ddof=1) / sigma ** 2
        lo, hi = stats.chi2.ppf([P_TWO_SIDED / 2, 1 - P_TWO_SIDED / 2], N - 1)
        assert np.all((var_ratio > lo) & (var_ratio < hi)), (g, var_ratio / (N - 1))
        w = (e - bias) / sigma
        r1 = np.mean(w[1:] * w[:-1], axis=0)  # lag one step
        assert np.all(np.abs(r1) <= zq / np.sqrt(N)), (g, r1)
        if w.shape[1] > 1:
            rc = np.mean(w[:, 1:] * w[:, :-1], axis=0)  # neighbouring components
            assert np.all(np.abs(rc) <= zq / np.sqrt(N)), (g, rc)
        lost = int(np.sum(c[gi][:, 2] == 0))
        lo_b, hi_b = stats.binom.ppf([P_TWO_SIDED / 2, 1 - P_TWO_SIDED / 2], N, cfg.dropout)
        assert lo_b <= lost <= hi_b, (g, lost / N, cfg.dropout)
    # the three groups' dropouts are independent draws (group ids in the key)
    both = np.sum((c[0][:, 2] == 0) & (c[2][:, 2] == 0))
    p = s.sensors.od.dropout * s.sensors.angles.dropout
    lo_b, hi_b = stats.binom.ppf([P_TWO_SIDED / 2, 1 - P_TWO_SIDED / 2], N, p)
    assert lo_b <= both <= hi_b


def test_same_seed_same_bits_other_seed_other_numbers(tmp_path: Path) -> None:
    """Measurements depend on (seed, group, step) only: the same inputs in another order
    give the same lines, the same seed the same bits; another seed changes every value."""
    path = _every_step_scenario(tmp_path, seed=5)
    k = np.arange(500)
    X = _truth(500, 3)
    a = _c_measure(path, k, X)
    perm = np.random.default_rng(0).permutation(500)
    b = _c_measure(path, k[perm], X[perm])
    for g in a:
        assert np.array_equal(a[g][perm], b[g])
    o = _c_measure(path, k, X, "sensors.seed=6")
    for g in a:
        assert np.all(a[g][:, 4:] != o[g][:, 4:]), g
        assert np.array_equal(a[g][:, :2], o[g][:, :2])


def test_epochs_and_delivery_steps(tmp_path: Path) -> None:
    """Group g measures at k mod N_g = 0 and is delivered at k + L_g (`ctf-sim measure`
    lists exactly those epochs)."""
    d = _base()
    d["sensors"] = {"od": {"interval_s": 60, "latency_s": 50}, "range": {"interval_s": 30,
                    "latency_s": 20}, "angles": {"enabled": False}}
    path = _write(tmp_path, "ep.json", d)
    k = np.arange(200)
    c = _c_measure(path, k, _truth(200, 4))
    assert np.array_equal(c[0][:, 0], np.arange(0, 200, 6)) and np.all(c[0][:, 1] - c[0][:, 0]
                                                                        == 5)
    assert np.array_equal(c[1][:, 0], np.arange(0, 200, 3)) and np.all(c[1][:, 1] - c[1][:, 0]
                                                                        == 2)
    assert c[2].size == 0
    s = load_scenario(path)
    assert np.array_equal(sensors.epochs(s, "od", 200), c[0][:, 0])


# --- the closed loops ------------------------------------------------------------------------

SIL_STEPS = 120


def _sil_scenario(tmp_path: Path, seed: int = 6, sensors_on: bool = True) -> Path:
    d = _base()
    if sensors_on:
        # every group with a latency (OD every 10 steps, delivered 9 later; range every 3,
        # 2 later; angles every 7, 6 later) and dropouts on two: with this seed a valid
        # measurement is in flight at every step, so a resume at any step has one to take
        # again (test_sil_resume_takes_the_same_measurements checks it for its step)
        d["sensors"] = {"seed": seed,
                        "od": {"interval_s": 100, "latency_s": 90},
                        "range": {"interval_s": 30, "latency_s": 20, "dropout": 0.2},
                        "angles": {"interval_s": 70, "latency_s": 60, "dropout": 0.3}}
    else:
        del d["sensors"]
    return _write(tmp_path, "sil.json", d)


def _first_per_seq(st: dict[str, np.ndarray]) -> np.ndarray:
    order = np.argsort(st["seq"], kind="stable")
    return order[np.r_[True, np.diff(st["seq"][order]) != 0]]


@pytest.fixture(scope="module")
def sil_measured(tmp_path_factory):
    d = tmp_path_factory.mktemp("sensors_sil")
    scn = _sil_scenario(d)
    res = sil.run(scn, d / "run", steps=SIL_STEPS, timeout_s=180, timeout_ms=40, retries=20,
                  faults={"seed": 4, "state": {"drop": 0.15}})
    return scn, res, d


def test_sil_state_messages_carry_the_measurements(sil_measured, no_leftovers) -> None:
    scn, res, _d = sil_measured
    assert res.status == "ok", res.message
    log = logio.load_npz(res.npz)
    st, tr = log.state, log.truth
    run = st["flags"] & 1 == 0  # not the END_OF_RUN message
    assert np.all(st["flags"][run] & 4 != 0), "FLAG_MEASURED missing"
    assert np.all(st["x"] == 0.0), "the truth leaked into the state message"
    # the run's own truth, one per step, gives what every message must carry
    to = np.argsort(tr["seq"], kind="stable")
    tfirst = to[np.r_[True, np.diff(tr["seq"][to]) != 0]]
    assert np.array_equal(tr["seq"][tfirst], np.arange(SIL_STEPS))
    s = load_scenario(scn)
    want = sensors.expected_messages(s, tr["x"][tfirst])
    k = st["seq"][run]
    for f in ("valid", "od_tau", "od", "range_tau", "range_eps", "angles_tau", "angles"):
        got = st[f][run]
        exp = want[f][k]
        if f == "valid":
            assert np.array_equal(got.astype(np.int64), exp), (k[got != exp], got[got != exp])
        else:
            scale = np.maximum(np.abs(exp), 1e-300)
            assert np.all(np.abs(got - exp) <= 1e-12 * scale), f
    v = want["valid"]
    assert np.any(v & 1) and np.any(v & 2) and np.any(v & 4)  # every group delivered
    for g in ("range", "angles"):  # and some lost, never delivered
        ep = sensors.epochs(s, g, SIL_STEPS)
        m = sensors.measure(s, g, ep, np.zeros((ep.size, 12)))
        assert np.any(~m.valid), g
        late = m.deliver[~m.valid]
        assert np.all(v[late[late < SIL_STEPS]] & sensors.valid_bits()[g] == 0), g
    assert np.sum(v & 1 != 0) == len(range(9, SIL_STEPS, 10))  # OD: epochs 0, 10, .. at k + 9
    # re-sent messages: some, and each the same as its first transmission
    assert np.any(st["resend"] > 0), "the proxy dropped nothing: no re-send to check"
    first = _first_per_seq(st)
    ref = {int(st["seq"][i]): i for i in first}
    for i in np.nonzero(st["resend"] > 0)[0]:
        j = ref[int(st["seq"][i])]
        for f in ("flags", "tau", "valid", "od_tau", "od", "range_tau", "range_eps",
                  "angles_tau", "angles", "x"):
            assert np.array_equal(st[f][i], st[f][j]), (f, int(st["seq"][i]))


def test_batch_flies_the_same_inputs_as_the_node(sil_measured, tmp_path: Path) -> None:
    """ctf-batch with the same scenario: the same number of steps, and the flight software's
    outcome at every step is the node's (the commands of the SIL run)."""
    scn, res, _d = sil_measured
    hist = tmp_path / "h.bin"
    out = batch.run(scn, history=hist, steps=SIL_STEPS)
    assert out["returncode"] == 0, out
    h = batch.read_history(hist)
    log = logio.load_npz(res.npz)
    cmd = log.command
    order = np.argsort(cmd["state_seq"], kind="stable")
    first = order[np.r_[True, np.diff(cmd["state_seq"][order]) != 0]][:SIL_STEPS]
    assert np.array_equal(h["mode"].astype(int), cmd["mode"][first])
    assert np.array_equal(h["reason"].astype(int), cmd["reason"][first])
    for f in ("thrust_N", "torque_Nm", "q_C"):
        assert np.array_equal(h[f], cmd[f][first]), f
    to = np.argsort(log.truth["seq"], kind="stable")
    tfirst = to[np.r_[True, np.diff(log.truth["seq"][to]) != 0]]
    assert np.array_equal(h["X"], log.truth["x"][tfirst])


def _last_per_seq(seq: np.ndarray) -> np.ndarray:
    """Index of the last message of each seq (in log order), seqs ascending."""
    order = np.argsort(seq, kind="stable")
    return order[np.r_[np.diff(seq[order]) != 0, True]]


def test_sil_resume_takes_the_same_measurements(sil_measured, tmp_path: Path,
                                                no_leftovers) -> None:
    """A plant killed and resumed from its log at a step where a measurement is in flight:
    every state message the run ends with (the resumed plant's from its first step on)
    carries exactly the measurements of the run's truth, the one in flight taken again from
    the truth at its epoch before the kill. (That the resumed run with a filter also equals
    the uninterrupted one is test_robust.py's test_restart_of_the_plant_with_the_filter_loses_
    nothing; here the measurements of the run's own truth are checked, whatever it is.)"""
    scn, _res, _d = sil_measured
    # the flight software slowed to 3 ms a step so that the kill lands inside the run
    r2 = sil.run(scn, tmp_path / "resume", steps=SIL_STEPS, timeout_s=180,
                 restart_sim_at_step=50, slow_us=3000)
    assert r2.status == "ok", r2.message
    resumed = tmp_path / "resume" / "sim.2.stderr"
    assert resumed.is_file(), "the plant was not restarted"
    k0 = int(re.search(r"resuming at step (\d+)", resumed.read_text()).group(1))
    s = load_scenario(scn)
    in_flight = []
    for g in ("od", "range", "angles"):
        ep = sensors.epochs(s, g, SIL_STEPS)
        m = sensors.measure(s, g, ep, np.zeros((ep.size, 12)))
        in_flight += list(ep[m.valid & (ep < k0) & (m.deliver >= k0)])
    assert in_flight, f"nothing in flight at the resume step {k0}"
    log = logio.load_npz(r2.npz)
    st, tr = log.state, log.truth
    ti = _last_per_seq(tr["seq"])
    assert np.array_equal(tr["seq"][ti], np.arange(SIL_STEPS))
    want = sensors.expected_messages(s, tr["x"][ti])
    run = np.nonzero(st["flags"] & 1 == 0)[0]
    si = run[_last_per_seq(st["seq"][run])]
    assert np.array_equal(st["seq"][si], np.arange(SIL_STEPS))
    assert st["flags"][si][k0] & 2, "the resumed plant's first state is not RESYNC"
    for f in ("valid", "od_tau", "od", "range_tau", "range_eps", "angles_tau", "angles"):
        got, exp = st[f][si], want[f]
        if f == "valid":
            assert np.array_equal(got.astype(np.int64), exp), np.nonzero(got != exp)
        else:
            assert np.all(np.abs(got - exp) <= 1e-12 * np.abs(exp)), f
    # the measurement in flight was delivered by the resumed plant
    assert np.all(st["valid"][si][k0:] == want["valid"][k0:])


def test_without_sensors_the_message_is_the_perfect_state(tmp_path: Path,
                                                          no_leftovers) -> None:
    """No sensors section: the state message carries the truth (x[] = truth_t.x, bit for
    bit), no FLAG_MEASURED, no valid bit, zero measurement fields; and the batch history
    equals the run's truth."""
    scn = _sil_scenario(tmp_path, sensors_on=False)
    res = sil.run(scn, tmp_path / "run", steps=30, timeout_s=120)
    assert res.status == "ok", res.message
    log = logio.load_npz(res.npz)
    st, tr = log.state, log.truth
    run = st["flags"] & 1 == 0
    assert np.all(st["flags"] & 4 == 0) and np.all(st["valid"] == 0)
    for f in ("od_tau", "od", "range_tau", "range_eps", "angles_tau", "angles"):
        assert np.all(st[f] == 0.0), f
    fs, ft = _first_per_seq({"seq": st["seq"][run]}), _first_per_seq(tr)
    assert np.array_equal(st["x"][run][fs], tr["x"][ft])
    hist = tmp_path / "h.bin"
    out = batch.run(scn, history=hist, steps=30)
    assert out["returncode"] == 0, out
    assert np.array_equal(batch.read_history(hist)["X"], tr["x"][ft])


def test_nav_scenario_states_the_default_tuning() -> None:
    """paper-tuned-nav.json writes out the filter's initial uncertainty and assumed bias sigma
    (a campaign disperses and overrides them, harness/campaigns/mc-nav.json): they are the
    defaults of config/ctf_nav_defaults.h, the section read as if it were absent."""
    scn = Path(__file__).resolve().parents[2] / "harness" / "scenarios" / "paper-tuned-nav.json"
    doc = json.loads(scn.read_text())
    explicit = load_scenario(scn).nav
    doc.pop("nav")
    implicit = parse_scenario(json.dumps(doc), "paper-tuned-nav.json without nav").nav
    assert explicit == implicit
