"""Where the Cortex-M7's instructions go: emulated instructions per ctf_app_update, by function
(docs/performance.md §3, "The step on the Cortex-M7").

    python3 bench/arm/insn_profile.py [--scenario S] [--steps N] [--build DIR] [--top K]

Runs `python -m ctfsil pil --scenario S --steps N` (the PIL run of docs/pil.md, in its private
network namespaces) with a wrapper named qemu-system-arm first in PATH that adds
`-singlestep -d exec,nochain -D FIFO` to the emulator's command line: QEMU then logs one line
per executed instruction, with its address. Each address is mapped to its function by the
image's symbols (`arm-none-eabi-nm -S`), and counted from the entry of ctf_app_update until
the return to its caller (on_state). Prints the median count per update (within a few
instructions of the SysTick count; the timer reads are outside) and the mean per update of
each function (exclusive). Slow (every instruction is logged): a few tens of steps.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

LINE = re.compile(r"\[[0-9a-f]+/([0-9a-f]+)/")


def symbols(elf: str) -> list[tuple[int, int, str]]:
    out = subprocess.run(["arm-none-eabi-nm", "-S", "--defined-only", elf], check=True,
                         capture_output=True, text=True).stdout
    syms = []
    for line in out.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "tTwW":
            syms.append((int(p[0], 16) & ~1, int(p[1], 16), p[3]))
    return sorted(syms)


def count(fifo: Path, syms: list[tuple[int, int, str]], res: dict) -> None:
    entry = next(s[0] for s in syms if s[2] == "ctf_app_update")
    caller = next(s for s in syms if s[2].startswith("on_state"))
    pcs: collections.Counter = collections.Counter()
    steps: list[int] = []
    active, n = False, 0
    with open(fifo) as f:
        for line in f:
            m = LINE.search(line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if pc == entry and not active:
                active, n = True, 0
            if active:
                if caller[0] <= pc < caller[0] + caller[1]:
                    active = False
                    steps.append(n)
                else:
                    n += 1
                    pcs[pc] += 1
    res["steps"], res["pcs"] = steps, pcs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="harness/scenarios/paper-tuned.json")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--build", default=os.environ.get("CTF_BUILD", "build"))
    ap.add_argument("--top", type=int, default=25)
    a = ap.parse_args()
    elf = str(Path(a.build) / "arm" / "ctf-fsw-cm7.elf")
    qemu = shutil.which("qemu-system-arm")
    if qemu is None:
        print("insn_profile: qemu-system-arm not found (make pil-deps)", file=sys.stderr)
        return 1
    syms = symbols(elf)
    starts = [s[0] for s in syms]
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        fifo = t / "trace.fifo"
        os.mkfifo(fifo)
        wrap = t / "bin" / "qemu-system-arm"
        wrap.parent.mkdir()
        wrap.write_text(f'#!/bin/sh\nexec {qemu} "$@" -singlestep -d exec,nochain -D {fifo}\n')
        wrap.chmod(0o755)
        res: dict = {}
        th = threading.Thread(target=count, args=(fifo, syms, res))
        th.start()
        env = dict(os.environ, PATH=f"{wrap.parent}:{os.environ['PATH']}", CTF_BUILD=a.build)
        r = subprocess.run([sys.executable, "-m", "ctfsil", "pil", "--scenario", a.scenario,
                            "--steps", str(a.steps), "--out", str(t / "run"), "--quiet"],
                           env=env, capture_output=True, text=True)
        th.join()
    steps, pcs = res["steps"], res["pcs"]
    if r.returncode != 0 or not steps:
        print(f"insn_profile: the PIL run failed (exit {r.returncode}):\n{r.stdout}{r.stderr}",
              file=sys.stderr)
        return 1
    byfn: collections.Counter = collections.Counter()
    for pc, c in pcs.items():
        i = bisect.bisect_right(starts, pc) - 1
        name = syms[i][2] if i >= 0 and pc < syms[i][0] + syms[i][1] else "?"
        byfn[name] += c
    ns = len(steps)
    print(f"{a.scenario}: {ns} updates, median {statistics.median(steps):.0f} emulated "
          f"instructions per ctf_app_update (min {min(steps)}, max {max(steps)})")
    for name, c in byfn.most_common(a.top):
        print(f"{c / ns:10.1f}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
