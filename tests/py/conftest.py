"""Shared fixtures of the pytest suite.

Environment: CTF_BUILD names the build folder (default "build", relative to the repository
root unless absolute); the programs are CTF_BUILD/bin/*. Run as

    CTF_BUILD=BUILD .venv/bin/python -m pytest -q tests/py

(ctfsil is installed in the venv by `make deps`; the generated LCM types are found in
BUILD/gen/py by ctfsil.lcmtypes.)

A missing program makes the tests that need it FAIL (not skip) with the command that builds it.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import time
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import pytest
from procs import alive, procs_mentioning

REPO_ROOT = Path(__file__).resolve().parents[2]


def pytest_configure(config: pytest.Config) -> None:
    """The generated LCM package `ctf` importable by the test modules (`import ctf`): it is a
    build product in BUILD/gen/py, which ctfsil.lcmtypes puts on the path. Without a build,
    the tests that need it fail at import with the command that makes it."""
    from ctfsil import lcmtypes

    try:
        lcmtypes.load()
    except ImportError as e:
        config.issue_config_time_warning(pytest.PytestWarning(str(e)), stacklevel=2)


def _build_dir() -> Path:
    b = Path(os.environ.get("CTF_BUILD", "build"))
    return b if b.is_absolute() else REPO_ROOT / b


@dataclass(frozen=True)
class Program:
    """A program of the build; `run` fails the calling test if it has not been built."""

    path: Path

    def require(self) -> Path:
        if not (self.path.is_file() and os.access(self.path, os.X_OK)):
            build = os.environ.get("CTF_BUILD", "build")
            pytest.fail(f"program {self.path} is missing: build it with "
                        f"`make BUILD={build} all` (CTF_BUILD={build})", pytrace=False)
        return self.path

    def run(self, args: Sequence[str], stdin: str | None = None,
            timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        exe = self.require()
        return subprocess.run([str(exe), *map(str, args)], input=stdin, capture_output=True,
                              text=True, timeout=timeout, cwd=REPO_ROOT)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def build_dir() -> Path:
    return _build_dir()


@pytest.fixture(scope="session")
def bin_dir(build_dir: Path) -> Path:
    return build_dir / "bin"


@pytest.fixture(scope="session")
def ctf_sim(bin_dir: Path) -> Program:
    return Program(bin_dir / "ctf-sim")


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return REPO_ROOT / "harness" / "scenarios"


@pytest.fixture(scope="session")
def paper_scenario(scenarios_dir: Path) -> Path:
    return scenarios_dir / "paper.json"


@pytest.fixture(scope="session")
def paper_dict(paper_scenario: Path) -> dict[str, Any]:
    """The decoded paper.json (tests must copy before changing: use `scenario_dict`)."""
    with open(paper_scenario, encoding="utf-8") as f:
        return json.load(f)


@pytest.fixture
def scenario_dict(paper_dict: dict[str, Any]) -> dict[str, Any]:
    """A fresh deep copy of paper.json to modify."""
    return copy.deepcopy(paper_dict)


ScenarioWriter = Callable[..., Path]


@pytest.fixture
def write_scenario(tmp_path: Path) -> ScenarioWriter:
    """write_scenario(content, name="scenario.json") -> Path.

    content: a dict (written as JSON, allow_nan so NaN/Infinity literals can be produced),
    or a str / bytes written verbatim.
    """
    counter = [0]

    def write(content: dict[str, Any] | str | bytes, name: str | None = None) -> Path:
        counter[0] += 1
        path = tmp_path / (name or f"scenario_{counter[0]}.json")
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        else:
            path.write_text(json.dumps(content, indent=1, allow_nan=True), encoding="utf-8")
        return path

    return write


# --- processes a test started must not outlive it ---------------------------------------------

# the programs of a SIL run, as they appear on a command line
NODE_NAMES = ("ctf-sim", "ctf-fsw", "ctf-pil", "qemu-system-arm", "lcm-logger", "ctfsil.netns",
              "ctfsil.udplogger", "netns_doubles")


@pytest.fixture
def no_leftovers(tmp_path):
    """Yields a list to which a test appends its RunOutcome/RunResult objects; afterwards
    asserts that no process started by the test (run folder = tmp_path on its command
    line, or a PID the supervisor reported) is alive, and kills any it finds."""
    outcomes: list = []
    yield outcomes
    pids = set()
    for o in outcomes:
        procs = getattr(o, "procs", None)
        if procs:
            pids.update(p.pid for p in list(procs.values()) + [o.logger] if p and p.pid)
        pids.update(v for v in (getattr(o, "pids", None) or {}).values() if v)
    deadline = time.monotonic() + 5.0
    left: list = []
    while time.monotonic() < deadline:
        left = [p for p in procs_mentioning(str(tmp_path))
                if any(n in p[1] for n in NODE_NAMES)]
        left += [(pid, "(reported pid)") for pid in pids if alive(pid)
                 and pid not in [q[0] for q in left]]
        if not left:
            break
        time.sleep(0.1)
    for pid, _ in left:  # clean up whatever a failing test left, then fail it
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"processes left behind: {left}"
