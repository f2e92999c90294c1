"""Process helpers of the tests: which processes a test left behind (read from /proc)."""

from __future__ import annotations

import os
from pathlib import Path


def procs_mentioning(text: str) -> list[tuple[int, str]]:
    """Live processes whose command line contains `text` (zombies and this process
    excluded)."""
    out = []
    me = os.getpid()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == me:
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if text in cmd and ") Z " not in stat:
            out.append((int(d.name), cmd.strip()))
    return out


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return ") Z " not in stat
