"""Truth-side model errors (docs/model.md §11): the plant_errors section reaches the C plant
(`ctf-sim deriv`, `ctf-batch`) and the Python reference plant, and each error acts as its
closed form says.

The closed-form tests take the input term of the C plant's dX/dtau as the difference of two
evaluations at one state (with the input, and with zero input), so the free dynamics cancel,
and compare it with the nominal plant's input term and the formulas of docs/model.md §3:
a thrust scale k multiplies the thrust acceleration by k; a misalignment keeps |T|, keeps the
component along its axis and turns the rest by its angle, right-handed; a mass error changes
T/(m omega^2 l) by m/m' and the torque and Coulomb terms by (b m)/(b' m'); torque and Coulomb
scales multiply their terms. A scenario without the section, or with a neutral one, runs
bit-identically (the batch history).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from ctfsil import batch, closedloop, design, model
from ctfsil.scenario import load_scenario

SEED = 20140602
N = 200
DEFAULT = Path(__file__).resolve().parents[2] / "harness" / "scenarios" / "paper-tuned.json"
# the input term of a row is a difference of two O(1) evaluations: its rounding is ~1e-16 of
# the row's free terms (~1), the inputs below give terms of ~1e-2, so 1e-10 relative leaves
# a margin of 1e4 and still catches any wrong factor (the errors are 1 % to 50 %)
RTOL = 1e-10


def _states(p: model.PlantParams, rng: np.random.Generator, n: int) -> np.ndarray:
    """States near L2: offsets of ~400 km, angles up to 0.5 rad, Ld 10-60 m, small rates."""
    X = np.zeros((n, 12))
    X[:, 0] = p.x_l2 + rng.normal(0.0, 1e-3, n)
    X[:, 1:3] = rng.normal(0.0, 1e-3, (n, 2))
    X[:, 3:5] = rng.uniform(-0.5, 0.5, (n, 2))
    X[:, 5] = rng.uniform(10.0, 60.0, n) / p.l
    X[:, 6:9] = rng.normal(0.0, 1e-4, (n, 3))
    X[:, 9:11] = rng.normal(0.0, 0.1, (n, 2))
    X[:, 11] = rng.normal(0.0, 1e-9, n)
    return X


def _deriv(ctf_sim: Any, path: Path, tau: np.ndarray, X: np.ndarray, thrust: np.ndarray,
           torque: np.ndarray, q: np.ndarray) -> np.ndarray:
    lines = [" ".join(repr(float(v)) for v in [tau[k], *X[k], *thrust[k], *torque[k], *q[k]])
             for k in range(len(tau))]
    r = ctf_sim.run(["deriv", "--scenario", str(path)], stdin="\n".join(lines) + "\n")
    assert r.returncode == 0, f"ctf-sim deriv exited {r.returncode}: {r.stderr}"
    out = np.array([ln.split() for ln in r.stdout.splitlines() if ln.strip()], dtype=float)
    assert out.shape == (len(tau), 12)
    return out


def _with_errors(d: dict[str, Any], errors: dict[str, Any]) -> dict[str, Any]:
    d = copy.deepcopy(d)
    d["plant_errors"] = errors
    return d


@pytest.fixture
def probe(paper_dict: dict[str, Any]) -> dict[str, np.ndarray]:
    """States, times and inputs: thrust ~5 mN per axis, torques ~1e-4 N m, charges ~1 uC."""
    p = model.PlantParams.from_scenario(load_scenario(DEFAULT))
    rng = np.random.default_rng(SEED)
    return {"tau": rng.uniform(0.0, 10.0, N), "X": _states(p, rng, N),
            "thrust": rng.normal(0.0, 5e-3, (N, 3)), "torque": rng.normal(0.0, 1e-4, (N, 2)),
            "q": rng.uniform(0.5e-6, 3e-6, (N, 2)), "zero3": np.zeros((N, 3)),
            "zero2": np.zeros((N, 2))}


def _input_terms(ctf_sim: Any, path: Path, pr: dict[str, np.ndarray]
                 ) -> dict[str, np.ndarray]:
    """The C plant's input terms of rows 6..11 at the probe states, one input at a time."""
    t, X, z3, z2 = pr["tau"], pr["X"], pr["zero3"], pr["zero2"]
    free = _deriv(ctf_sim, path, t, X, z3, z2, z2)
    return {"thrust": _deriv(ctf_sim, path, t, X, pr["thrust"], z2, z2)[:, 6:9] - free[:, 6:9],
            "torque": _deriv(ctf_sim, path, t, X, z3, pr["torque"], z2)[:, 9:11]
            - free[:, 9:11],
            "coulomb": _deriv(ctf_sim, path, t, X, z3, z2, pr["q"])[:, 11] - free[:, 11]}


