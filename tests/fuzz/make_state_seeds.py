"""Writes the state target's seeds (tests/fuzz/seeds/state) for the current state_t layout.

Each seed is a flag byte (0: the message as is, 1: the target recomputes the CRC) and one
encoded, sealed state_t. The perfect-state seeds hold one state X_SEED that the paper
table flies NOMINAL (a small offset, the paper's angles and a separation of 35 m), as a plain
state, a RESYNC, a START and the END_OF_RUN message; the measured seeds (docs/navigation.md
§2) carry FLAG_MEASURED, x[] zero and the measurements of X_SEED by the default sensors of
ctfsil.sensors (each group alone, all together, none). Run from the repository root:

    PYTHONPATH=harness:build/gen/py .venv/bin/python tests/fuzz/make_state_seeds.py
"""

from __future__ import annotations

import json
from pathlib import Path

import ctf
import numpy as np

from ctfsil import logio, sensors
from ctfsil.scenario import parse_scenario

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "tests" / "fuzz" / "seeds" / "state"
# x y z alpha beta eps (35 m / l), rates zero; at seq 5, tau 0.01, t 40 s
X_SEED = np.array([-5e-4, 2e-4, -1e-4, 0.01, 0.01, 9.105098855359001e-08] + [0.0] * 6)


def _msg(seq: int, flags: int, tau: float, t_s: float, x: np.ndarray) -> ctf.state_t:
    m = ctf.state_t()
    m.seq, m.resend, m.flags, m.tau, m.t_s = seq, 0, flags, tau, t_s
    m.run_id = 7
    m.x = [float(v) for v in x]
    return m


def main() -> None:
    paper = REPO / "harness" / "scenarios" / "paper.json"
    X0 = X_SEED
    seeds: dict[str, ctf.state_t] = {
        "nominal": _msg(5, 0, 0.01, 40.0, X0),
        "resync": _msg(0, ctf.state_t.FLAG_RESYNC, 0.01, 40.0, X0),
        "end": _msg(5, ctf.state_t.FLAG_END_OF_RUN, 0.01, 40.0, X0),
        "start": _msg(0, ctf.state_t.FLAG_START, 0.01, 40.0, X0),
    }
    doc = json.loads(paper.read_text())
    doc["sensors"] = {"seed": 1, "od": {"interval_s": 10, "latency_s": 0}}
    sm = parse_scenario(json.dumps(doc), "paper+sensors")
    meas = {g: sensors.measure(sm, g, np.array([5]), X0[None, :]) for g in ("od", "range",
                                                                          "angles")}
    groups = {"measured-od": ("od",), "measured-range": ("range",),
              "measured-angles": ("angles",), "measured-all": ("od", "range", "angles"),
              "measured-none": ()}
    for name, gs in groups.items():
        m = _msg(5, ctf.state_t.FLAG_MEASURED, 0.01, 40.0, np.zeros(12))
        for g in gs:
            mm = meas[g]
            m.valid |= sensors.valid_bits()[g]
            if g == "od":
                m.od_tau, m.od = float(mm.tau[0]), [float(v) for v in mm.z[0]]
            elif g == "range":
                m.range_tau, m.range_eps = float(mm.tau[0]), float(mm.z[0, 0])
            else:
                m.angles_tau, m.angles = float(mm.tau[0]), [float(v) for v in mm.z[0]]
        seeds[name] = m
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.iterdir():
        old.unlink()
    for name, m in seeds.items():
        body = logio.seal(m.encode())
        (OUT / f"{name}-sealed").write_bytes(b"\x00" + body)
        (OUT / f"{name}-reseal").write_bytes(b"\x01" + body)
    print(f"{len(seeds) * 2} seeds in {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
