"""Where the checkout and its build products are: the bottom layer of the package.

Binaries: $CTF_BUILD/bin (env CTF_BUILD, default "build"; a relative folder is looked up
from the current directory, then from the repository root).
"""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def build_dir() -> Path:
    b = Path(os.environ.get("CTF_BUILD", "build"))
    if b.is_absolute() or (Path.cwd() / b).exists():
        return b.resolve()
    return (REPO / b).resolve()


def binary(name: str) -> Path:
    p = build_dir() / "bin" / name
    if not p.exists():
        raise FileNotFoundError(f"{p} not found: build it first (make BUILD={build_dir().name} "
                                f"all) or set CTF_BUILD")
    return p


def repo_relative(path: str | os.PathLike) -> str:
    """A path inside the checkout relative to its root (a record names no other checkout's
    folders); other paths as given."""
    p = Path(path).resolve()
    return str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(path)
