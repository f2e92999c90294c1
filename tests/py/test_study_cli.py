"""Exit statuses of `make run` and of the SIL commands (ctfsil.study.cmd_study, ctfsil.sil_cli),
through the command line's own dispatch (`python -m ctfsil`, in process), with the long runs
replaced by stand-ins that produce known outcomes: no SIL or batch run is made here, except
a 20-step reference closed loop for `compare`.

- `study` (what `make run` calls): 0 when every sweep case converged and no claim of the
  default scenario's SIL run is NOT reproduced; else 1. The cases are a table
  (STUDY_CASES): a study.json written by a stand-in run_study and the expected status.
- `run`: 0 for a normal end, else the plant's exit status (2 bad input, 3 lost commands,
  4 divergence guard), else 1; a bad scenario is 2 before anything starts; a missing network
  namespace 2, Ctrl-C 130.
- `run-default`: 0 for a normal end or a guard stop (the paper-literal run stops at its guard
  by design, its report says why), else as `run`.
- `compare`: a run against a reference closed loop: 0 within --tol, 1 beyond it, 2 without a
  scenario; the largest relative difference is the hand-made perturbation over its scale.
"""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from ctfsil import __main__ as cli
from ctfsil import report, sil, study
from ctfsil.netns import NetnsError

REPO = Path(__file__).resolve().parents[2]
TUNED = REPO / "harness" / "scenarios" / "paper-tuned.json"
TUNED_KEY = "paper-tuned.json (Debye 20 m)"
PAPER_KEY = "paper.json (printed weights)"


# --- study (make run) --------------------------------------------------------------------------


def _claims(*verdicts: str) -> list[dict[str, Any]]:
    """Claims with the given physical verdicts (what the exit status reads, docs/claims.md
    §1); the strict verdict is set to "NOT reproduced" whatever the physical one, so that a
    status reading the strict verdict instead would be caught."""
    return [{"key": f"c{i}", "claim": f"claim {i}", "paper": "", "ours": "", "reason": "",
             "verdict": "NOT reproduced", "physical_verdict": v}
            for i, v in enumerate(verdicts)]


ALL_REPRODUCED = ("reproduced",) * 7


def study_doc(*, sweep: tuple[bool | None, ...] = (True,) * 7,
              tuned: tuple[str, ...] | None = ALL_REPRODUCED,
              paper: tuple[str, ...] | None = ("NOT reproduced",) * 7,
              mismatch: tuple[bool | None, ...] = (True, True),
              **sections: tuple[bool | None, ...]) -> dict[str, Any]:
    """A study.json as run_study writes it, with the outcomes given: each sweep (and
    mismatch, and any further section of case rows named in `sections`) case converged
    (True/False) or without a history (None: no "converged" key); the verdicts of the SIL
    runs' claims (None: the SIL runs were skipped)."""
    def rows(conv: tuple[bool | None, ...], what: str) -> list[dict[str, Any]]:
        out = []
        for i, c in enumerate(conv):
            r: dict[str, Any] = {"name": f"{what} {i}", "exit": "ok", "metrics": {}}
            if c is not None:  # the three convergence claims, all reproduced or one not
                r["claims"] = _claims(*(("reproduced",) * 3 if c else
                                        ("NOT reproduced", "reproduced", "reproduced")))
                for cl, k in zip(r["claims"], study.CONVERGENCE_KEYS, strict=True):
                    cl["key"] = k
            out.append(r)
        return out

    sil_part: dict[str, Any] = {}
    if tuned is not None:
        sil_part[TUNED_KEY] = {"status": "ok", "claims": _claims(*tuned), "rc": 0}
    if paper is not None:
        sil_part[PAPER_KEY] = {"status": "guard", "claims": _claims(*paper), "rc": 0}
    return {"sil": sil_part, "sweep": rows(sweep, "sweep"), "heldout": rows(mismatch, "mm"),
            "compare": [], **{k: rows(v, k) for k, v in sections.items()}}


# (name, study.json, expected exit status of `python -m ctfsil study`)
STUDY_CASES: list[tuple[str, dict[str, Any], int]] = [
    ("all converge, every default claim reproduced", study_doc(), 0),
    ("the paper-literal run's claims do not count", study_doc(paper=("NOT reproduced",) * 7),
     0),
    ("SIL skipped: the sweep alone", study_doc(tuned=None, paper=None), 0),
    ("one sweep case does not converge", study_doc(sweep=(True,) * 6 + (False,)), 1),
    ("a sweep case without a history (no converged key)",
     study_doc(sweep=(True, None) + (True,) * 5), 1),
    ("one default claim NOT reproduced",
     study_doc(tuned=("reproduced",) * 6 + ("NOT reproduced",)), 1),
    ("one default claim not evaluated", study_doc(tuned=("reproduced",) * 6 + ("not evaluated",)),
     1),
    ("one default claim not physically possible",
     study_doc(tuned=("reproduced",) * 6 + ("not physically possible",)), 1),
    ("SIL run but no claims", study_doc(tuned=()), 1),
    ("SIL skipped and one sweep case does not converge",
     study_doc(tuned=None, paper=None, sweep=(False,) + (True,) * 6), 1),
]


