"""A small dependency-free progress bar on stderr, for ``hexpath replay`` and ``hexpath batch``."""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """One self-rewriting status line: ``label [#####.....] 12/40 3.1/s ETA 9s`` (or, when the total
    is unknown, ``label 12 done 3.1/s``), plus optional extra text (e.g. failures).

    Drawn only when ``enabled`` (default: ``stream`` is a terminal), redrawn at most every
    ``min_interval_s`` except for the last update. ``clock`` is injectable for tests.
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        width: int = 24,
        min_interval_s: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label = label
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.enabled = _is_tty(self.stream) if enabled is None else enabled
        self.width = width
        self.min_interval_s = min_interval_s
        self._clock = clock
        self._t0 = clock()
        self._last_draw: float | None = None
        self._drawn = 0
        self.done = 0

    def update(self, done: int, total: int | None = None, extra: str = "") -> None:
        """Record ``done`` items (of ``total`` when it becomes known) and redraw if due."""
        self.done = done
        if total is not None:
            self.total = total
        if not self.enabled:
            return
        now = self._clock()
        final = self.total is not None and done >= self.total
        if not final and self._last_draw is not None and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        self._draw(self.render(now, extra))

    def render(self, now: float | None = None, extra: str = "") -> str:
        """The status line for the current state (no carriage return)."""
        elapsed = max((self._clock() if now is None else now) - self._t0, 1e-9)
        rate = self.done / elapsed
        if self.total:
            frac = min(self.done / self.total, 1.0)
            filled = int(round(frac * self.width))
            bar = "#" * filled + "." * (self.width - filled)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            eta_text = f"ETA {_duration(eta)}" if self.done < self.total else f"in {_duration(elapsed)}"
            line = f"{self.label} [{bar}] {self.done}/{self.total} {rate:.1f}/s {eta_text}"
        else:
            line = f"{self.label} {self.done} done {rate:.1f}/s"
        return f"{line} {extra}".rstrip()

    def _draw(self, line: str) -> None:
        pad = " " * max(self._drawn - len(line), 0)
        self.stream.write("\r" + line + pad)
        self.stream.flush()
        self._drawn = len(line)

    def close(self) -> None:
        """End the line (if anything was drawn) so that later output starts on a fresh line."""
        if self.enabled and self._drawn:
            self._draw(self.render())
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = 0

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_tty(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _duration(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes}m{seconds:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"
