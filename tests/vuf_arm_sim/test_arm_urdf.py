"""What Pinocchio builds from each arm's URDF (ArmDynamics) is the arm of vuf_description:
the same numbers, and the tool pose of a product of exponentials of the description's joints."""
from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from arm_sim_reference import poe_tool_pose
from vuf_arm_sim.dynamics import ArmDynamics
from vuf_description import ARM_NAMES, arm as arm_by_name
from vuf_description.kong_huang import TABLE2_LINKS, LinkSpec, table2_arm
from vuf_description.model import JOINT_NAMES, LINK_NAMES, TOOL_FRAME
from vuf_description.urdf import generate_urdf


@pytest.mark.parametrize("name", ARM_NAMES)
def test_urdf_carries_the_description_numbers(name):
    arm = arm_by_name(name)
    root = ET.fromstring(generate_urdf(arm))
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {link.get("name"): link for link in root.findall("link")}
    for joint_name, link_name, joint, body in zip(JOINT_NAMES, LINK_NAMES, arm.joints, arm.bodies):
        element = joints[joint_name]
        assert element.get("type") == "revolute"
        limit = element.find("limit")
        assert float(limit.get("lower")) == joint.lower and float(limit.get("upper")) == joint.upper
        assert float(limit.get("effort")) == joint.effort and float(limit.get("velocity")) == joint.velocity
        assert tuple(float(v) for v in element.find("axis").get("xyz").split()) == joint.axis
        inertial = links[link_name].find("inertial")
        assert float(inertial.find("mass").get("value")) == body.mass
        assert tuple(float(inertial.find("inertia").get(k)) for k in ("ixx", "iyy", "izz")) == body.moments
    assert joints[f"{TOOL_FRAME}_joint"].get("type") == "fixed"


def test_table2_inertias_are_solid_cylinders():
    for link, body in zip(TABLE2_LINKS, arm_by_name("kong_huang").bodies):
        r, h = link.radius, link.length
        assert body.moments[2] == pytest.approx(link.mass * r * r / 2, rel=1e-15)
        assert body.moments[0] == pytest.approx(link.mass * (3 * r * r + h * h) / 12, rel=1e-15)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_pinocchio_model_matches_the_description(name):
    arm = arm_by_name(name)
    model = ArmDynamics(arm).model
    assert tuple(model.names[1:]) == JOINT_NAMES
    np.testing.assert_array_equal(model.lowerPositionLimit, arm.lower)
    np.testing.assert_array_equal(model.upperPositionLimit, arm.upper)
    np.testing.assert_array_equal(model.effortLimit, arm.effort_limits)
    np.testing.assert_array_equal(model.velocityLimit, arm.velocity_limits)
    np.testing.assert_array_equal(model.gravity.linear, arm.gravity)
    total = sum(model.inertias[i].mass for i in range(1, model.njoints))
    assert total == pytest.approx(arm.masses.sum(), rel=1e-15)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_tool_pose_equals_product_of_exponentials(name):
    arm = arm_by_name(name)
    dyn = ArmDynamics(arm)
    rng = np.random.default_rng(7)
    for q in [np.zeros(6), *rng.uniform(arm.lower, arm.upper, (50, 6))]:
        p, R = dyn.tool_pose(q)
        p_ref, R_ref = poe_tool_pose(q, arm)
        np.testing.assert_allclose(p, p_ref, atol=1e-14)
        np.testing.assert_allclose(R, R_ref, atol=1e-14)


def test_generator_follows_a_changed_arm():
    links = list(TABLE2_LINKS)
    links[2] = LinkSpec(0.25, 2.0, -45.0, 225.0, (0.0, 1.0, 0.0), 0.05, 100.0, 3.0)
    arm = table2_arm(tuple(links))
    dyn = ArmDynamics(arm)
    q = np.array([0.2, -0.4, 1.1, 0.3, -0.7, 0.5])
    np.testing.assert_allclose(dyn.tool_pose(q)[0], poe_tool_pose(q, arm)[0], atol=1e-14)
    assert dyn.model.inertias[3].mass == 2.0
    assert dataclasses.replace(arm, name="x").joints == arm.joints
