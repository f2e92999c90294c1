"""Processor-in-the-loop (docs/pil.md): the flight target image on qemu-system-arm -M
mps2-an500 in the LCM loop, against the host node.

- A short lockstep run of paper-tuned.json with `ctf-pil` and with `ctf-fsw run` on the same
  table: every command equal within REL_TOL, every discrete field (flags, mode, reason,
  status) and the target's health counters equal, and instruction counts in health.
- A short run of paper-tuned-nav.json (measured states through the target's filter): the
  commands, the filter's output (nav_t, carried in NAV frames) and its counters against the
  host node's.
- The link on its own, with an encoder written here from the frame format of docs/pil.md §3
  (struct + zlib's CRC-32, not the C codec): INIT/READY, a state against `ctf-fsw eval` of the
  same state, a corrupt frame left unanswered, and the SysTick count of one update at two
  icount shifts (the same instruction count within the timer's resolution).
- A target that dies (SIGKILL) or hangs (SIGSTOP) mid-run: ctf-pil exits 6 with a message
  saying so, the plant stops, and no process is left (the hung emulator is killed by pid).
The emulator is installed by the Makefile (mk/pil.mk); when it cannot run, these tests fail.
"""

from __future__ import annotations

import os
import queue
import re
import signal
import struct
import subprocess
import threading
import time
import zlib
from pathlib import Path

import pytest
from procs import alive, procs_mentioning

from conftest import Program
from ctfsil import pil, sil

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned.json"
STEPS = 200
# Both ends run the same C code in IEEE 754 double precision; only the libm (newlib on the
# target, glibc on the host) may differ, by about an ulp in a few calls, and one step's
# algebra amplifies that by its condition number, far below this bound (docs/pil.md §5).
REL_TOL = 1e-12
MAGIC = 0x4C465443
T_INIT, T_READY, T_STATE, T_COMMAND = 1, 2, 3, 4
TABLE_ADDR = 0x000F0000
SYSCLK_HZ = 25e6  # the mps2 boards' system clock (docs/pil.md §4)


def _assert_nothing_left(folder: Path) -> None:
    left: list[tuple[int, str]] = []
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        left = [p for p in procs_mentioning(str(folder)) if "pytest" not in p[1]]
        if not left:
            return
        time.sleep(0.1)
    for pid, _ in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    pytest.fail(f"processes left behind: {left}")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("pil")
    p = sil.run(SCENARIO, d / "pil", steps=STEPS, fsw="pil", timeout_s=180)
    h = sil.run(SCENARIO, d / "host", steps=STEPS, table=d / "pil" / "table.bin",
                timeout_s=180)
    yield p, h
    _assert_nothing_left(d)


def test_pil_commands_equal_the_host_nodes(runs):
    p, h = runs
    assert p.status == "ok", (p.message, p.fsw_stderr_tail, p.sim_stderr_tail)
    assert h.status == "ok", (h.message, h.fsw_stderr_tail)
    c = pil.compare_commands(p.log, h.log)
    assert c["steps_compared"] == STEPS
    assert c["discrete_mismatches"] == {f: 0 for f in pil.DISCRETE_FIELDS}
    assert c["max_rel_diff"]["overall"] <= REL_TOL, c
    print(f"[ figure ] PIL vs host over {STEPS} steps: max rel diff "
          f"{c['max_rel_diff']['overall']:.3g} (bound {REL_TOL:g})")


def test_pil_health_is_the_targets_with_instruction_counts(runs):
    p, h = runs
    hp, hh = pil.final_health(p.log), pil.final_health(h.log)
    # the counters come from the target's application: the same as the host's
    for k in ("steps", "hold_steps", "safe_steps", "transitions", "rejected_state",
              "rejected_sequence", "numeric_errors", "mode", "reason", "last_error"):
        assert hp[k] == hh[k], (k, hp[k], hh[k])
    assert hp["steps"] == STEPS
    assert hh["insn_steps"] == 0 and hh["insn_max"] == 0  # a host node measures none
    assert hp["insn_steps"] == STEPS
    assert 0 < hp["insn_median"] <= hp["insn_p99"] <= hp["insn_max"]
    print(f"[ figure ] emulated instructions per update: median {hp['insn_median']}, "
          f"p99 {hp['insn_p99']}, max {hp['insn_max']}")


NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
NAV_STEPS = 120