def _close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    err = np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-300))
    assert err <= RTOL, f"{what}: relative error {err:.3g} > {RTOL:g}"


def test_nominal_input_terms_closed_form(ctf_sim: Any, paper_dict: dict[str, Any],
                                         write_scenario: Callable[..., Path],
                                         probe: dict[str, np.ndarray]) -> None:
    """The reference for the others: the nominal C plant's thrust term is T/(m omega^2 l)
    (docs/model.md §3, from the scenario's constants, not from the model)."""
    d = paper_dict
    nom = _input_terms(ctf_sim, write_scenario(d, "nominal.json"), probe)
    m = d["m1"] + d["m2"]
    _close(nom["thrust"], probe["thrust"] / (m * d["omega"] ** 2 * d["l_m"]), "thrust term")


@pytest.mark.parametrize("k", [(0.5, 0.5, 0.5), (0.9, 1.1, 1.0)], ids=["half", "per-axis"])
def test_thrust_scale(ctf_sim: Any, paper_dict: dict[str, Any],
                      write_scenario: Callable[..., Path], probe: dict[str, np.ndarray],
                      k: tuple[float, float, float]) -> None:
    """thrust_scale k: the thrust acceleration is k times the nominal one, per axis; the
    torque and Coulomb terms are unchanged."""
    nom = _input_terms(ctf_sim, write_scenario(paper_dict, "nominal.json"), probe)
    err = _input_terms(ctf_sim, write_scenario(
        _with_errors(paper_dict, {"thrust_scale": list(k)}), "thrust.json"), probe)
    _close(err["thrust"], nom["thrust"] * np.asarray(k), "scaled thrust term")
    assert np.array_equal(err["torque"], nom["torque"])
    assert np.array_equal(err["coulomb"], nom["coulomb"])


@pytest.mark.parametrize("deg,axis", [(1.0, (1.0, 1.0, 1.0)), (3.0, (1.0, 2.0, -1.0)),
                                      (20.0, (0.0, 0.0, 1.0))], ids=["1deg", "3deg", "20deg-z"])
def test_thrust_misalignment_is_a_rotation(ctf_sim: Any, paper_dict: dict[str, Any],
                                           write_scenario: Callable[..., Path],
                                           probe: dict[str, np.ndarray], deg: float,
                                           axis: tuple[float, float, float]) -> None:
    """thrust_rot_rad = angle x unit axis: |a_T| is kept, the component along the axis is
    kept, the perpendicular part is turned by the angle about the axis (right-handed)."""
    n = np.asarray(axis) / np.linalg.norm(axis)
    ang = math.radians(deg)
    nom = _input_terms(ctf_sim, write_scenario(paper_dict, "nominal.json"), probe)["thrust"]
    err = _input_terms(ctf_sim, write_scenario(
        _with_errors(paper_dict, {"thrust_rot_rad": list(ang * n)}), "rot.json"),
        probe)["thrust"]
    _close(np.linalg.norm(err, axis=1), np.linalg.norm(nom, axis=1), "|a_T|")
    along_n, along_e = nom @ n, err @ n
    scale = np.linalg.norm(nom, axis=1)
    assert np.max(np.abs(along_e - along_n) / scale) <= RTOL
    pn = nom - along_n[:, None] * n
    pe = err - along_e[:, None] * n
    turned = np.arctan2(np.cross(pn, pe) @ n, np.sum(pn * pe, axis=1))
    assert np.max(np.abs(turned - ang)) <= 1e-8, f"turned by {turned.min()}..{turned.max()}"