@pytest.fixture
def fake_study(monkeypatch: pytest.MonkeyPatch) -> Callable[[dict[str, Any]], list[dict]]:
    """Replaces run_study by a stand-in that writes the given study.json (and a study.md);
    returns the setter and the list of the calls' keyword arguments."""
    calls: list[dict[str, Any]] = []
    doc: dict[str, Any] = {}

    def run_study(out: Path, **kw: Any) -> Path:
        calls.append({"out": out, **kw})
        out.mkdir(parents=True, exist_ok=True)
        (out / "study.json").write_text(json.dumps(doc))
        p = out / "study.md"
        p.write_text("# stand-in study\n")
        return p

    monkeypatch.setattr(study, "run_study", run_study)

    def set_doc(d: dict[str, Any]) -> list[dict[str, Any]]:
        doc.clear()
        doc.update(copy.deepcopy(d))
        return calls

    return set_doc


@pytest.mark.parametrize("name, doc, rc", STUDY_CASES, ids=[c[0] for c in STUDY_CASES])
def test_study_exit_status(tmp_path, fake_study, capsys, name, doc, rc):
    calls = fake_study(doc)
    args = ["study", "--out", str(tmp_path / "s"), "--window-days", "0.5", "--jobs", "3",
            "--quiet"] + (["--skip-sil"] if doc["sil"] == {} else [])
    assert cli.main(args) == rc, name
    assert len(calls) == 1
    c = calls[0]
    assert c["out"] == tmp_path / "s" and c["window_days"] == 0.5 and c["jobs"] == 3
    assert c["quiet"] is True and c["skip_sil"] is (doc["sil"] == {})
    out = capsys.readouterr().out
    assert "# stand-in study" in out and f"study: {tmp_path / 's' / 'study.md'}" in out


def test_study_default_folder_is_under_runs_dir(tmp_path, fake_study):
    calls = fake_study(study_doc())
    assert cli.main(["study", "--runs-dir", str(tmp_path), "--quiet"]) == 0
    out = calls[0]["out"]
    assert out.parent == tmp_path and out.name.startswith("study-20")


# --- run, run-default -------------------------------------------------------------------------


def _result(out: Path, status: str, sim_rc: int | None) -> sil.RunResult:
    return sil.RunResult(out_dir=str(out), scenario=str(TUNED), table="", log="", npz=None,
                         mode="lockstep", speed=None, steps_requested=None, sim_rc=sim_rc,
                         fsw_rc=0, status=status, message=f"stand-in {status}", wall_s=0.1,
                         isolated=True, lcm_url="", links=[])


@pytest.fixture
def fake_sil(monkeypatch: pytest.MonkeyPatch):
    """sil.run replaced by a stand-in returning the outcome set by the test; the report
    replaced by one that writes report.md. Returns (set_outcome, calls)."""
    calls: list[dict[str, Any]] = []
    outcome: dict[str, Any] = {"status": "ok", "sim_rc": 0, "raise": None}

    def run(scenario: Any, out: Any, **kw: Any) -> sil.RunResult:
        calls.append({"scenario": str(scenario), "out": Path(out), **kw})
        if outcome["raise"] is not None:
            raise outcome["raise"]
        Path(out).mkdir(parents=True, exist_ok=True)
        return _result(Path(out), outcome["status"], outcome["sim_rc"])

    def make_report(run_dir: Any, **kw: Any) -> Path:
        p = Path(run_dir) / "report.md"
        p.write_text("stand-in report\n")
        return p

    monkeypatch.setattr(sil, "run", run)
    monkeypatch.setattr(report, "make_report", make_report)

    def set_outcome(status: str, sim_rc: int | None, exc: BaseException | None = None):
        outcome.update({"status": status, "sim_rc": sim_rc, "raise": exc})
        return calls

    return set_outcome


# (status of the SIL run, the plant's exit status, `run`'s exit, `run-default`'s exit)
RUN_CASES = [
    ("ok", 0, 0, 0),
    ("guard", 4, 4, 0),  # run-default: a guard stop is a result with its report
    ("lost", 3, 3, 3),
    ("bad-input", 2, 2, 2),
    ("timeout", None, 1, 1),  # the plant was ended: no exit status of its own
    ("error", 0, 1, 1),  # a failed run whose plant exited 0 is still a failure
    ("internal", 5, 5, 5),
]


