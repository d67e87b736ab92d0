"""The committed URDF is current, and what Pinocchio builds from it is the arm of model.py."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from arm_sim_reference import poe_tool_pose
from vuf_arm_sim import urdf as urdf_mod
from vuf_arm_sim.dynamics import ArmDynamics
from vuf_arm_sim.model import DEFAULT_ARM, JOINT_NAMES, LINK_NAMES, TOOL_FRAME, ArmModel, LinkSpec


def test_committed_urdf_is_current():
    assert urdf_mod.load_urdf_text() == urdf_mod.generate_urdf(), \
        "vuf_arm.urdf is stale: run python -m vuf_arm_sim.urdf"
    assert urdf_mod.main(["--check"]) == 0


def test_check_fails_on_a_stale_file(tmp_path, monkeypatch):
    stale = tmp_path / "vuf_arm.urdf"
    stale.write_text(urdf_mod.generate_urdf().replace('mass value="3.0"', 'mass value="3.5"'))
    monkeypatch.setattr(urdf_mod, "committed_urdf_path", lambda: stale)
    assert urdf_mod.main(["--check"]) == 1
    assert urdf_mod.main([]) == 0  # regenerates
    assert urdf_mod.main(["--check"]) == 0


def test_urdf_carries_the_model_numbers():
    root = ET.fromstring(urdf_mod.generate_urdf())
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {link.get("name"): link for link in root.findall("link")}
    for name, link_name, spec, lo, hi in zip(JOINT_NAMES, LINK_NAMES, DEFAULT_ARM.links,
                                             DEFAULT_ARM.lower, DEFAULT_ARM.upper):
        joint = joints[name]
        assert joint.get("type") == "revolute"
        limit = joint.find("limit")
        assert float(limit.get("lower")) == lo and float(limit.get("upper")) == hi
        assert float(limit.get("effort")) == spec.effort_limit
        assert float(limit.get("velocity")) == spec.velocity_limit
        assert tuple(float(v) for v in joint.find("axis").get("xyz").split()) == spec.axis
        inertial = links[link_name].find("inertial")
        assert float(inertial.find("mass").get("value")) == spec.mass
        r, h = spec.radius, spec.length
        assert float(inertial.find("inertia").get("izz")) == pytest.approx(spec.mass * r * r / 2, rel=1e-15)
        assert float(inertial.find("inertia").get("ixx")) == pytest.approx(
            spec.mass * (3 * r * r + h * h) / 12, rel=1e-15)
    assert joints[f"{TOOL_FRAME}_joint"].get("type") == "fixed"


def test_pinocchio_model_matches_model_py():
    dyn = ArmDynamics()
    model = dyn.model
    assert tuple(model.names[1:]) == JOINT_NAMES
    np.testing.assert_array_equal(model.lowerPositionLimit, DEFAULT_ARM.lower)
    np.testing.assert_array_equal(model.upperPositionLimit, DEFAULT_ARM.upper)
    np.testing.assert_array_equal(model.effortLimit, DEFAULT_ARM.effort_limits)
    np.testing.assert_array_equal(model.gravity.linear, DEFAULT_ARM.gravity)
    total = sum(model.inertias[i].mass for i in range(1, model.njoints))
    assert total == pytest.approx(sum(link.mass for link in DEFAULT_ARM.links), rel=1e-15)


def test_tool_pose_equals_product_of_exponentials():
    dyn = ArmDynamics()
    rng = np.random.default_rng(7)
    for q in [np.zeros(6), *rng.uniform(DEFAULT_ARM.lower, DEFAULT_ARM.upper, (50, 6))]:
        p, R = dyn.tool_pose(q)
        p_ref, R_ref = poe_tool_pose(q)
        np.testing.assert_allclose(p, p_ref, atol=1e-14)
        np.testing.assert_allclose(R, R_ref, atol=1e-14)
    # q = 0 stands straight up: the tool tip is at the sum of the link lengths.
    assert dyn.tool_pose(np.zeros(6))[0] == pytest.approx([0.0, 0.0, DEFAULT_ARM.lengths.sum()], abs=1e-15)


def test_generator_follows_a_changed_arm():
    links = list(DEFAULT_ARM.links)
    links[2] = LinkSpec(0.25, 2.0, -45.0, 225.0, (0.0, 1.0, 0.0), 0.05, 100.0, 3.0)
    arm = ArmModel(links=tuple(links))
    dyn = ArmDynamics(arm)
    q = np.array([0.2, -0.4, 1.1, 0.3, -0.7, 0.5])
    np.testing.assert_allclose(dyn.tool_pose(q)[0], poe_tool_pose(q, arm)[0], atol=1e-14)
    assert dyn.model.inertias[3].mass == 2.0
