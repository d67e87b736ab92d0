"""The shipped arms against their sources: the UR5e against UR's DH table (an independent DH
product, never our URDF frames), the Table 2 arm against the paper's rows, the committed URDFs
current, and an unknown arm name refused with the known ones."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from vuf_description import ARM_NAMES, arm, urdf_text
from vuf_description import kong_huang, ur5e
from vuf_description import urdf as urdf_mod

# UR's published UR5e table (a, d, alpha, mass, centre of mass in DH frame i), typed in from the
# page cited in ur5e.py, not read from the module under test.
UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
UR5E_MASS = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
UR5E_COM = ((0, -0.02561, 0.00193), (0.2125, 0, 0.11336), (0.15, 0.0, 0.0265),
            (0, -0.0018, 0.01634), (0, 0.0018, 0.01634), (0, 0, -0.001159))


def dh_frames(q):
    """Standard DH: T_i = T_(i-1) Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); returns T_1..T_6."""
    T, out = np.eye(4), []
    for qi, a, d, al in zip(q, UR5E_A, UR5E_D, UR5E_ALPHA):
        ct, st, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])
        out.append(T)
    return out


def pinocchio(name):
    model = pin.buildModelFromXML(urdf_text(name))
    return model, model.createData()


def test_ur5e_urdf_tool_pose_is_the_dh_product():
    model, data = pinocchio("ur5e")
    tool = model.getFrameId("tool0")
    rng = np.random.default_rng(11)
    for q in rng.uniform(-2 * math.pi, 2 * math.pi, (200, 6)):
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, dh_frames(q)[-1], atol=1e-14)


def test_ur5e_masses_and_centres_of_mass_are_urs():
    model, data = pinocchio("ur5e")
    rng = np.random.default_rng(12)
    for q in rng.uniform(-math.pi, math.pi, (20, 6)):
        pin.forwardKinematics(model, data, q)
        for i, T in enumerate(dh_frames(q)):
            inertia = model.inertias[i + 1]
            assert inertia.mass == UR5E_MASS[i]
            c_world = data.oMi[i + 1].act(inertia.lever)
            np.testing.assert_allclose(c_world, T[:3, :3] @ np.array(UR5E_COM[i]) + T[:3, 3], atol=1e-14)
            assert np.linalg.eigvalsh(inertia.inertia).min() > 0.0  # ours, but physical


def test_ur5e_limits_are_the_published_ones():
    model, _ = pinocchio("ur5e")
    np.testing.assert_array_equal(model.lowerPositionLimit, [-2 * math.pi] * 6)
    np.testing.assert_array_equal(model.upperPositionLimit, [2 * math.pi] * 6)
    np.testing.assert_allclose(model.velocityLimit, [math.radians(180.0)] * 6, rtol=1e-15)
    np.testing.assert_array_equal(model.effortLimit, [150, 150, 150, 28, 28, 28])


def test_table2_arm_carries_the_paper_rows():
    model, data = pinocchio("kong_huang")
    lengths = (0.28, 0.34, 0.21, 0.30, 0.15, 0.21)
    masses = (3.0, 1.7, 2.5, 0.9, 1.0, 2.5)
    ranges = ((-160, 160), (-225, 45), (-45, 225), (-110, 170), (-100, 100), (-266, 266))
    assert [model.inertias[i].mass for i in range(1, 7)] == list(masses)
    np.testing.assert_allclose(model.lowerPositionLimit, np.deg2rad([r[0] for r in ranges]), rtol=1e-15)
    np.testing.assert_allclose(model.upperPositionLimit, np.deg2rad([r[1] for r in ranges]), rtol=1e-15)
    pin.framesForwardKinematics(model, data, np.zeros(6))  # q = 0 stands straight up
    np.testing.assert_allclose(data.oMf[model.getFrameId("tool0")].translation, [0, 0, sum(lengths)], atol=1e-15)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_committed_urdf_is_current_and_names_its_source(name):
    assert urdf_text(name) == urdf_mod.generate_urdf(arm(name)), "stale: run python -m vuf_description.urdf"
    root = ET.fromstring(urdf_text(name))
    assert root.get("name") == name
    assert [j.get("name") for j in root.findall("joint") if j.get("type") == "revolute"] == \
        ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
    assert arm(name).source in urdf_text(name)
    assert urdf_mod.main(["--check"]) == 0


def test_check_fails_on_a_stale_file(tmp_path, monkeypatch):
    for name in ARM_NAMES:
        (tmp_path / f"{name}.urdf").write_text(urdf_text(name))
    stale = tmp_path / "ur5e.urdf"
    stale.write_text(urdf_text("ur5e").replace('mass value="8.058"', 'mass value="8.5"'))
    monkeypatch.setattr(urdf_mod, "committed_urdf_path", lambda name: tmp_path / f"{name}.urdf")
    assert urdf_mod.main(["--check"]) == 1
    assert urdf_mod.main([]) == 0  # regenerates
    assert urdf_mod.main(["--check"]) == 0


def test_unknown_arm_names_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown arm 'ur10': known arms are kong_huang, ur5e"):
        arm("ur10")
    with pytest.raises(ValueError, match="known arms are"):
        urdf_text("ur10")


def test_the_arms_are_what_plant_arm_offers():
    from vuf_arm_sim.plant import PlantParams

    assert PlantParams().arm == "kong_huang"
    with pytest.raises(ValueError, match=r"plant.arm|arm = 'ur10' is not one of \['kong_huang', 'ur5e'\]"):
        PlantParams(arm="ur10")
    assert kong_huang.ARM is arm("kong_huang") and ur5e.ARM is arm("ur5e")
