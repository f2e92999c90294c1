"""C and Python agree on every shared constant (docs/architecture.md "constants once").

Each value is defined once: modes and flags in fsw/core/ctf_status.h (tied to
lcm_types/command_t.lcm by static assertions in fsw/app/ctf_fsw_codes.c), status codes in the
same header, the SIL rules in config/sil/ctf_sil_rules.h, x_L2 in config/ctf_l2.c (C) and
ctfsil.model.x_l2 (Python, a different method: bracketing + Newton polish). Each test compares
two independent readings: the compiled programs (`ctf-fsw constants`, `ctf-sim constants`)
against what the harness uses (generated LCM types, the header parse, the Python function).
"""

from __future__ import annotations

import json
import re
import subprocess

import ctf
import pytest

from ctfsil import closedloop, codes, model, sil


def _json(prog: str, *args: str) -> dict:
    r = subprocess.run([str(sil.binary(prog)), "constants", *args], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0, f"{prog} constants: {r.stderr.strip()}"
    return json.loads(r.stdout)


def test_modes_and_flags_match_the_compiled_flight_software() -> None:
    c = _json("ctf-fsw")
    assert c["modes"] == codes.MODES
    assert c["flags"] == codes.FLAGS
    # the harness's values are the generated LCM types' (not a copy)
    for name, v in c["flags"].items():
        assert getattr(ctf.command_t, f"FLAG_{name}") == v
    for name, v in c["modes"].items():
        assert getattr(ctf.command_t, f"MODE_{name}") == v
    assert codes.FLAG_LIMITS == c["flags"]["LIMIT_THRUST"] | c["flags"]["LIMIT_TORQUE"] | \
        c["flags"]["LIMIT_CHARGE"]


def test_status_codes_match_the_header(repo_root) -> None:
    """The statuses the harness reads from `ctf-fsw constants` are the enumerators of
    fsw/core/ctf_status.h, value for value (parsed from the header text here)."""
    text = (repo_root / "fsw" / "core" / "ctf_status.h").read_text()
    enum = {int(v): n for n, v in re.findall(r"^\s*CTF_(\w+)\s*=\s*(\d+)", text, re.M)}
    count = int(re.search(r"#define CTF_STATUS_COUNT (\d+)", text).group(1))
    got = codes.statuses()
    assert sorted(enum) == list(range(count)) == sorted(got)
    assert {v: n for v, (n, _) in got.items()} == enum
    assert codes.status_name(3) == "E_INPUT_NONFINITE" and codes.status_name(99) == "UNKNOWN"


def test_sil_rules_match_the_compiled_plant() -> None:
    c = _json("ctf-sim")["sil_rules"]
    py = codes.sil_rules()
    assert set(py) == set(c), (sorted(py), sorted(c))
    for k, v in c.items():
        assert py[k] == v, (k, py[k], v)
    # the reference closed loop stops on the plant's own guards
    assert closedloop.GUARD_LIMIT_FACTOR == c["GUARD_LIMIT_FACTOR"]
    assert closedloop.GUARD_LD_M == (c["GUARD_LD_MIN_M"], c["GUARD_LD_MAX_M"])
    assert closedloop.GUARD_BETA_RAD == c["GUARD_BETA_RAD"]
    assert closedloop.GUARD_POS_KM == c["GUARD_POS_KM"]


@pytest.mark.parametrize("nu", [0.012150585, 3.0e-6, 0.1, 0.3])
def test_x_l2_c_and_python_agree(nu: float) -> None:
    c = _json("ctf-sim", "--nu", repr(nu))
    x_c, x_py = c["x_l2"], model.x_l2(nu)
    assert abs(x_c - x_py) <= 1e-15, (nu, x_c, x_py)  # units of l (1e-15 l = 0.4 nm)
    # both are the root of the x equation at rest (docs/model.md §6)
    assert abs(model.collinear_accel(x_c, nu)) <= 1e-14


def test_x_l2_rejects_bad_nu() -> None:
    r = subprocess.run([str(sil.binary("ctf-sim")), "constants", "--nu", "1.5"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "expected a number in (0, 1)" in r.stderr


def test_state_size_is_the_cores_and_the_messages() -> None:
    from ctfsil import scenario

    c = _json("ctf-fsw")
    assert scenario.NX == c["nx"] == len(ctf.state_t().x) == len(ctf.truth_t().x)
    assert c["nu"] == len(ctf.command_t().u)
