"""vuf map on a sweep shaped like docs/robustness.md's: 3 strategies x log-spaced k_e x f_r on
three surfaces, metric expressions, one PNG per (scenario, metric), strategies side by side."""
import json

import numpy as np
import pytest
from matplotlib.image import imread

from vuf_bringup.cli import main
from vuf_bringup.sweep import grid as grids

STRATEGIES = ("vuf_mraic", "constant", "ftsmc")
SURFACES = ("plane", "incline", "sine")


def _sweep(folder, surfaces=SURFACES):
    """sweep.json records with known metrics (value = a function of the grid point), one failed run."""
    k_es = [float(v) for v in grids.parse_grid(["k=log:100:30000:6"])[0][1]]
    f_rs = [1.0, 5.0, 10.0, 20.0]
    records, truth = [], {}
    for s_i, surface in enumerate(surfaces):
        for k_i, k_e in enumerate(k_es):
            for f_i, f_r in enumerate(f_rs):
                for st_i, strategy in enumerate(STRATEGIES):
                    ss = -(s_i + 1) * (k_i + 1) * (f_i + 1) * (st_i + 1) / 100.0  # negative: abs() matters
                    failed = (surface, k_i, f_i, strategy) == ("sine", 5, 3, "ftsmc")
                    records.append({
                        "run": f"{s_i}{k_i}{f_i}{st_i}", "status": "failed" if failed else "ok", "scenario": surface,
                        "grid": {"scenario": surface, "environment.k_e": k_e, "task.f_r": f_r,
                                 "controller.strategy": strategy},
                        "resolved": {"controller": {"strategy": strategy}},
                        "metrics": None if failed else {"force": {"steady_state_error_N": ss, "peak_force_N": f_r * 2}},
                        "error": "KilledWorker: died" if failed else None})
                    if not failed:
                        truth.setdefault((surface, strategy), []).append(abs(ss))
    (folder / "sweep.json").write_text(json.dumps(records))
    return truth


def test_one_png_per_scenario_and_metric_with_the_worst_cell_per_strategy(tmp_path, capsys):
    truth = _sweep(tmp_path)
    assert main(["map", str(tmp_path), "--axes", "environment.k_e,task.f_r",
                 "--metrics", "abs(steady_state_error_N),peak_force_N"]) == 0
    printed = capsys.readouterr().out.split()
    pngs = sorted(p.rsplit("/", 1)[-1] for p in printed if p.endswith(".png"))
    assert pngs == sorted(f"{s}-{m}.png" for s in SURFACES
                          for m in ("abs-force.steady_state_error_N", "force.peak_force_N"))
    image = imread(tmp_path / "maps" / "plane-abs-force.steady_state_error_N.png")
    assert image.shape[1] > 2.5 * image.shape[0]  # three panels side by side
    index = (tmp_path / "maps" / "maps.md").read_text()
    for surface in SURFACES:
        section = index.split(f"## {surface}: |force.steady_state_error_N|")[1].split("##")[0]
        for strategy in STRATEGIES:
            assert f"| {strategy} | {max(truth[surface, strategy]):.4g} |" in section
    # the failed run is not a value: sine/ftsmc's worst is the largest of the others
    assert max(truth["sine", "ftsmc"]) < 3 * 6 * 4 * 3 / 100.0


def test_default_axes_and_metrics_and_bad_requests(tmp_path, capsys):
    _sweep(tmp_path, surfaces=("plane",))
    assert main(["map", str(tmp_path)]) == 0  # the two keys besides scenario and strategy; the metrics it has
    out = capsys.readouterr().out
    assert "plane-abs-force.steady_state_error_N.png" in out and "plane-force.peak_force_N.png" in out
    assert "rms_error_N" not in out  # not in these runs' metrics
    assert main(["map", str(tmp_path), "--metrics", "settling_time_s"]) == 2
    assert "no such metric" in capsys.readouterr().err
    assert main(["map", str(tmp_path / "nowhere")]) == 2
    assert "sweep.json not found" in capsys.readouterr().err


@pytest.mark.parametrize("key,values", [("environment.k_e", "log:100:30000:6")])
def test_log_spaced_grid_values_are_detected_as_log(key, values):
    from vuf_bringup.sweep.maps import spacing

    parsed = [float(v) for v in grids.parse_grid([f"{key}={values}"])[0][1]]
    assert spacing(parsed) == "log"
    assert np.allclose(np.diff(np.log(parsed)), np.log(300) / 5, rtol=1e-3)