@pytest.mark.parametrize("status, sim_rc, rc_run, rc_default", RUN_CASES,
                         ids=[c[0] for c in RUN_CASES])
def test_run_and_run_default_exit_status(tmp_path, fake_sil, capsys, status, sim_rc, rc_run,
                                         rc_default):
    calls = fake_sil(status, sim_rc)
    assert cli.main(["run", "--scenario", str(TUNED), "--out", str(tmp_path / "r"),
                     "--quiet"]) == rc_run
    assert f"SIL run {tmp_path / 'r'}: {status}" in capsys.readouterr().out
    assert cli.main(["run-default", "--scenario", str(TUNED), "--out", str(tmp_path / "d"),
                     "--no-reference", "--quiet"]) == rc_default
    out = capsys.readouterr().out
    assert str(tmp_path / "d" / "report.md") in out  # the report is made whatever the end
    assert (tmp_path / "d" / "scenario.json").read_bytes() == TUNED.read_bytes()
    assert [c["out"] for c in calls] == [tmp_path / "r", tmp_path / "d"]
    assert calls[1]["speed"] is None  # run-default is lockstep


def test_run_with_a_bad_scenario_is_2_before_anything_starts(tmp_path, fake_sil, capsys):
    calls = fake_sil("ok", 0)
    bad = tmp_path / "bad.json"
    doc = json.loads(TUNED.read_text())
    doc["debye_m"] = -1
    bad.write_text(json.dumps(doc))
    for cmd in ("run", "run-default"):
        assert cli.main([cmd, "--scenario", str(bad), "--out", str(tmp_path / cmd)]) == 2
        assert "debye_m" in capsys.readouterr().err
    assert calls == []


@pytest.mark.parametrize("exc, rc", [(NetnsError("no namespace (stand-in)"), 2),
                                     (FileNotFoundError("ctf-sim (stand-in)"), 2),
                                     (KeyboardInterrupt(), 130)])
def test_run_harness_errors(tmp_path, fake_sil, capsys, exc, rc):
    fake_sil("ok", 0, exc)
    assert cli.main(["run", "--scenario", str(TUNED), "--out", str(tmp_path / "r")]) == rc
    err = capsys.readouterr().err
    assert err.startswith("ctfsil run: ") and len(err.strip().splitlines()) == 1


# --- compare: a run against a reference closed loop -------------------------------------------


@pytest.fixture(scope="module")
def ref_npz(tmp_path_factory) -> Path:
    from ctfsil.closedloop import run_closed_loop  # noqa: PLC0415

    p = tmp_path_factory.mktemp("ref") / "reference.npz"
    run_closed_loop(TUNED, steps=20).save(p)
    return p


def test_compare_exit_status_against_a_hand_made_difference(tmp_path, ref_npz, capsys):
    # the reference against itself: identical, exit 0
    assert cli.main(["compare", str(ref_npz), str(ref_npz), "--scenario", str(TUNED)]) == 0
    assert "max relative difference 0 " in capsys.readouterr().out
    # a copy with y at step 10 moved by 1e-3 of y's scale (its largest |y - y_r| over the
    # run, y_r = 0): the largest relative difference is 1e-3
    with np.load(ref_npz) as z:
        arrays = {k: z[k].copy() for k in z.files}
    y = arrays["state.x"][:, 1]
    scale = float(np.max(np.abs(y)))
    arrays["state.x"][10, 1] = y[10] + (1e-3 * scale if y[10] < 0 else -1e-3 * scale)
    assert float(np.max(np.abs(arrays["state.x"][:, 1]))) == scale  # the scale is unchanged
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    np.savez_compressed(run_dir / "run.npz", **arrays)
    assert cli.main(["compare", str(run_dir), str(ref_npz), "--scenario", str(TUNED)]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("  y "))
    assert float(line.split("rel")[1].split()[0]) == pytest.approx(1e-3, rel=1e-2)
    assert "at step 10" in line and "NOT met" in out
    assert cli.main(["compare", str(run_dir), str(ref_npz), "--scenario", str(TUNED),
                     "--tol", "2e-3"]) == 0
    # without --scenario and without run.json beside the run: a usage error
    assert cli.main(["compare", str(run_dir), str(ref_npz)]) == 2
    assert "--scenario is needed" in capsys.readouterr().err
    # with run.json naming the scenario, the same as with --scenario
    (run_dir / "run.json").write_text(json.dumps({"scenario": str(TUNED)}))
    assert cli.main(["compare", str(run_dir), str(ref_npz)]) == 1
    shutil.rmtree(run_dir)