def test_pil_flies_the_filter_and_sends_its_output(tmp_path):
    """Measured states (paper-tuned-nav.json): the target's filter gives the state, its
    output (nav_t) crosses the link in NAV frames and the node publishes it. Against the
    host node on the same table: every command within REL_TOL, one nav_t per step on both,
    every component of the filter's output within REL_TOL of its largest host magnitude (the
    libm argument of REL_TOL; docs/pil.md §5), the discrete fields and the filter's final
    health counters equal, and some updates accepted (the filter did work)."""
    p = sil.run(NAV_SCENARIO, tmp_path / "pil", steps=NAV_STEPS, fsw="pil", timeout_s=240)
    h = sil.run(NAV_SCENARIO, tmp_path / "host", steps=NAV_STEPS,
                table=tmp_path / "pil" / "table.bin", timeout_s=240)
    try:
        assert p.status == "ok", (p.message, p.fsw_stderr_tail, p.sim_stderr_tail)
        assert h.status == "ok", (h.message, h.fsw_stderr_tail)
        c = pil.compare_commands(p.log, h.log)
        assert c["steps_compared"] == NAV_STEPS and c["max_rel_diff"]["overall"] <= REL_TOL, c
        assert c["discrete_mismatches"] == {f: 0 for f in pil.DISCRETE_FIELDS}
        n = pil.compare_nav(p.log, h.log)
        assert n is not None and n["steps_compared"] == NAV_STEPS, n
        assert n["max_rel_diff_scaled"]["overall"] <= REL_TOL, n
        assert n["discrete_mismatches"] == {f: 0 for f in pil.NAV_DISCRETE_FIELDS}, n
        assert n["health"]["pil"] == n["health"]["host"], n["health"]
        assert sum(n["health"]["pil"]["nav_accepted"]) > 0, n["health"]
    finally:
        _assert_nothing_left(tmp_path)
    hp = pil.final_health(p.log)
    print(f"[ figure ] PIL with the filter over {NAV_STEPS} steps: nav_t max diff / scale "
          f"{n['max_rel_diff_scaled']['overall']:.3g}, commands {c['max_rel_diff']['overall']:.3g} "
          f"(bound {REL_TOL:g}); accepted updates {n['health']['pil']['nav_accepted']}; "
          f"emulated instructions per update: median {hp['insn_median']}")


# --- the link on its own -----------------------------------------------------------------------


def _frame(typ: int, seq: int, payload: bytes) -> bytes:
    head = struct.pack("<IHHI", MAGIC, typ, len(payload), seq) + payload
    return head + struct.pack("<I", zlib.crc32(head))