@pytest.mark.parametrize("ms", [(1.2, 1.0), (0.9, 0.9), (1.0, 0.8)])
def test_mass_error(ctf_sim: Any, paper_dict: dict[str, Any],
                    write_scenario: Callable[..., Path], probe: dict[str, np.ndarray],
                    ms: tuple[float, float]) -> None:
    """mass_scale (k1, k2): the plant's masses are k_i m_i; the thrust term changes by m/m'
    and the torque and Coulomb terms by (b m)/(b' m'), b m = m1 m2/m (docs/model.md §3)."""
    m1, m2 = paper_dict["m1"], paper_dict["m2"]
    p1, p2 = ms[0] * m1, ms[1] * m2
    nom = _input_terms(ctf_sim, write_scenario(paper_dict, "nominal.json"), probe)
    err = _input_terms(ctf_sim, write_scenario(
        _with_errors(paper_dict, {"mass_scale": list(ms)}), "mass.json"), probe)
    bm, bm_p = m1 * m2 / (m1 + m2), p1 * p2 / (p1 + p2)
    _close(err["thrust"], nom["thrust"] * (m1 + m2) / (p1 + p2), "thrust term")
    _close(err["torque"], nom["torque"] * bm / bm_p, "torque terms")
    _close(err["coulomb"], nom["coulomb"] * bm / bm_p, "Coulomb term")


def test_torque_and_coulomb_scale(ctf_sim: Any, paper_dict: dict[str, Any],
                                  write_scenario: Callable[..., Path],
                                  probe: dict[str, np.ndarray]) -> None:
    """torque_scale multiplies each torque term, coulomb_scale the Coulomb term; the thrust
    term is unchanged."""
    nom = _input_terms(ctf_sim, write_scenario(paper_dict, "nominal.json"), probe)
    err = _input_terms(ctf_sim, write_scenario(
        _with_errors(paper_dict, {"torque_scale": [0.8, 1.3], "coulomb_scale": 0.7}),
        "tq.json"), probe)
    _close(err["torque"], nom["torque"] * np.array([0.8, 1.3]), "torque terms")
    _close(err["coulomb"], nom["coulomb"] * 0.7, "Coulomb term")
    assert np.array_equal(err["thrust"], nom["thrust"])


ALL_ERRORS: dict[str, Any] = {"mass_scale": [1.15, 0.85], "thrust_scale": [0.9, 1.05, 0.95],
                              "thrust_rot_rad": [0.02, -0.03, 0.05],
                              "torque_scale": [1.2, 0.75], "coulomb_scale": 1.1}


def test_c_plant_matches_reference_with_errors(ctf_sim: Any, paper_dict: dict[str, Any],
                                               write_scenario: Callable[..., Path],
                                               probe: dict[str, np.ndarray]) -> None:
    """`ctf-sim deriv` with every error set against the reference model.deriv of the same
    scenario (ctfsil.model: its own rotation matrix, a power series), per row to 1e-12 of
    the row's largest term (the tolerance of tests/py/test_plant_reference.py)."""
    path = write_scenario(_with_errors(paper_dict, ALL_ERRORS), "all.json")
    p = model.PlantParams.from_scenario(load_scenario(path))
    pr = probe
    c = _deriv(ctf_sim, path, pr["tau"], pr["X"], pr["thrust"], pr["torque"], pr["q"])
    ref, scale = model.deriv_and_scale(p, pr["tau"], pr["X"], pr["thrust"], pr["torque"],
                                       pr["q"])
    rel = np.abs(c - ref) / np.where(scale > 0, scale, 1.0)
    assert rel.max() <= 1e-12, f"worst {rel.max():.3g} in row {np.argmax(rel.max(axis=0))}"
    # the Lagrangian form (virtual work of the applied inputs) agrees with the closed form
    lag = model.deriv_lagrange(p, pr["tau"][:20], pr["X"][:20], pr["thrust"][:20],
                               pr["torque"][:20], pr["q"][:20])
    assert np.max(np.abs(lag - ref[:20]) / np.where(scale[:20] > 0, scale[:20], 1.0)) <= 1e-10
    # and the errors matter at this tolerance: the nominal plant is far off
    p0 = model.PlantParams.from_scenario(load_scenario(write_scenario(paper_dict, "n.json")))
    ref0 = model.deriv(p0, pr["tau"], pr["X"], pr["thrust"], pr["torque"], pr["q"])
    assert np.max(np.abs(ref0 - ref) / np.where(scale > 0, scale, 1.0)) > 1e-6


