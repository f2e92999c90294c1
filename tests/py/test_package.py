"""The harness is an installed package: `make deps` installs ctfsil into the venv (editable,
pyproject.toml), so its console script and `python -m ctfsil` work with no PYTHONPATH, from
any folder, and find the generated LCM types of the build by themselves (ctfsil.lcmtypes)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def _clean_env(build_dir: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["CTF_BUILD"] = str(build_dir.resolve())
    return env


def test_console_script_runs_without_pythonpath(tmp_path: Path, build_dir: Path) -> None:
    exe = Path(sys.executable).parent / "ctfsil"
    assert exe.is_file(), f"{exe}: no console script; `make deps` installs the package (pip -e .)"
    r = subprocess.run([str(exe), "--help"], cwd=tmp_path, env=_clean_env(build_dir),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for cmd in ("run", "report", "study", "campaign"):
        assert f"    {cmd} " in r.stdout, f"sub-command {cmd} missing:\n{r.stdout}"
    assert r.stdout.startswith("usage: ctfsil ")


def test_module_runs_and_finds_the_lcm_types(tmp_path: Path, build_dir: Path) -> None:
    code = ("import ctfsil.codes as c, ctfsil.lcmtypes as t; "
            "print(c.MODE_SAFE, t.load().state_t.__name__, t.gen_dir())")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_clean_env(build_dir),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    mode, name, gen = r.stdout.split()
    assert name == "state_t" and Path(gen) == build_dir.resolve() / "gen" / "py"
    r = subprocess.run([sys.executable, "-m", "ctfsil", "--help"], cwd=tmp_path,
                       env=_clean_env(build_dir), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_missing_build_is_a_clear_error(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["CTF_BUILD"] = str(tmp_path / "no-build")
    r = subprocess.run([sys.executable, "-c", "import ctfsil.lcmtypes as t; t.load()"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert f"the generated LCM types are not in {tmp_path / 'no-build' / 'gen' / 'py'}" in r.stderr
    assert "make all" in r.stderr
