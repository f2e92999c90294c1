"""What a campaign sends to a Dask cluster: two small functions that need nothing of the
project to be deserialized (docs/montecarlo.md §Several machines).

A Dask scheduler deserializes the task graph it is given, so a task whose function or
arguments are pickled by reference to ctfsil fails there ("Error during deserialization of
the task graph") unless the scheduler, too, can import the harness. The campaign therefore
registers this module with cloudpickle to be pickled by value and gives its functions plain
data only (strings, numbers, lists, dicts): the scheduler needs Dask and the same Python
version, nothing of the checkout. Only on the worker does `run_task` import
ctfsil.campaign_task, from the checkout the task names, and run the run.

This module imports only the standard library at module level (a function pickled by value
takes its module's globals along by reference: they must exist on every machine).

Where a worker finds the checkout: the environment variable CTFSIL_ROOT of the worker
process, else the submitting checkout's path (the same path on every machine). The program
and the base scenario are looked up at their paths relative to that checkout when they lie
inside the submitting checkout, else at their absolute paths.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import socket
import sys
from pathlib import Path
from typing import Any, Mapping

ROOT_ENV = "CTFSIL_ROOT"  # a worker's checkout, when not at the submitting one's path


def _worker_address() -> str:
    """The Dask address of the worker running the caller, or the host name outside one."""
    try:
        from distributed import get_worker  # noqa: PLC0415 - only on a worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return socket.gethostname()


def _where(task: Mapping[str, Any]) -> dict[str, str]:
    """The checkout, harness folder, program and scenario of `task` on this machine."""
    root = Path(os.environ.get(ROOT_ENV) or task["root"])

    def at(rel: str | None, absolute: str) -> str:
        return str(root / rel) if rel is not None else absolute

    return {"root": str(root), "harness": str(root / "harness"),
            "binary": at(task.get("binary_rel"), task["binary"]),
            "scenario": at(task.get("scenario_rel"), task["scenario"])}


def problem(task: Mapping[str, Any]) -> str:
    """What this machine lacks to run `task` ("" when nothing): the checkout (the harness
    package), the build (the program), the base scenario (or a different one: SHA-256), or a
    ctfsil imported from another folder than the checkout's. One line, naming the path."""
    w = _where(task)
    pkg = Path(w["harness"]) / "ctfsil" / "__init__.py"
    if not pkg.is_file():
        return (f"no checkout: {pkg} not found (the checkout must be at {w['root']} on every "
                f"worker, or its path in the worker's {ROOT_ENV})")
    exe = Path(w["binary"])
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        return (f"no build: {exe} not found or not executable (build the checkout at "
                f"{w['root']}: make all)")
    scn = Path(w["scenario"])
    try:
        digest = hashlib.sha256(scn.read_bytes()).hexdigest()
    except OSError as e:
        return f"no scenario: {scn} not readable ({e.strerror or e})"
    if task.get("scenario_sha256") and digest != task["scenario_sha256"]:
        return (f"another scenario: {scn} differs from the submitter's (SHA-256 "
                f"{digest[:12]} instead of {str(task['scenario_sha256'])[:12]})")
    mod = sys.modules.get("ctfsil")
    if mod is not None and getattr(mod, "__file__", None):
        have = Path(mod.__file__).resolve().parents[1]
        if have != Path(w["harness"]).resolve():
            return (f"another ctfsil: this worker process imported it from {have}, not from "
                    f"{w['harness']} (restart the worker)")
    return ""


def _task_module(harness: str) -> Any:
    """ctfsil.campaign_task from the checkout's harness folder (put first on the path)."""
    if harness not in sys.path:
        sys.path.insert(0, harness)
    return importlib.import_module("ctfsil.campaign_task")


def check_worker(task: Mapping[str, Any]) -> dict[str, str]:
    """For Client.run on every worker before a campaign: {"address", "host", "problem"}
    ("" when the worker can run the campaign's tasks; else the one line of `problem` or the
    failed import)."""
    why = problem(task)
    if not why:
        try:
            _task_module(_where(task)["harness"])
        except Exception as e:  # noqa: BLE001 - any import failure is the worker's problem
            why = f"cannot import ctfsil.campaign_task: {type(e).__name__}: {e}"
    return {"address": _worker_address(), "host": socket.gethostname(), "problem": why}


def run_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One campaign run on a worker: ctfsil.campaign_task.run_one of the task with this
    machine's paths, or, when the worker cannot run it, an `error` record whose reason names
    the worker and what it lacks. Never raises."""
    why = problem(task)
    if not why:
        w = _where(task)
        try:
            mod = _task_module(w["harness"])
        except Exception as e:  # noqa: BLE001 - any import failure is the worker's problem
            why = f"cannot import ctfsil.campaign_task: {type(e).__name__}: {e}"
        else:
            return mod.run_one({**task, "binary": w["binary"], "scenario": w["scenario"]})
    return {"run_id": int(task["run_id"]), "status": "error", "exit_status": None,
            "reason": f"worker {_worker_address()}: {why}", "worker_problem": why,
            "applied": task["applied"], "sets": list(task["sets"])}
