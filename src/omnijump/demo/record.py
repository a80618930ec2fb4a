"""What the demo's stages write into: the output folder, its pictures and their timings."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class DemoRecord:
    """The folder the demo writes, the pictures it made (report key -> file name) and the
    wall-clock time of each stage, in the order they ran."""

    out: Path
    images: dict[str, str] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)

    def image(self, key: str, path: Path) -> None:
        self.images[key] = path.name

    @contextmanager
    def timed(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.timings_s[stage] = time.perf_counter() - t0
