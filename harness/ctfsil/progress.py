"""A text progress bar for long runs (SIL runs, the reference closed loop, campaigns)."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """A small text progress bar on a stream (default stderr), redrawn in place at most every
    `min_interval_s`; `close()` ends the line. Without a terminal it prints a line every 10 %."""

    def __init__(self, label: str = "", stream=None, width: int = 40,
                 min_interval_s: float = 0.2) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.min_interval_s = min_interval_s
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_decile = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._drawn = False
        self.k = 0
        self.n = 0

    def __call__(self, k: int, n: int) -> None:
        self.update(k, n)

    def update(self, k: int, n: int) -> None:
        self.k, self.n = k, n
        now = time.monotonic()
        frac = 0.0 if n <= 0 else min(1.0, max(0.0, k / n))
        if self._tty:
            if now - self._last_draw < self.min_interval_s and k < n:
                return
            self._last_draw = now
            self.stream.write("\r" + self._text(frac, now))
            self.stream.flush()
            self._drawn = True
        else:
            dec = int(frac * 10)
            if dec > self._last_decile:
                self._last_decile = dec
                self.stream.write(self._text(frac, now) + "\n")
                self.stream.flush()

    def _text(self, frac: float, now: float) -> str:
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        el = now - self.t0
        eta = (el / frac - el) if frac > 1e-9 else float("nan")
        eta_s = f"{eta:6.0f} s" if eta == eta else "     ? s"
        return (f"{self.label} [{bar}] {100 * frac:5.1f} % {self.k}/{self.n} "
                f"{el:6.0f} s elapsed, eta {eta_s}")

    def close(self) -> None:
        if self._tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
