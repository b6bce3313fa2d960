"""Progress on stderr for long runs: one updating bar on a terminal, and a line
per tenth of the work otherwise (CI logs, pipes)."""
from __future__ import annotations

import sys


class ProgressBar:
    """Shows ``frac`` (0..1) of the work with a caller's text line."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.last_decile = -1
        self.open_line = False

    def show(self, frac: float, line: str) -> None:
        done = frac >= 1.0
        if self.tty:
            bar = "#" * int(30 * min(frac, 1.0))
            self.stream.write(f"\r[{bar:<30}] {line}")
            if done:
                self.stream.write("\n")
        elif int(10 * frac) > self.last_decile:
            self.last_decile = int(10 * frac)
            self.stream.write(line + "\n")
        self.stream.flush()
        self.open_line = self.tty and not done

    def close(self) -> None:
        """End an unfinished bar's line (after Ctrl-C or a failure)."""
        if self.open_line:
            self.stream.write("\n")
            self.stream.flush()
            self.open_line = False
