"""The latency histogram against the exact order statistics of the same samples (to the bin width)."""
import math
from fractions import Fraction

import numpy as np
import pytest

from vuf_arm_sim.latency import BIN_S, LatencyHistogram


def test_percentiles_match_numpy_to_the_bin_width():
    rng = np.random.default_rng(7)
    samples = rng.lognormal(mean=np.log(7e-4), sigma=0.6, size=20_000)
    hist = LatencyHistogram()
    for s in samples:
        hist.add(float(s))
    ordered = np.sort(samples)
    for p in ("1", "50", "90", "99", "99.9"):
        rank = math.ceil(Fraction(samples.size) * Fraction(p) / 100)  # exact: no float rounding of n p
        exact = float(ordered[rank - 1])
        p = float(p)
        assert exact <= hist.percentile(p) <= exact + BIN_S, p
    assert hist.samples == samples.size


def test_overflow_empty_and_bad_input():
    hist = LatencyHistogram()
    assert hist.percentile(50) is None and hist.summary_ms()["latency_p50_ms"] == "none"
    hist.add(0.5)  # beyond the 100 ms range
    assert math.isinf(hist.percentile(99))
    with pytest.raises(ValueError, match="negative"):
        hist.add(-1e-6)
    with pytest.raises(ValueError, match="0..100"):
        hist.percentile(101)
