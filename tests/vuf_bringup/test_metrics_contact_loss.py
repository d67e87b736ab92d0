"""peak_force_N and samples_out_of_contact, against traces whose answers are counted by hand."""
import numpy as np
import pytest

from vuf_bringup.analysis.metrics import compute_metrics


def test_counts_samples_at_or_below_zero_after_first_touch_and_the_peak():
    t = np.arange(11) * 0.1
    #             0    1    2    3    4    5    6     7    8    9   10
    f = np.array([0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 3.0, -0.5, 4.0, 0.0, 5.0])
    force = compute_metrics({"t": t, "force": f}, 2.0)["force"]
    assert force["samples_out_of_contact"] == 3  # samples 5, 7 and 9; the three before touch do not count
    assert force["peak_force_N"] == 5.0


def test_never_touching_has_no_contact_loss_count():
    t = np.arange(5) * 0.1
    force = compute_metrics({"t": t, "force": np.array([0.0, -0.2, 0.0, -0.1, 0.0])}, 5.0)["force"]
    assert force["samples_out_of_contact"] is None
    assert force["peak_force_N"] == 0.0


def test_a_run_that_keeps_contact_counts_zero():
    t = np.arange(6) * 0.1
    force = compute_metrics({"t": t, "force": np.array([0.0, 0.5, 1.0, 4.0, 2.0, 1.5])}, 2.0)["force"]
    assert force["samples_out_of_contact"] == 0 and force["peak_force_N"] == 4.0


def test_contact_dip_is_the_fall_below_the_running_maximum_before_f_r():
    """DESIGN §10's smooth contact, on hand-made traces: a rise with a 0.5 N dip, a monotone rise,
    and a dip after f_r was reached (not counted: the rise had ended)."""
    t = np.arange(8) * 0.002
    for force, dip in (([0, 1, 3, 2.5, 4, 5, 5, 5], 0.5), ([0, 1, 2, 3, 4, 5, 5, 5], 0.0),
                       ([0, 2, 5, 4, 5, 3, 5, 5], 0.0)):
        m = compute_metrics({"t": t, "force": np.array(force, dtype=float)}, 5.0)
        assert m["force"]["contact_dip_N"] == pytest.approx(dip)
    never = compute_metrics({"t": t, "force": np.zeros(8)}, 5.0)
    assert never["force"]["contact_dip_N"] is None
