"""A tiny progress bar for long offline work, drawn only on a terminal.

``Progress`` draws ``label [#####.....]  45%  450/1000  12.3 s left`` on one
line of a stream (stderr by default) when that stream is a TTY, and does
nothing at all otherwise (pipes, files, CI logs, tests), so commands whose
output is parsed stay clean. It redraws at most ``min_interval`` apart,
always draws the final state and ends the line on :meth:`close`.

It is also a callback ``bar(done, total)``, the form
``udv_sim_bridge.walk_data.training_data(progress=...)`` takes.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any, Callable


class Progress:
    """A one-line progress bar; silent unless ``stream.isatty()`` (and ``enabled``)."""

    def __init__(self, total: float, label: str = "", stream: IO[str] | None = None,
                 width: int = 30, min_interval: float = 0.1, unit: str = "",
                 clock: Callable[[], float] = time.monotonic, enabled: bool = True) -> None:
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        try:
            self.enabled = enabled and (bool(isatty()) if callable(isatty) else False)
        except (ValueError, OSError):  # a closed stream
            self.enabled = False
        self.total = max(float(total), 0.0)
        self.label = label
        self.width = width
        self.unit = unit
        self.min_interval = min_interval
        self.clock = clock
        self.done = 0.0
        self.t0 = clock()
        self._last_draw = -float("inf")
        self._drawn_done: float | None = None
        self._closed = False

    # -- updates ---------------------------------------------------------------
    def update(self, done: float, total: float | None = None) -> None:
        """Set the amount done (and optionally a new total); redraw if due."""
        if total is not None:
            self.total = max(float(total), 0.0)
        self.done = min(max(float(done), 0.0), self.total) if self.total > 0 else float(done)
        if not self.enabled or self._closed:
            return
        now = self.clock()
        if self.done >= self.total or now - self._last_draw >= self.min_interval:
            self._draw(now)

    def advance(self, n: float = 1.0) -> None:
        """Add ``n`` to the amount done."""
        self.update(self.done + n)

    def __call__(self, done: float, total: float) -> None:
        """The ``progress(done, total)`` callback form."""
        self.update(done, total)

    def close(self) -> None:
        """Draw the final state and end the line (only if anything was drawn)."""
        if self._closed:
            return
        if self.enabled:
            if self._drawn_done != self.done:  # the final state, unless already on screen
                self._draw(self.clock())
            self.stream.write("\n")
            self.stream.flush()
        self._closed = True

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- drawing ---------------------------------------------------------------
    def text(self, now: float | None = None) -> str:
        """The bar as it would be drawn now."""
        now = self.clock() if now is None else now
        frac = self.done / self.total if self.total > 0 else 1.0
        fill = int(round(frac * self.width))
        bar = "#" * fill + "." * (self.width - fill)
        elapsed = now - self.t0
        if frac >= 1.0:
            tail = f"{elapsed:.1f} s"
        elif frac > 0 and elapsed > 0:
            tail = f"{elapsed * (1.0 - frac) / frac:.1f} s left"
        else:
            tail = ""
        count = f"{_num(self.done)}/{_num(self.total)}{self.unit}"
        return f"{self.label} [{bar}] {frac * 100:3.0f}%  {count}  {tail}".rstrip()

    def _draw(self, now: float) -> None:
        line = self.text(now)
        pad = " " * max(0, getattr(self, "_last_len", 0) - len(line))
        self.stream.write("\r" + line + pad)
        self.stream.flush()
        self._last_len = len(line)
        self._last_draw = now
        self._drawn_done = self.done


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:.1f}"


def progress(total: float, label: str = "", stream: IO[str] | None = None, **kw: Any) -> Progress:
    """A :class:`Progress` on ``stream`` (stderr by default)."""
    return Progress(total, label, stream, **kw)
