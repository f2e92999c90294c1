"""The held-out robustness set and make run's exit status (ctfsil.study), on synthetic
study.json data: no study is run here.

A case converges when its run ended normally and the three convergence claims (position,
attitude, length) each have the physical verdict "reproduced"; it holds when it ended normally
and keeps every convergence claim the nominal case of the tuning set reproduces. A case that
does not hold (a claim NOT reproduced, not evaluated, missing, an early stop) is a failure that
`exit_status` lists and that makes the exit status 1; so is a claim of the default design's
SIL run whose physical verdict is not "reproduced". The held-out set counts like the tuning
set (docs/claims.md §1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import pytest

from ctfsil import design, study


def _claim(key: str, verdict: str, ours: str = "ok", criterion: str = "crit") -> dict[str, Any]:
    """A claim with the given physical verdict; the strict one is "NOT reproduced" whatever it
    is, so that a rule reading the strict verdict would be caught."""
    return {"key": key, "claim": key, "paper": "", "criterion": "strict", "ours": ours,
            "physical_criterion": criterion, "reproduced": False, "verdict": "NOT reproduced",
            "physical_verdict": verdict}


def _case(name: str, **verdicts: str) -> dict[str, Any]:
    v = {"position": "reproduced", "attitude": "reproduced", "length": "reproduced"} | verdicts
    return {"name": name, "overrides": {}, "exit": "ok", "reason": "",
            "claims": [_claim(k, x, ours=f"{k}-value", criterion=f"{k}-criterion")
                       for k, x in v.items()]
            + [_claim("thrust_max", "NOT reproduced")]}  # not a convergence claim


def _study(sweep: list[dict[str, Any]], heldout: list[dict[str, Any]],
           sil_claims: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    sil = {} if sil_claims is None else {"paper-tuned.json (Debye 20 m)": {"claims": sil_claims}}
    return {"sweep": sweep, "heldout": heldout, "sil": sil}


def test_all_converged_is_exit_0() -> None:
    js = _study([_case("nominal")], [_case("a"), _case("b")],
                [_claim("position", "reproduced"), _claim("thrust_max", "reproduced")])
    assert study.exit_status(js) == (0, [])


def test_a_failing_heldout_case_is_exit_1_and_named() -> None:
    js = _study([_case("nominal")],
                [_case("a"), _case("plant Debye 10 m", length="NOT reproduced")])
    code, fails = study.exit_status(js)
    assert code == 1 and len(fails) == 1
    f = fails[0]
    assert "held-out" in f and "plant Debye 10 m" in f and "length" in f
    assert "length-value" in f and "length-criterion" in f


@pytest.mark.parametrize("verdict", ["not evaluated", "not physically possible"])
def test_a_claim_not_reproduced_in_any_way_fails(verdict: str) -> None:
    """Only "reproduced" passes a convergence claim: not evaluated is not a pass."""
    code, fails = study.exit_status(_study([_case("nominal")], [_case("x", position=verdict)]))
    assert code == 1 and "position" in fails[0] and verdict in fails[0]


def test_stopped_run_and_missing_claims_fail() -> None:
    stopped = _case("guarded") | {"exit": "guard", "reason": "thrust beyond the guard"}
    no_claims = {"name": "no history", "exit": "ok", "overrides": {}}
    code, fails = study.exit_status(_study([], [stopped, no_claims]))
    assert code == 1
    assert any("guarded" in f and "thrust beyond the guard" in f for f in fails)
    # each of the three claims is reported missing
    assert sum("no history" in f and "not evaluated" in f for f in fails) == 3


def test_a_claim_the_nominal_case_misses_is_not_required() -> None:
    """The nominal case's own miss (here attitude) is the design's, reported in the claims: a
    case holds when it keeps the claims the nominal reproduces, and fails when it loses one."""
    nominal = _case("nominal (Debye 20 m)", attitude="NOT reproduced")
    same = _case("Cr 1.8", attitude="NOT reproduced")
    worse = _case("plant Debye 10 m", attitude="NOT reproduced", length="NOT reproduced")
    assert study.nominal_keys({"sweep": [nominal]}) == ("position", "length")
    code, fails = study.exit_status(_study([nominal], [same]))
    assert (code, fails) == (0, [])
    code, fails = study.exit_status(_study([nominal], [same, worse]))
    assert code == 1 and len(fails) == 1 and "plant Debye 10 m" in fails[0] and "length" in fails[0]
    # a nominal case that stopped early requires all three claims of the others
    stopped = nominal | {"exit": "guard", "reason": "g"}
    assert study.nominal_keys({"sweep": [stopped]}) == study.CONVERGENCE_KEYS


def test_sil_claims_use_the_physical_verdict() -> None:
    ok = [_claim("position", "reproduced"), _claim("thrust_max", "reproduced")]
    assert study.exit_status(_study([_case("nominal")], [], ok))[0] == 0
    for v in ("not evaluated", "not physically possible", "NOT reproduced"):
        code, fails = study.exit_status(_study([_case("nominal")], [],
                                               [_claim("thrust_max", v, "10 mN", "2.26 mN")]))
        assert code == 1 and "SIL" in fails[0] and "10 mN" in fails[0] and v in fails[0]
    # a study that ran the SIL part but has no claims for the default design fails
    assert study.exit_status(_study([_case("nominal")], []), need_sil=True)[0] == 1
    assert study.exit_status(_study([_case("nominal")], [], []), need_sil=False)[0] == 1


def test_converged_flag_is_not_trusted() -> None:
    """A row that says converged but whose claims fail still fails."""
    row = _case("liar", attitude="NOT reproduced") | {"converged": True}
    assert study.exit_status(_study([row], []))[0] == 1


def test_tuning_set_and_sil_claims_count() -> None:
    assert study.exit_status(_study([_case("t", position="NOT reproduced")], [_case("h")]))[0] == 1
    code, fails = study.exit_status(_study([_case("t")], [_case("h")],
                                           [_claim("length", "NOT reproduced", "0.2 m", "0.1 m")]))
    assert code == 1 and "SIL" in fails[0] and "0.2 m" in fails[0]


def test_no_cases_fail() -> None:
    assert study.exit_status({"sweep": [], "heldout": [], "sil": {}})[0] == 1


def test_cmd_study_exit_and_failure_block(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """cmd_study returns exit_status's code for the study.json run_study wrote, and prints
    the failure block (every failure, and what the exit status means)."""
    js = _study([_case("nominal")], [_case("thrust -10 %", position="NOT reproduced"),
                                     _case("Cr 1.8")])

    def fake_run_study(out: Path, **_kw: Any) -> Path:
        out.mkdir(parents=True, exist_ok=True)
        (out / "study.json").write_text(json.dumps(js))
        (out / "study.md").write_text("# synthetic\n")
        return out / "study.md"

    monkeypatch.setattr(study, "run_study", fake_run_study)
    a = argparse.Namespace(out=str(tmp_path / "s"), runs_dir=str(tmp_path), window_days=2.0,
                           jobs=1, quiet=True, skip_sil=True)
    assert study.cmd_study(a) == 1
    out = capsys.readouterr().out
    assert "FAILURES (1):" in out and "thrust -10 %" in out and "position" in out
    assert "exit status 0:" in out
    js["heldout"][0] = _case("thrust -10 %")
    assert study.cmd_study(a) == 0
    assert "ALL PASSED" in capsys.readouterr().out


def test_heldout_is_disjoint_from_tuning_and_valid(paper_dict: dict[str, Any]) -> None:
    """The held-out set shares no case with the tuning set, every case changes the scenario,
    and each one loads (the overrides are valid keys and values)."""
    from ctfsil.scenario import validate_scenario

    doc = json.loads((Path(study.DEFAULT)).read_text())
    tuned = [json.dumps(design.apply_overrides(doc, ov), sort_keys=True)
             for ov in design.SWEEP.values()]
    assert not set(design.HELDOUT) & set(design.SWEEP)
    for name, ov in design.HELDOUT.items():
        d = design.apply_overrides(doc, ov)
        assert json.dumps(d, sort_keys=True) not in tuned, f"{name} is a tuning case"
        validate_scenario(d, name)
        assert design.describe_overrides(ov) != "(none)"
