"""`make mutate`: apply each mutant of tests/mutate/mutants.toml to a private copy of the tree,
run its tests, and report which tests kill it (docs/testing.md).

The working tree is never written: the tracked and untracked (not ignored) files and the
build folder are copied into a temporary folder once (mtimes kept, so make rebuilds only what
a mutant touches), each mutant is applied there, its suite is built and run, and the file is
restored before the next one. The copy is removed at the end, also on Ctrl-C or an error.

A mutant is {id, file, find, replace, suite or build/test, reason_if_survives}. `find` must
occur exactly once in `file`: a mutant whose text is gone (the file changed) is reported as
"stale", one whose text occurs more than once as "ambiguous"; neither is run. Outcomes:
killed (the test command failed), timeout (counted as killed: the tests did not finish),
survived, build-error (the mutant does not compile; not counted). Every suite is first run on
the unmutated copy: a suite that fails there would "kill" every mutant, so the run stops.

Exit status: 0 when every mutant that ran was killed or survived with a written reason and
none is stale, ambiguous or a build error; 1 otherwise; 2 for a bad mutant list; 3 when a
suite fails on the unmutated tree. Reports: build/mutate/report.md and report.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
LIST = REPO / "tests" / "mutate" / "mutants.toml"
BUILD = "build"  # the build folder's name inside the copy (the suites' targets use it)
# build outputs the copy needs (runs and reports are not copied)
BUILD_PARTS = ("obj", "san", "lib", "gen", "tests", "bin", ".stamp-apt")
TAIL = 30  # lines of output kept for a survivor or a build error


@dataclass
class Suite:
    name: str
    test: str
    build: list[str] = field(default_factory=list)
    timeout: float = 120.0


@dataclass
class Mutant:
    id: str
    file: str
    find: str
    replace: str
    suite: Suite
    what: str = ""
    reason_if_survives: str = ""


@dataclass
class Result:
    id: str
    file: str
    what: str
    suite: str
    outcome: str  # killed | timeout | survived | build-error | stale | ambiguous
    seconds: float = 0.0
    reason_if_survives: str = ""
    output_tail: str = ""


def _fail(msg: str) -> None:
    print(f"mutate: {msg}", file=sys.stderr)
    raise SystemExit(2)


def load(path: Path) -> tuple[dict[str, Suite], list[Mutant]]:
    doc = tomllib.loads(path.read_text())
    suites: dict[str, Suite] = {}
    for name, s in doc.get("suite", {}).items():
        if "test" not in s:
            _fail(f"{path}: suite {name} has no test command")
        suites[name] = Suite(name, s["test"], list(s.get("build", [])),
                             float(s.get("timeout", 120.0)))
    mutants: list[Mutant] = []
    seen: set[str] = set()
    for i, m in enumerate(doc.get("mutant", [])):
        for k in ("id", "file", "find", "replace"):
            if k not in m:
                _fail(f"{path}: mutant #{i + 1} ({m.get('id', '?')}) has no {k}")
        if m["id"] in seen:
            _fail(f"{path}: mutant id {m['id']} twice")
        seen.add(m["id"])
        if m["find"] == m["replace"]:
            _fail(f"{path}: mutant {m['id']}: replace equals find")
        if "suite" in m:
            if m["suite"] not in suites:
                _fail(f"{path}: mutant {m['id']}: unknown suite {m['suite']}")
            suite = suites[m["suite"]]
        elif "test" in m:
            suite = Suite(f"own:{m['id']}", m["test"], list(m.get("build", [])),
                          float(m.get("timeout", 120.0)))
        else:
            _fail(f"{path}: mutant {m['id']} has neither suite nor test")
        mutants.append(Mutant(m["id"], m["file"], m["find"], m["replace"], suite,
                              m.get("what", ""), m.get("reason_if_survives", "").strip()))
    if not mutants:
        _fail(f"{path}: no mutants")
    return suites, mutants


def copy_tree(dst: Path, build_src: Path) -> None:
    """The working tree's files (tracked and untracked, not ignored) and the build outputs of
    build_src (as dst/build), with their mtimes."""
    r = subprocess.run(["git", "ls-files", "-z", "-co", "--exclude-standard"], cwd=REPO,
                       capture_output=True, check=True)
    for rel in filter(None, r.stdout.decode().split("\0")):
        src = REPO / rel
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the working tree
        out = dst / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            out.symlink_to(os.readlink(src))
        elif src.is_file():
            shutil.copy2(src, out)
    (dst / BUILD).mkdir(exist_ok=True)
    for part in BUILD_PARTS:
        src = build_src / part
        if src.is_dir():
            shutil.copytree(src, dst / BUILD / part, symlinks=True)
        elif src.is_file():
            shutil.copy2(src, dst / BUILD / part)
    venv = REPO / ".venv"
    if venv.exists():
        (dst / ".venv").unlink(missing_ok=True)
        (dst / ".venv").symlink_to(venv.resolve())


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update({"PYTHONPATH": f"harness:{BUILD}/gen/py", "CTF_BUILD": BUILD,
                "PYTHONDONTWRITEBYTECODE": "1", "ASAN_OPTIONS": "detect_leaks=1",
                "UBSAN_OPTIONS": "print_stacktrace=1"})
    env.pop("MAKEFLAGS", None)  # the runner's own make must not join the caller's jobserver
    env.pop("MFLAGS", None)
    return env


def _run(cmd: str, cwd: Path, timeout: float) -> tuple[str, float, str]:
    """('ok' | 'fail' | 'timeout', seconds, output) of a shell command in its own process
    group (killed as a group on a timeout or an interrupt)."""
    t0 = time.monotonic()
    p = subprocess.Popen(["bash", "-c", cmd], cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
        status = "ok" if p.returncode == 0 else "fail"
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, _ = p.communicate()
        status = "timeout"
    except BaseException:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        raise
    return status, time.monotonic() - t0, out or ""


def _build_cmd(suite: Suite) -> str | None:
    if not suite.build:
        return None
    return f"make -s --no-print-directory BUILD={BUILD} " + " ".join(suite.build)


def _tail(s: str) -> str:
    return "\n".join(s.splitlines()[-TAIL:])


def baseline(suites: list[Suite], tree: Path) -> None:
    for s in suites:
        b = _build_cmd(s)
        if b:
            st, _, out = _run(b, tree, 1800.0)
            if st != "ok":
                print(f"mutate: suite {s.name} does not build on the unmutated tree:\n"
                      f"{_tail(out)}", file=sys.stderr)
                raise SystemExit(3)
        st, sec, out = _run(s.test, tree, s.timeout)
        if st != "ok":
            print(f"mutate: suite {s.name} fails on the unmutated tree ({st}); no mutant "
                  f"can be judged by it:\n{_tail(out)}", file=sys.stderr)
            raise SystemExit(3)
        print(f"  baseline {s.name}: passes ({sec:.1f} s)", flush=True)


def run_mutant(m: Mutant, tree: Path) -> Result:
    res = Result(m.id, m.file, m.what, m.suite.name, "stale",
                 reason_if_survives=m.reason_if_survives)
    path = tree / m.file
    if not path.is_file():
        res.output_tail = f"{m.file} does not exist"
        return res
    orig = path.read_text()
    n = orig.count(m.find)
    if n != 1:
        res.outcome = "stale" if n == 0 else "ambiguous"
        res.output_tail = f"find text occurs {n} times in {m.file}"
        return res
    t0 = time.monotonic()
    try:
        path.write_text(orig.replace(m.find, m.replace, 1))
        b = _build_cmd(m.suite)
        if b:
            st, _, out = _run(b, tree, 1800.0)
            if st != "ok":
                res.outcome, res.output_tail = "build-error", _tail(out)
                return res
        st, _, out = _run(m.suite.test, tree, m.suite.timeout)
        res.outcome = {"ok": "survived", "fail": "killed", "timeout": "timeout"}[st]
        res.output_tail = _tail(out)
    finally:
        path.write_text(orig)  # a new mtime: make rebuilds the restored file when needed
        res.seconds = time.monotonic() - t0
    return res


def _score(results: list[Result]) -> dict[str, Any]:
    ran = [r for r in results if r.outcome in ("killed", "timeout", "survived")]
    killed = [r for r in ran if r.outcome in ("killed", "timeout")]
    surv = [r for r in ran if r.outcome == "survived"]
    return {"mutants": len(results), "ran": len(ran), "killed": len(killed),
            "survived": len(surv),
            "survived_with_reason": sum(1 for r in surv if r.reason_if_survives),
            "survived_without_reason": sum(1 for r in surv if not r.reason_if_survives),
            "stale": sum(1 for r in results if r.outcome == "stale"),
            "ambiguous": sum(1 for r in results if r.outcome == "ambiguous"),
            "build_error": sum(1 for r in results if r.outcome == "build-error"),
            "score": len(killed) / len(ran) if ran else float("nan")}


def _area(f: str) -> str:
    return "fsw/core" if f.startswith("fsw/") else "sim" if f.startswith("sim/") else "harness"


def write_report(results: list[Result], out_dir: Path, elapsed: float) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    score = _score(results)
    areas = {}
    for a in sorted({_area(r.file) for r in results}):
        areas[a] = _score([r for r in results if _area(r.file) == a])
    doc = {"score": score, "areas": areas, "elapsed_s": elapsed,
           "results": [asdict(r) for r in results]}
    (out_dir / "report.json").write_text(json.dumps(doc, indent=1) + "\n")
    L = ["# Mutation report (`make mutate`, tests/mutate/mutants.toml)", "",
         f"Score: **{score['killed']} of {score['ran']} killed ({100 * score['score']:.1f} %)**"
         f"; survived {score['survived']} ({score['survived_with_reason']} with a written "
         f"reason, {score['survived_without_reason']} without); stale {score['stale']}, "
         f"ambiguous {score['ambiguous']}, build errors {score['build_error']}; "
         f"{elapsed:.0f} s.", "", "| area | ran | killed | survived | score |",
         "|---|---:|---:|---:|---:|"]
    for a, s in areas.items():
        L.append(f"| {a} | {s['ran']} | {s['killed']} | {s['survived']} | "
                 f"{100 * s['score']:.1f} % |" if s["ran"] else f"| {a} | 0 | 0 | 0 | - |")
    L += ["", "| id | file | mutation | suite | outcome | last line of the tests' output | s |",
          "|---|---|---|---|---|---|---:|"]
    for r in results:
        last = r.output_tail.strip().splitlines()[-1] if r.output_tail.strip() else ""
        last = last.replace("|", "\\|")[:100]
        what = r.what.replace("|", "\\|")
        L.append(f"| {r.id} | {r.file} | {what} | {r.suite} | {r.outcome} | {last} | "
                 f"{r.seconds:.1f} |")
    surv = [r for r in results if r.outcome == "survived"]
    if surv:
        L += ["", "## Survivors", ""]
        for r in surv:
            L.append(f"- **{r.id}** ({r.file}: {r.what}): "
                     + (r.reason_if_survives or "NO REASON GIVEN: add a test that kills it "
                        "or a reason_if_survives"))
    bad = [r for r in results if r.outcome in ("stale", "ambiguous", "build-error")]
    if bad:
        L += ["", "## Not run", ""]
        for r in bad:
            first = r.output_tail.splitlines()[-1] if r.output_tail else ""
            L.append(f"- **{r.id}** ({r.file}): {r.outcome.upper()} mutant - {first}")
    (out_dir / "report.md").write_text("\n".join(L) + "\n")
    return doc


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM as Ctrl-C: the copy is removed in main's finally


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", type=Path, default=LIST, help="the mutant list (TOML)")
    ap.add_argument("--only", default="", help="comma-separated mutant ids (default: all)")
    ap.add_argument("--out", type=Path, default=REPO / BUILD / "mutate",
                    help="report folder (default build/mutate)")
    ap.add_argument("--build", type=Path, default=REPO / BUILD,
                    help="the build folder to start from (default build); copied as build/")
    ap.add_argument("--check", action="store_true",
                    help="only check the list: every find text occurs once; run nothing")
    a = ap.parse_args(argv)
    _, mutants = load(a.list)
    if a.only:
        want = set(a.only.split(","))
        unknown = want - {m.id for m in mutants}
        if unknown:
            _fail(f"unknown mutant ids: {', '.join(sorted(unknown))}")
        mutants = [m for m in mutants if m.id in want]
    if a.check:
        bad = 0
        for m in mutants:
            p = REPO / m.file
            n = p.read_text().count(m.find) if p.is_file() else 0
            if n != 1:
                bad += 1
                print(f"{'STALE' if n == 0 else 'AMBIGUOUS'} mutant {m.id}: find text occurs "
                      f"{n} times in {m.file}")
        print(f"mutate --check: {len(mutants) - bad} of {len(mutants)} mutants apply")
        return 1 if bad else 0

    t0 = time.monotonic()
    results: list[Result] = []
    tmp = Path(tempfile.mkdtemp(prefix="ctf-mutate-"))
    # SIGINT and SIGTERM end the run the same way (also where SIGINT was ignored at start,
    # as for a background job): the test's process group is killed, the copy removed
    old = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"mutate: copying the tree into {tmp}", flush=True)
        copy_tree(tmp, a.build if a.build.is_absolute() else REPO / a.build)
        suites = {m.suite.name: m.suite for m in mutants}
        baseline(list(suites.values()), tmp)
        for i, m in enumerate(mutants, 1):
            r = run_mutant(m, tmp)
            results.append(r)
            note = " (has a written reason)" if r.outcome == "survived" and \
                r.reason_if_survives else ""
            if r.outcome in ("stale", "ambiguous"):
                note = f": STALE MUTANT, {r.output_tail} (update tests/mutate/mutants.toml)" \
                    if r.outcome == "stale" else f": {r.output_tail}"
            print(f"  [{i:2d}/{len(mutants)}] {m.id:<28} {r.outcome:<11} {r.seconds:5.1f} s"
                  f"{note}", flush=True)
    except KeyboardInterrupt:
        print("mutate: interrupted; the working tree was never modified", file=sys.stderr)
        return 130
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        shutil.rmtree(tmp, ignore_errors=True)
    doc = write_report(results, a.out, time.monotonic() - t0)
    s = doc["score"]
    print((a.out / "report.md").read_text())
    print(f"mutate: report in {a.out / 'report.md'} and {a.out / 'report.json'}")
    ok = (s["survived_without_reason"] == 0 and s["stale"] == 0 and s["ambiguous"] == 0
          and s["build_error"] == 0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