def test_rotation_matrix_reference() -> None:
    """model.rotation_matrix: orthonormal, det 1, keeps its axis, turns by |r| (cos of the
    angle from the trace, (tr R - 1)/2)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = rng.uniform(-1.0, 1.0, 3) * 0.5
        R = model.rotation_matrix(r)
        assert np.max(np.abs(R.T @ R - np.eye(3))) <= 1e-14
        assert abs(np.linalg.det(R) - 1.0) <= 1e-14
        assert np.max(np.abs(R @ r - r)) <= 1e-15
        assert abs((np.trace(R) - 1.0) / 2.0 - math.cos(np.linalg.norm(r))) <= 1e-14


# --- through ctf-batch (the lockstep loop) ----------------------------------------------------

STEPS = 3000  # 30 000 s: long enough for the commands to move the state measurably


def _batch_final(tmp_path: Path, doc: dict[str, Any], name: str,
                 history: bool = False) -> tuple[np.ndarray, bytes | None]:
    sp = tmp_path / f"{name}.json"
    sp.write_text(json.dumps(doc))
    hp = tmp_path / f"{name}.hist" if history else None
    res = batch.run(sp, steps=STEPS, history=hp, every=10)
    assert res["returncode"] == 0 and res["exit"] == "ok", res
    return np.asarray(res["X"], float), (hp.read_bytes() if hp is not None else None)


def test_batch_neutral_section_is_bit_identical(tmp_path: Path) -> None:
    """A neutral plant_errors section (all keys at their defaults, or empty) gives the very
    history of the scenario without it."""
    doc = json.loads(DEFAULT.read_text())
    _x, h0 = _batch_final(tmp_path, doc, "absent", history=True)
    neutral = {"mass_scale": [1.0, 1.0], "thrust_scale": [1.0, 1.0, 1.0],
               "thrust_rot_rad": [0.0, 0.0, 0.0], "torque_scale": [1.0, 1.0],
               "coulomb_scale": 1.0}
    for name, sec in (("neutral", neutral), ("empty", {})):
        _x, h = _batch_final(tmp_path, _with_errors(doc, sec), name, history=True)
        assert h == h0, f"{name} section: history differs from the scenario without it"


@pytest.mark.parametrize("case", ["thrust scale 0.5", "thrust misaligned 3 deg",
                                  "mass m1 +20 %", "Coulomb force -20 %"])
def test_batch_errors_reach_the_plant(tmp_path: Path, case: str) -> None:
    """Each error changes the batch trajectory from the nominal one (the held-out cases of
    ctfsil.design.HELDOUT, and a thrust scale of 0.5), while the flight software's table is
    the same (ctf-gen ignores the section)."""
    doc = json.loads(DEFAULT.read_text())
    x0, _ = _batch_final(tmp_path, doc, "nominal")
    ov = ({"plant_errors": {"thrust_scale": [0.5, 0.5, 0.5]}} if case == "thrust scale 0.5"
          else design.HELDOUT[case])
    x1, _ = _batch_final(tmp_path, design.apply_overrides(doc, ov), "err")
    assert not np.array_equal(x0, x1), f"{case}: the plant did not see the error"
    # far above rounding: some component moves by > 1e-6 of its offset from the target
    xt = np.zeros(12)
    xt[0], xt[5] = model.x_l2(doc["nu"]), doc["target"]["Ld_m"] / doc["l_m"]
    rel = np.abs(x1 - x0) / np.maximum(np.abs(x0 - xt), 1e-300)
    assert rel.max() > 1e-6, f"{case}: largest relative change {rel.max():.3g}"


def test_batch_matches_reference_closed_loop_with_errors(tmp_path: Path) -> None:
    """ctf-batch (C plant + flight software) against the Python reference closed loop
    (ctfsil.closedloop: reference plant + reference controller) with every error set: the
    states agree to the report's accuracy tolerance (1e-6 of each component's excursion)
    over 200 steps, while the nominal plant's trajectory is far outside it."""
    doc = _with_errors(json.loads(DEFAULT.read_text()), ALL_ERRORS)
    sp = tmp_path / "all.json"
    sp.write_text(json.dumps(doc))
    hp = tmp_path / "all.hist"
    k = 200
    res = batch.run(sp, steps=k, history=hp, every=1)
    assert res["returncode"] == 0, res
    hb = batch.read_history(hp)
    ref = closedloop.run_closed_loop(sp, steps=k)
    Xb = np.vstack([hb["X"], np.asarray(res["X"])])[: k + 1]
    Xr = ref.X[: k + 1]
    Xt = model.target_state(model.PlantParams.from_scenario(load_scenario(sp)),
                            load_scenario(sp))
    scale = np.max(np.abs(Xr - Xt), axis=0)
    dev = np.max(np.abs(Xb - Xr), axis=0) / scale
    assert dev.max() <= 1e-6, f"batch vs reference: {dev.max():.3g} of the scale"
    nom = closedloop.run_closed_loop(DEFAULT, steps=k)
    assert np.max(np.abs(nom.X[: k + 1] - Xr) / scale) > 1e-4
