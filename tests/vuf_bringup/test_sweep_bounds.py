"""DESIGN §10's bounds over sweep records: each bound trips alone, at its limit and not below."""
import pytest

from vuf_bringup.sweep.bounds import bounds_table, misses


def _record(surface="plane", f_r=5.0, ss=0.0, rms=0.01, overshoot=0.0, out=0, stops=0, k_e=1000.0,
            strategy="vuf_mraic", status="ok"):
    return {"run": f"r{k_e}-{f_r}", "status": status, "scenario": surface, "error": None if status == "ok" else "boom",
            "grid": {"scenario": surface, "environment.k_e": k_e, "task.f_r": f_r},
            "metrics": None if status != "ok" else {
                "strategy": strategy, "surface": surface, "f_r_N": f_r, "contact_time_s": 0.5, "protective_stops": stops,
                "force": {"steady_state_error_N": ss, "rms_error_N": rms, "overshoot_N": overshoot,
                          "samples_out_of_contact": out}}}


def test_a_run_inside_every_bound_misses_nothing():
    assert misses(_record(ss=-0.05, overshoot=0.5)) == []          # at the limits: 0.05 N, 10 % of 5 N
    assert misses(_record("sine", rms=0.1, ss=0.3)) == []           # the sine is judged by rms, not ss


@pytest.mark.parametrize("kwargs,word", [({"ss": 0.0501}, "ss error +0.050 N"), ({"overshoot": 0.51}, "overshoot 10 %"),
                                         ({"out": 3}, "out of contact 3"), ({"stops": 1}, "protective stops 1"),
                                         ({"surface": "sine", "rms": 0.11}, "rms 0.110 N"),
                                         ({"surface": "sine", "rms": None}, "rms n/a")])
def test_each_bound_trips_alone(kwargs, word):
    got = misses(_record(**kwargs))
    assert len(got) == 1 and word in got[0], got


def test_failed_and_untouched_runs_miss():
    assert "failed" in misses(_record(status="failed"))[0]
    r = _record()
    r["metrics"]["contact_time_s"] = None
    assert misses(r) == ["never touched the surface"]


def test_table_counts_per_strategy_scenario_and_stiffness_range():
    records = [_record(k_e=100.0), _record(k_e=10000.0, overshoot=2.0), _record(k_e=30000.0),
               _record(k_e=100.0, strategy="constant", ss=0.2)]
    table = bounds_table(records)
    assert "| vuf_mraic | plane | ≤ 10,000 | 2 | 1 | 10000/5: overshoot 40 % |" in table
    assert "| vuf_mraic | plane | > 10,000 | 1 | 1 | — |" in table
    assert "| constant | plane | ≤ 10,000 | 1 | 0 | 100/5: ss error +0.200 N |" in table
