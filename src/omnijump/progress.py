"""Progress of long work on stdout: done/total, rate and ETA."""

from __future__ import annotations

import time


class Progress:
    """A status line on stdout, rewritten in place: done/total, rate and ETA."""

    def __init__(self, total: int, unit: str, enabled: bool = True, initial: int = 0) -> None:
        # ``initial``: units already done before this run (a resumed job); the rate and ETA
        # count only the work done since the start.
        self.total, self.unit, self.enabled, self.initial = total, unit, enabled, initial
        self.started = time.perf_counter()

    def step(self, done: int) -> None:
        if not self.enabled:
            return
        rate = (done - self.initial) / max(time.perf_counter() - self.started, 1e-9)
        # No rate before the first unit of this run is done: say so rather than "ETA inf".
        eta = f"{(self.total - done) / rate:.0f} s" if rate > 0 else "--"
        print(
            f"\r  {done}/{self.total} {self.unit}, {rate:.2f}/s, ETA {eta}",
            end="",
            flush=True,
        )

    def close(self) -> None:
        if self.enabled:
            print()
