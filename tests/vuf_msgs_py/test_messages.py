"""Message builders: stamps are exact integers, quaternions agree with scipy."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vuf_msgs_py import messages


def test_stamp_round_trip_exact():
    period = messages.dt_ns(0.002)
    assert period == 2_000_000
    for k in (0, 1, 499, 500, 12_500, 10**7 + 3):
        t_ns = k * period
        assert messages.stamp_ns(messages.to_stamp(t_ns)) == t_ns


def test_dt_must_be_whole_nanoseconds():
    with pytest.raises(ValueError, match="whole number of nanoseconds"):
        messages.dt_ns(1e-10)
    with pytest.raises(ValueError):
        messages.dt_ns(-0.002)


def test_quaternion_matches_scipy():
    rng = np.random.default_rng(7)
    for r in Rotation.random(500, random_state=rng):
        x, y, z, w = messages.quaternion_from_matrix(r.as_matrix())
        ref = r.as_quat()  # (x, y, z, w)
        ref = ref if ref[3] >= 0 else -ref
        assert np.allclose([x, y, z, w], ref, atol=1e-12)
    # the 180-degree branches
    for m in (np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        q = messages.quaternion_from_matrix(m)
        assert np.allclose(Rotation.from_quat(q).as_matrix(), m, atol=1e-12)
