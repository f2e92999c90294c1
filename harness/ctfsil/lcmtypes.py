"""The generated LCM types (lcm-gen output of lcm_types/*.lcm, package `ctf`).

They are build products (BUILD/gen/py, made by `make`), not part of the installed package:
`load()` imports them from the path, else from the build folder of `ctfsil.sil.build_dir`
(CTF_BUILD, default build/), so neither PYTHONPATH nor an install step has to know BUILD.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

from .paths import build_dir


def gen_dir() -> Path:
    """The folder of the generated Python package `ctf` for the current build folder."""
    return build_dir() / "gen" / "py"


def load() -> ModuleType:
    """The generated package `ctf` (state_t, command_t, truth_t, health_t)."""
    try:
        return importlib.import_module("ctf")
    except ImportError:
        gen = gen_dir()
        if not (gen / "ctf" / "__init__.py").is_file():
            raise ImportError(f"the generated LCM types are not in {gen}: build them first "
                              f"(make all), or set CTF_BUILD to the build folder") from None
        sys.path.append(str(gen))
        return importlib.import_module("ctf")
