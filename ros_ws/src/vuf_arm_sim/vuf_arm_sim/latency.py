"""Published state → torque received latency, as arm_sim sees it in real-time mode.

A fixed histogram (10 µs bins up to 100 ms, one overflow bin): O(1) per sample and constant
memory over any run length, percentiles exact to the bin width.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Dict, List, Optional

BIN_S = 1e-5
BINS = 10_000  # 100 ms; slower answers land in the overflow bin


class LatencyHistogram:
    def __init__(self) -> None:
        self.counts: List[int] = [0] * (BINS + 1)
        self.samples = 0

    def add(self, seconds: float) -> None:
        if seconds < 0.0:
            raise ValueError(f"latency {seconds!r} s is negative: expected a time after the publish")
        self.counts[min(int(seconds / BIN_S), BINS)] += 1
        self.samples += 1

    def percentile(self, p: float) -> Optional[float]:
        """Upper edge (s) of the bin holding the p-th percentile; None without samples,
        inf when it lies in the overflow bin."""
        if not 0.0 <= p <= 100.0:
            raise ValueError(f"percentile {p!r}: expected 0..100")
        if self.samples == 0:
            return None
        rank = max(1, math.ceil(self.samples * Fraction(str(p)) / 100))  # p as written (99.9), not its binary value
        seen = 0
        for i, count in enumerate(self.counts):
            seen += count
            if seen >= rank:
                return float("inf") if i == BINS else (i + 1) * BIN_S
        return float("inf")

    def summary_ms(self) -> Dict[str, object]:
        def ms(p: float) -> object:
            value = self.percentile(p)
            return "none" if value is None else round(value * 1e3, 3)
        return {"latency_p50_ms": ms(50), "latency_p99_ms": ms(99), "latency_samples": self.samples}