class _Target:
    """The emulator with the image and table, its UART0 on our pipes; one reader thread
    queues the frames it receives."""

    def __init__(self, image: Path, table: Path, shift: int) -> None:
        self.p = subprocess.Popen(
            ["qemu-system-arm", "-nodefaults", "-M", "mps2-an500", "-cpu", "cortex-m7",
             "-display", "none", "-net", "none", "-serial", "stdio", "-icount",
             f"shift={shift},sleep=off", "-kernel", str(image), "-device",
             f"loader,file={table},addr=0x{TABLE_ADDR:08X},force-raw=on"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.frames: queue.Queue = queue.Queue()
        threading.Thread(target=self._reader, daemon=True).start()

    def _reader(self) -> None:
        assert self.p.stdout is not None
        while True:
            h = self.p.stdout.read(12)
            if len(h) < 12:
                self.frames.put(None)  # EOF: the emulator ended
                return
            magic, typ, n, seq = struct.unpack("<IHHI", h)
            body = self.p.stdout.read(n + 4)
            ok = magic == MAGIC and len(body) == n + 4 and \
                struct.unpack("<I", body[-4:])[0] == zlib.crc32(h + body[:-4])
            self.frames.put((typ, seq, body[:-4]) if ok else ("bad", h, body))

    def send(self, data: bytes) -> None:
        assert self.p.stdin is not None
        self.p.stdin.write(data)
        self.p.stdin.flush()

    def read(self, timeout: float = 20.0) -> tuple[int, int, bytes] | None:
        """The next frame, or None if none arrives within timeout."""
        try:
            f = self.frames.get(timeout=timeout)
        except queue.Empty:
            return None
        assert f is not None, "the emulator ended"
        assert f[0] != "bad", f"a frame with a bad magic, length or CRC: {f}"
        return f

    def close(self) -> None:
        self.p.kill()
        self.p.wait(10)


def _x0(table: Path) -> list[float]:
    """X0 of the table: reals 32..43 of the payload (fsw/core/ctf_table.c field order)."""
    b = table.read_bytes()
    return list(struct.unpack("<12d", b[48 + 8 * 32:48 + 8 * 44]))


def test_link_frames_timer_and_crc_with_an_independent_codec(tmp_path, build_dir):
    image = build_dir / "arm" / "ctf-fsw-cm7.elf"
    assert image.is_file(), f"{image} missing: make pil-deps"
    table = sil.make_table(SCENARIO, tmp_path / "table.bin")
    x0 = _x0(table)
    ev = Program(build_dir / "bin" / "ctf-fsw").run(
        ["eval", "--table", table], stdin=" ".join(map(repr, [0.0] + x0)) + "\n")
    assert ev.returncode == 0, ev.stderr
    host = [float(v) for v in ev.stdout.split()]
    insn = {}
    for shift in (4, 6):
        t = _Target(image, table, shift)
        try:
            t.send(_frame(T_INIT, 7, struct.pack("<IIddd", 5, 10, 1.5, 0.0, 1e-9)))
            r = t.read()
            assert r is not None and r[0] == T_READY and r[1] == 7
            status, addr, length = struct.unpack("<iII", r[2])
            assert (status, addr, length) == (0, TABLE_ADDR, table.stat().st_size)
            # has_state, resync, seq, tau, X; measured, valid and the measurement record
            # (od_tau, od[6], range_tau, eps, angles_tau, angles[2]: docs/pil.md §3)
            state = struct.pack("<BBqd12dBI12d", 1, 0, 0, 0.0, *x0, 0, 0, *([0.0] * 12))
            assert len(state) == 215
            bad = bytearray(_frame(T_STATE, 8, state))
            bad[20] ^= 0x40  # one payload bit: the CRC fails, the frame is dropped
            t.send(bytes(bad))
            assert t.read(timeout=1.5) is None, "a corrupt frame was answered"
            t.send(_frame(T_STATE, 9, state))
            r = t.read()
            assert r is not None and r[0] == T_COMMAND and r[1] == 9
            # ..., the health counters, last_error, ticks, has_nav (a perfect state: 0)
            v = struct.unpack("<15d5i9QiIB", r[2])
            assert v[-1] == 0, "has_nav after a perfect state"
            assert t.read(timeout=1.0) is None, "a frame after the COMMAND of a perfect state"
        finally:
            t.close()
        u, thrust, torque, coulomb, q = v[0:6], v[6:9], v[9:11], v[12], v[13:15]
        flags, _status, mode, reason, ret = v[15:20]
        got = [*u, *thrust, *torque, coulomb, *q]
        for a, b in zip(got, host[:14]):
            assert abs(a - b) <= REL_TOL * max(abs(a), abs(b)), (got, host)
        assert (flags, mode, reason) == tuple(int(x) for x in host[14:17])
        assert ret == reason and v[20] == 1  # health.steps after one update
        # SysTick counts the 25 MHz clock of a virtual time of 2^shift ns per instruction
        insn[shift] = v[-2] * (1e9 / SYSCLK_HZ) / 2 ** shift
    # the same update is the same number of instructions at either shift, to the coarser
    # shift's resolution of 40 / 16 = 2.5 instructions
    assert abs(insn[4] - insn[6]) <= 40 / 16 + 40 / 64, insn
    assert 1e4 < insn[6] < 1e7, insn
    print(f"[ figure ] one update: {insn[6]:.0f} emulated instructions (shift 6), "
          f"{insn[4]:.1f} (shift 4)")


# --- a target that dies or hangs -----------------------------------------------------------


@pytest.mark.parametrize("how", ["dies", "hangs"])
def test_a_target_that_dies_or_hangs_is_reported_and_nothing_is_left(tmp_path, how):
    out = tmp_path / "run"
    res: list = []
    th = threading.Thread(target=lambda: res.append(sil.run(
        SCENARIO, out, steps=5000, fsw="pil", fsw_args=["--link-timeout-s", "1"],
        timeout_ms=300, retries=3, timeout_s=120)), daemon=True)
    th.start()
    pid = None
    deadline = time.monotonic() + 60
    while pid is None and time.monotonic() < deadline:
        m = re.search(r"ctf-pil: target .* pid (\d+)",
                      (out / "fsw.stderr").read_text() if (out / "fsw.stderr").exists() else "")
        pid = int(m.group(1)) if m else None
        time.sleep(0.2)
    assert pid is not None, "ctf-pil did not start the emulator"
    time.sleep(3.0)  # the plant and the target are stepping by now
    os.kill(pid, signal.SIGKILL if how == "dies" else signal.SIGSTOP)
    th.join(150)
    assert res, "the run did not end"
    r = res[0]
    err = (out / "fsw.stderr").read_text()
    assert r.status != "ok" and r.fsw_rc == 6, (r.status, r.message, r.fsw_rc)
    want = "the target died" if how == "dies" else "(hung)"
    assert want in err, err
    assert not alive(pid), f"the emulator (pid {pid}) is still there"
    _assert_nothing_left(tmp_path)
    print(f"[ figure ] target {how}: ctf-pil exit {r.fsw_rc}, plant: {r.status} ({r.message})")
