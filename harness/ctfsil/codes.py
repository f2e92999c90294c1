"""The codes and rules the harness shares with the C programs, read from where C defines them.

- Modes and command flags: the generated LCM types (lcm_types/command_t.lcm, `ctf.command_t`),
  which fsw/app/ctf_fsw_codes.c ties to fsw/core/ctf_status.h by static assertions.
- Status codes (the reasons of a mode): `ctf-fsw constants` (fsw/core/ctf_status.h), read once.
- SIL rules (divergence guards, re-send timing, idle timeout): the #defines of
  config/sil/ctf_sil_rules.h, the header the C programs compile.

tests/py/test_constants.py checks each of these against the compiled programs.
"""

from __future__ import annotations

import functools
import json
import re
import subprocess
from pathlib import Path

from . import lcmtypes
from .paths import binary

command_t = lcmtypes.load().command_t

__all__ = ["MODE_NOMINAL", "MODE_HOLD", "MODE_SAFE", "FLAG_LIMIT_THRUST", "FLAG_LIMIT_TORQUE",
           "FLAG_LIMIT_CHARGE", "FLAG_LIMITS", "FLAG_STALE_INPUT", "FLAG_SAFE",
           "FLAG_INPUT_ERROR", "MODES", "FLAGS", "SIL_RULES_HEADER", "sil_rules", "statuses",
           "status_name"]

MODE_NOMINAL: int = command_t.MODE_NOMINAL
MODE_HOLD: int = command_t.MODE_HOLD
MODE_SAFE: int = command_t.MODE_SAFE
MODES: dict[str, int] = {"NOMINAL": MODE_NOMINAL, "HOLD": MODE_HOLD, "SAFE": MODE_SAFE}

FLAG_LIMIT_THRUST: int = command_t.FLAG_LIMIT_THRUST
FLAG_LIMIT_TORQUE: int = command_t.FLAG_LIMIT_TORQUE
FLAG_LIMIT_CHARGE: int = command_t.FLAG_LIMIT_CHARGE
FLAG_STALE_INPUT: int = command_t.FLAG_STALE_INPUT
FLAG_SAFE: int = command_t.FLAG_SAFE
FLAG_INPUT_ERROR: int = command_t.FLAG_INPUT_ERROR
FLAG_LIMITS: int = FLAG_LIMIT_THRUST | FLAG_LIMIT_TORQUE | FLAG_LIMIT_CHARGE
FLAGS: dict[str, int] = {"LIMIT_THRUST": FLAG_LIMIT_THRUST, "LIMIT_TORQUE": FLAG_LIMIT_TORQUE,
                         "LIMIT_CHARGE": FLAG_LIMIT_CHARGE, "STALE_INPUT": FLAG_STALE_INPUT,
                         "SAFE": FLAG_SAFE, "INPUT_ERROR": FLAG_INPUT_ERROR}

SIL_RULES_HEADER = Path(__file__).resolve().parents[2] / "config" / "sil" / "ctf_sil_rules.h"
_DEFINE = re.compile(r"^#define\s+CTF_SIL_(\w+)\s+([-+0-9.eE]+)\s*(?:/\*.*)?$")


@functools.cache
def sil_rules() -> dict[str, float]:
    """The SIL rules of config/sil/ctf_sil_rules.h: name without the CTF_SIL_ prefix -> value."""
    out: dict[str, float] = {}
    for line in SIL_RULES_HEADER.read_text().splitlines():
        m = _DEFINE.match(line.strip())
        if m:
            out[m.group(1)] = float(m.group(2))
    if not out:
        raise RuntimeError(f"{SIL_RULES_HEADER}: no CTF_SIL_* definitions found")
    return out


@functools.cache
def statuses() -> dict[int, tuple[str, str]]:
    """The flight software's status codes: value -> (name, description), from
    `ctf-fsw constants` (the compiled fsw/core/ctf_status.h)."""
    exe = binary("ctf-fsw")
    r = subprocess.run([str(exe), "constants"], capture_output=True, text=True, timeout=30,
                       check=False)
    if r.returncode != 0:
        raise RuntimeError(f"{exe} constants failed ({r.returncode}): {r.stderr.strip()}")
    doc = json.loads(r.stdout)
    return {int(s["value"]): (str(s["name"]), str(s["text"])) for s in doc["statuses"]}


def status_name(code: int) -> str:
    """The name of a status (a mode's reason), e.g. 3 -> "E_INPUT_NONFINITE"."""
    return statuses().get(int(code), ("UNKNOWN", ""))[0]
