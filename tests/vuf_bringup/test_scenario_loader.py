"""Scenario files and --set overrides: shipped scenarios load; every bad key or value is
refused with a message naming it and what was expected."""
import pytest

from vuf_bringup import scenario as scenarios


def test_shipped_scenarios_follow_design_defaults():
    assert scenarios.shipped() == ["incline", "plane", "sine"]
    inc = scenarios.load("incline")
    assert inc.environment.surface == "incline" and inc.environment.slope == -0.25714
    # the incline comes toward the tool at 1.8/350 m/s (DESIGN §4)
    assert inc.environment.slope * inc.task.speed == pytest.approx(-1.8 / 350, rel=1e-4)
    sine = scenarios.load("sine")
    assert (sine.environment.amplitude, sine.environment.wavelength, sine.controller.k) == (0.01, 0.2, 40.0)
    for name in scenarios.shipped():
        sc = scenarios.load(name)
        assert (sc.run.duration, sc.run.dt, sc.task.f_r, sc.environment.k_e) == (25.0, 0.002, 5.0, 320.0)
        assert sc.controller.f_r == sc.task.f_r
        assert sc.reference_params().x_start == pytest.approx(sc.environment.x_e - 0.005)


def test_overrides_and_strategy():
    sc = scenarios.load("incline", ["controller.d=350", "environment.k_e=2000", "duration=2"], strategy="constant")
    assert (sc.controller.d, sc.environment.k_e, sc.run.duration, sc.controller.strategy) == (350.0, 2000.0, 2.0, "constant")
    assert sc.steps == 1000
    assert scenarios.load("plane", ["task.f_r=12"]).controller.f_r == 12.0


@pytest.mark.parametrize("override, message", [
    ("environment.stiffness=3", "unknown key 'environment.stiffness'"),
    ("controller.d=-1", "controller.d = -1.0 is out of range"),
    ("controller.d=abc", "controller.d = 'abc': expected double"),
    ("controller.strategy=pid", "controller.strategy = 'pid' is not one of"),
    ("environment.surface=cube", "environment.surface = 'cube' is not one of"),
    ("sensor.seed=1.5", "sensor.seed = 1.5: expected integer"),
    ("plant.environment=1", "unknown key 'plant.environment'"),
    ("bogus=1", "unknown key 'bogus'"),
    ("dt", "expected section.key=value"),
    ("a.b.c=1", "one dot"),
])
def test_bad_values_named(override, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        scenarios.load("plane", [override])


def test_bad_files(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario 'cylinder'"):
        scenarios.load("cylinder")
    bad = tmp_path / "bad.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="expected a mapping at the top level"):
        scenarios.load(str(bad))
    bad.write_text("controller: 3\n")
    with pytest.raises(ValueError, match="section 'controller' must be a mapping"):
        scenarios.load(str(bad))
    with pytest.raises(FileNotFoundError):
        scenarios.load(str(tmp_path / "missing.yaml"))
    bad.write_text("task: {f_r: 5.0}\ncontroller: {f_r: 7.0}\n")
    with pytest.raises(ValueError, match="controller.f_r = 7.0 differs from task.f_r = 5.0"):
        scenarios.load(str(bad))
