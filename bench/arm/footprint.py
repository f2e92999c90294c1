"""Footprint report of the Cortex-M7 image (`make fsw-arm`, docs/performance.md).

    python3 footprint.py ELF OBJDIR [--json OUT] [--prefix arm-none-eabi-]

- section sizes (.text, .rodata, .data, .bss; `size -A`), with .isr_vector and
  .ARM.exidx counted into .text and the parameter table's flash region (.table, written by
  the loader, docs/pil.md §2) into .rodata, and the targets: .text + .rodata <= 64 KiB,
  .data + .bss <= 16 KiB;
- heap: none of malloc, free, realloc, calloc, _sbrk (or their _r variants) may be a
  symbol of the linked image (exit status 1 otherwise);
- worst-case stack depth from main two ways:
  (a) the compiler's own data: -fstack-usage (.su) frames and the -fcallgraph-info=su call
      graph (.ci) of the flight code, with the library functions it calls taken from (b);
  (b) objdump of the linked image: each function's frame is the sum of its push / vpush /
      sub sp instructions (an upper bound), its callees the targets of bl and of branches
      into other functions; an indirect call (blx reg) or a cycle makes the result unbounded.
  The larger of the two is reported against the target (<= 4 KiB).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

HEAP = ("malloc", "free", "realloc", "calloc", "_sbrk", "_malloc_r", "_free_r",
        "_realloc_r", "_calloc_r", "_sbrk_r", "sbrk")


def run(argv: list[str]) -> str:
    return subprocess.run(argv, check=True, capture_output=True, text=True).stdout


def sections(prefix: str, elf: str) -> dict:
    out = {}
    for line in run([prefix + "size", "-A", elf]).splitlines():
        p = line.split()
        if len(p) >= 3 and p[0].startswith(".") and p[1].isdigit():
            out[p[0]] = int(p[1])
    return out


def objdump_graph(prefix: str, elf: str) -> tuple[dict, dict, set]:
    frames: dict[str, int] = {}
    calls: dict[str, set] = {}
    indirect: set = set()
    cur = None
    head = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
    for line in run([prefix + "objdump", "-d", "--no-show-raw-insn", elf]).splitlines():
        m = head.match(line)
        if m:
            cur = m.group(2)
            frames[cur] = 0
            calls[cur] = set()
            continue
        if cur is None or ":\t" not in line:
            continue
        ins = line.split(":\t", 1)[1].strip()
        op, _, args = ins.partition("\t")
        op = op.strip()
        if op in ("push", "push.w", "stmdb") and ("sp!" in args or op.startswith("push")):
            regs = re.search(r"\{([^}]*)\}", args)
            if regs:
                frames[cur] += 4 * count_regs(regs.group(1))
        elif op == "vpush" or (op == "vstmdb" and "sp!" in args):
            regs = re.search(r"\{([^}]*)\}", args)
            if regs:
                frames[cur] += 8 * count_regs(regs.group(1))
        elif op in ("sub", "sub.w", "subw") and re.match(r"sp,\s*(sp,\s*)?#", args):
            frames[cur] += int(args.rsplit("#", 1)[1].split()[0], 0)
        elif op in ("bl", "blx") and "<" in args:
            calls[cur].add(args.split("<", 1)[1].split(">")[0].split("+")[0])
        elif op == "blx":
            indirect.add(cur)
        elif op.startswith("b") and "<" in args and op not in ("bic", "bics", "bfi", "bfc"):
            tgt = args.split("<", 1)[1].split(">")[0]
            if "+" not in tgt and tgt != cur:
                calls[cur].add(tgt)  # a tail call into another function
    return frames, calls, indirect


def count_regs(s: str) -> int:
    n = 0
    for part in s.split(","):
        part = part.strip()
        m = re.match(r"([a-z]+)(\d+)-[a-z]+(\d+)", part)
        n += int(m.group(3)) - int(m.group(2)) + 1 if m else (1 if part else 0)
    return n


def worst(root: str, frames: dict, calls: dict) -> tuple[int | None, list[str]]:
    memo: dict[str, tuple[int | None, list[str]]] = {}

    def go(f: str, stack: tuple) -> tuple[int | None, list[str]]:
        if f in stack:
            return None, list(stack) + [f]  # recursion: unbounded
        if f in memo:
            return memo[f]
        best, path = 0, []
        for g in sorted(calls.get(f, ())):
            d, p = go(g, stack + (f,))
            if d is None:
                return None, p
            if d > best:
                best, path = d, p
        r = (frames.get(f, 0) + best, [f] + path)
        memo[f] = r
        return r

    return go(root, ())


def compiler_graph(objdir: Path) -> tuple[dict, dict]:
    frames: dict[str, int] = {}
    calls: dict[str, set] = {}
    for su in objdir.glob("*.su"):
        for line in su.read_text().splitlines():
            loc, size, _kind = line.split("\t")
            name = loc.rsplit(":", 1)[-1]
            frames[name] = max(frames.get(name, 0), int(size))
    for ci in objdir.glob("*.ci"):
        txt = ci.read_text()
        for m in re.finditer(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*'
                             r'targetname:\s*"([^"]+)"', txt):
            s = m.group(1).split(":")[-1]
            t = m.group(2).split(":")[-1]
            calls.setdefault(s, set()).add(t)
    return frames, calls


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("objdir")
    ap.add_argument("--json")
    ap.add_argument("--prefix", default="arm-none-eabi-")
    a = ap.parse_args()
    sec = sections(a.prefix, a.elf)
    text = sec.get(".text", 0) + sec.get(".isr_vector", 0) + sec.get(".ARM.exidx", 0)
    # the table is in flash as constants are, though the loader and not the image writes it
    rodata = sec.get(".rodata", 0) + sec.get(".table", 0)
    data, bss = sec.get(".data", 0), sec.get(".bss", 0)
    syms = {ln.split()[-1] for ln in run([a.prefix + "nm", a.elf]).splitlines() if ln.split()}
    heap = sorted(s for s in HEAP if s in syms)
    of, oc, ind = objdump_graph(a.prefix, a.elf)
    od, opath = worst("main", of, oc)
    cf, cc = compiler_graph(Path(a.objdir))
    # library functions (no .su) take their objdump frames and callees
    for f in list(of):
        if f not in cf:
            cf[f] = of[f]
            cc.setdefault(f, set()).update(oc.get(f, ()))
    cd, cpath = worst("main", cf, cc)
    path_ind = sorted(set(opath) & ind)
    stack = None if od is None or cd is None or path_ind else max(od, cd)
    res = {
        "sections": sec, "text_bytes": text, "rodata_bytes": rodata, "data_bytes": data,
        "bss_bytes": bss, "flash_bytes": text + rodata + data, "ram_static_bytes": data + bss,
        "heap_symbols": heap,
        "stack_objdump_bytes": od, "stack_objdump_path": opath,
        "stack_compiler_bytes": cd, "stack_compiler_path": cpath,
        "indirect_calls_on_path": path_ind,
        "stack_worst_bytes": stack,
        "stack_step_bytes": worst("ctf_app_update", cf, cc)[0],
        "stack_init_bytes": worst("ctf_app_init", cf, cc)[0],
        "largest_frames": sorted(((v, k) for k, v in cf.items() if k in of), reverse=True)[:8],
        "targets": {"text_rodata_le_64KiB": text + rodata <= 65536,
                    "data_bss_le_16KiB": data + bss <= 16384,
                    "stack_le_4KiB": stack is not None and stack <= 4096,
                    "no_heap": not heap},
    }
    print(f"Cortex-M7 image {a.elf}")
    print(f"  .text {text} B (with vectors, exidx), .rodata {rodata} B (with the table's "
          f"{sec.get('.table', 0)} B), .data {data} B, .bss {bss} B")
    print(f"  .text + .rodata = {text + rodata} B ({(text + rodata) / 1024:.1f} KiB, "
          f"target <= 64 KiB)")
    print(f"  .data + .bss   = {data + bss} B ({(data + bss) / 1024:.2f} KiB, "
          f"target <= 16 KiB)")
    print(f"  worst-case stack from main: {stack} B (target <= 4096 B); "
          f"-fstack-usage/-fcallgraph-info {cd} B, objdump {od} B")
    print(f"    path: {' -> '.join(opath if (od or 0) >= (cd or 0) else cpath)}")
    print(f"    below ctf_app_init {res['stack_init_bytes']} B, "
          f"below ctf_app_update {res['stack_step_bytes']} B "
          f"(frames from .su, library frames from objdump)")
    print(f"  heap symbols linked: {', '.join(heap) if heap else 'none'}")
    print("  largest frames: " + ", ".join(f"{k} {v} B" for v, k in res["largest_frames"]))
    print("  targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}"
                                    for k, v in res["targets"].items()))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1) + "\n")
    return 1 if heap or stack is None else 0


if __name__ == "__main__":
    sys.exit(main())
