"""Writes the message seeds of the fuzz targets (tests/fuzz/seeds/{state,command,truth,health};
the state seeds by make_state_seeds.py, the link target's by make_link_seeds.py) from the
generated LCM types, so a change of a message layout re-makes them with one command:

    PYTHONPATH=harness:build/gen/py python tests/fuzz/make_seeds.py

Each seed is the target's control byte (bit 0: the target re-seals the CRC after its mutation,
so the input reaches the checks behind the CRC; fuzz_common.h) followed by one sealed message.
fuzz-regress requires the seeds to be accepted (they reach the code behind the checks).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable

from ctfsil import lcmtypes
from ctfsil.logio import seal

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_link_seeds  # noqa: E402 - the link target's seeds, from this folder
import make_state_seeds  # noqa: E402 - the state target's seeds, from this folder

ctf = lcmtypes.load()
SEEDS = Path(__file__).resolve().parent / "seeds"
X = [-5e-4, 2e-4, -1e-4, 0.01, 0.01, 9.105098855359001e-08] + [0.0] * 6


def _set(msg: Any, **kw: Any) -> Any:
    for k, v in kw.items():
        assert hasattr(msg, k), k
        setattr(msg, k, v)
    return msg


def _command(**kw: Any) -> Any:
    return _set(ctf.command_t(), **{"seq": 3, "run_id": 7, "state_seq": 3,
                                   "thrust_N": [1e-4, -2e-4, 0.0], "q_C": [1e-7, 1e-7], **kw})


CASES: dict[str, dict[str, Callable[[], Any]]] = {
    "command": {
        "nominal": lambda: _command(),
        "safe": lambda: _command(thrust_N=[0.0] * 3, q_C=[0.0, 0.0], mode=2, flags=16,
                                 reason=17),
    },
    "truth": {"nominal": lambda: _set(ctf.truth_t(), seq=9, run_id=7, x=X)},
    "health": {"final": lambda: _set(ctf.health_t(), seq=1, run_id=7, flags=1, tau=0.00266,
                                     steps=100, last_error=3)},
}


def main() -> int:
    for target, cases in CASES.items():
        d = SEEDS / target
        d.mkdir(parents=True, exist_ok=True)
        for old in d.iterdir():
            old.unlink()
        for name, make in cases.items():
            msg = seal(make().encode())
            (d / f"{name}-sealed").write_bytes(b"\x00" + msg)
            (d / f"{name}-reseal").write_bytes(b"\x01" + msg)
    make_state_seeds.main()
    make_link_seeds.main()  # from the state seeds just written
    print(f"seeds written under {SEEDS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
