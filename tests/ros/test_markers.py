# SPDX-License-Identifier: Apache-2.0
"""``~/markers``: the marker numbers against Pinocchio and the core in-process, then the node's
over DDS."""

import numpy as np
import pinocchio as pin
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier, load_robot
from ffm_dynamics.core.robot import example_urdf
from ffm_dynamics.ros.markers import (
    SELF_MOTION_SECONDS,
    TIER_COLOURS,
    SelfMotionPoints,
    build_markers,
)
from helpers.node_driver import PROBE_Q, PROBE_V, NodeDriver
from helpers.robot_io import random_states

# Each marker number is a few products and sums of O(1) float64 terms apart from Pinocchio's
# own: a few ulps, so 1e-12 [m, m/s] leaves nothing but round-off.
TOL = 1e-12


def _robot(name="panda"):
    return load_robot(name, base_mass=100.0, base_com=[0.05, 0.0, 0.0],
                      base_inertia=[10.0, 11.0, 12.0])


# One EE with r = 1, two EEs with r = 2 (baxter), two with r = 3 (tiago_pro, its lift kept).
ROBOTS = ["panda", "baxter", "tiago_pro"]
_ROBOTS = {}


def _loaded(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = _robot(name)
    return _ROBOTS[name]


def _core(robot):
    return DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])


def _by_id(markers):
    return {m.id: m for m in markers.markers}


def _rotation(o):
    return pin.Quaternion(o.w, o.x, o.y, o.z).normalized().toRotationMatrix()


def _position(p):
    return np.array([p.x, p.y, p.z])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name", ROBOTS)
def test_the_com_the_ees_and_v_c_are_where_pinocchio_puts_them_in_the_world(name, seed):
    robot = _loaded(name)
    core = _core(robot)
    (q, v), = random_states(robot.model, 1, seed)
    tick = core.step(q, v)
    markers = _by_id(build_markers(tick, q[0:3], q[3:7], "odom", Time(sec=7)))
    model, data = robot.model, robot.model.createData()
    p_c = pin.centerOfMass(model, data, q, v)
    pin.framesForwardKinematics(model, data, q)
    assert np.allclose(_position(markers[0].pose.position), p_c, rtol=0, atol=TOL)
    assert markers[0].type == Marker.SPHERE
    arrow = markers[1]
    assert arrow.type == Marker.ARROW
    assert np.allclose(_position(arrow.points[0]), p_c, rtol=0, atol=TOL)
    assert np.allclose(_position(arrow.points[1]) - p_c, data.vcom[0], rtol=0, atol=TOL)
    for ee, frame_id in enumerate(robot.ee_frame_ids):
        p_e = data.oMf[frame_id].translation
        assert np.allclose(_position(markers[2 + 2 * ee].pose.position), p_e, rtol=0, atol=TOL)
        assert markers[3 + 2 * ee].type == Marker.TEXT_VIEW_FACING
    assert all(m.header.frame_id == "odom" and m.header.stamp.sec == 7
               for m in markers.values())


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name", ROBOTS)
def test_each_ellipsoid_is_the_image_of_unit_joint_speeds_under_its_block(name, seed):
    """EE i's ellipsoid against Pinocchio: the linear rows of d/dt (p_ei - p_c) in EE axes
    for unit joint speeds, from Pinocchio's frame and CoM Jacobians (base held still: the
    joint columns of Gamma's EE rows, which are J_oplus's)."""
    robot = _loaded(name)
    model = robot.model
    (q, v), = random_states(model, 1, seed)
    tick = _core(robot).step(q, v)
    markers = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time()))
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    j_com = pin.jacobianCenterOfMass(model, data, q)
    for ee, frame_id in enumerate(robot.ee_frame_ids):
        ellipsoid = markers[2 + 2 * ee]
        j_e = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        # World-axis velocity of p_ei - p_c per unit joint speed, the base held.
        a = (j_e - j_com)[:, 6:]
        axes = _rotation(ellipsoid.pose.orientation)
        radii = np.array([ellipsoid.scale.x, ellipsoid.scale.y, ellipsoid.scale.z]) / 2.0
        # The ellipsoid {A qdot : |qdot| <= 1} in world axes is {x : x^T (A A^T)^-1 x <= 1}:
        # its shape matrix A A^T is axes diag(radii^2) axes^T. Pinocchio's Jacobians against
        # the core's: O(1) entries, round-off of a few ulps times n.
        np.testing.assert_allclose(axes.dot(np.diag(radii ** 2)).dot(axes.T), a.dot(a.T),
                                   rtol=0, atol=1e-11)
        # Each axis is stretched by its radius: |A^T axis_i| = radius_i.
        np.testing.assert_allclose(np.linalg.norm(a.T.dot(axes), axis=0), radii, rtol=0,
                                   atol=1e-11)
        assert np.isclose(np.linalg.det(axes), 1.0)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("name", ROBOTS)
def test_the_self_motion_arrows_are_where_the_arm_goes_fastest_under_each_basis_vector(
        name, seed):
    """Arrow k starts at the origin of an arm joint (Pinocchio's forward kinematics) and
    points along d/dt of that origin under K_hat[:, k]: central differences through
    pin.integrate(q, +-h K_hat[:, k]), whose error (h^2 times the third derivative, ~1e-10
    m/s) sets the tolerance; no other joint origin moves faster (by the same differences,
    with that tolerance). One arrow per basis vector, at most three."""
    robot = _loaded(name)
    model = robot.model
    (q, v), = random_states(model, 1, seed)
    tick = _core(robot).step(q, v)
    points = SelfMotionPoints(robot).motion(q, tick.k_basis)
    markers = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time(), points))
    m = robot.m
    arrows = [markers[i] for i in sorted(markers) if i >= 2 + 2 * m]
    assert len(arrows) == len(points) == min(robot.r, 3)
    data = model.createData()

    def origins(config):
        pin.forwardKinematics(model, data, config)
        return np.array([data.oMi[j].translation for j in range(2, model.njoints)])
    h = 1e-5
    for k, (arrow, (joint, _, _)) in enumerate(zip(arrows, points)):
        step = h * tick.k_basis[:, k]
        velocities = (origins(pin.integrate(model, q, step))
                      - origins(pin.integrate(model, q, -step))) / (2 * h)
        index = model.getJointId(joint) - 2
        assert np.allclose(_position(arrow.points[0]), origins(q)[index], rtol=0, atol=TOL)
        drawn = (_position(arrow.points[1]) - _position(arrow.points[0])) / SELF_MOTION_SECONDS
        assert np.allclose(drawn, velocities[index], rtol=0, atol=1e-8)
        assert np.linalg.norm(velocities, axis=1).max() <= np.linalg.norm(drawn) + 1e-8
        assert np.linalg.norm(drawn) > 1e-3  # the arm does move under the self-motion


@pytest.mark.parametrize("name", ["panda", "baxter"])
def test_the_colour_follows_the_tier(name):
    robot = _loaded(name)
    core = _core(robot)
    (q, v), = random_states(robot.model, 1, 4) if name != "panda" else [(PROBE_Q, PROBE_V)]
    sigma = core.step(q, v).sigma_g
    seen = {}
    # Thresholds around the same sigma_G give each tier in turn (frozen needs an earlier tick).
    for sigma_c2, sigma_c3 in ((sigma / 2, sigma / 4), (2 * sigma, sigma / 2),
                               (3 * sigma, 2 * sigma)):
        core.set_thresholds(sigma_c2=sigma_c2, sigma_c3=sigma_c3)
        tick = core.step(q, v)
        markers = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time()))
        colours = {(c.r, c.g, c.b, c.a) for c in
                   (markers[2 + 2 * ee].color for ee in range(robot.m))}
        assert len(colours) == 1  # one tier for the whole robot
        seen[tick.tier] = colours.pop()
        # The tier is written above the limiting EE, each EE's held sigma with several.
        assert tick.tier.name in markers[3 + 2 * tick.limiting_ee].text
        if robot.m > 1:
            for ee, frame in enumerate(robot.ee_frames):
                assert f"{frame} held {tick.ee_sigma_held[ee]:.4g}" in markers[3 + 2 * ee].text
    assert seen == {tier: pytest.approx(rgba) for tier, rgba in TIER_COLOURS.items()}
    assert set(seen) == set(Tier)


def test_the_node_publishes_the_markers_of_its_tick():
    driver = NodeDriver("-p", "markers_rate:=50.0")
    try:
        driver.listener.subscribe("/ffm_dynamics/markers", MarkerArray)
        arrays = driver.listener.wait_for("/ffm_dynamics/markers", timeout=30.0)
    finally:
        driver.close()
    markers = _by_id(arrays[-1])
    robot = load_robot("panda", base_mass=100.0, base_com=[0.0, 0.0, 0.0],
                       base_inertia=[10.0, 10.0, 10.0])  # as config/ffm_dynamics.yaml
    data = robot.model.createData()
    p_c = pin.centerOfMass(robot.model, data, PROBE_Q)
    pin.framesForwardKinematics(robot.model, data, PROBE_Q)
    # The node ran the probe state: its markers sit where Pinocchio puts CoM and EE (1e-12:
    # the same float64 computation in another process, serialised losslessly).
    assert np.allclose(_position(markers[0].pose.position), p_c, rtol=0, atol=TOL)
    assert np.allclose(_position(markers[2].pose.position),
                       data.oMf[robot.ee_frame_id].translation, rtol=0, atol=TOL)
    assert {m.header.frame_id for m in markers.values()} == {"world"}
    assert markers[2].color.g == pytest.approx(TIER_COLOURS[Tier.EXACT][1])



def test_a_continuous_joint_s_markers_are_those_of_its_revolute_twin():
    """panda_joint5 made continuous: the core's q carries its angle, the self-motion points
    convert it to Pinocchio's (cos, sin); every marker equals the revolute panda's (same
    kinematics and inertias: round-off of cos/sin, 1e-12)."""
    text = example_urdf("panda").read_text().replace(
        '<joint name="panda_joint5" type="revolute">',
        '<joint name="panda_joint5" type="continuous">')
    continuous = load_robot(urdf_string=text, ee_frames=["panda_hand_tcp"],
                            locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                            base_mass=100.0, base_com=[0.05, 0.0, 0.0],
                            base_inertia=[10.0, 11.0, 12.0])
    revolute = _loaded("panda")
    assert continuous.continuous_joints == (4,)
    (q, v), = random_states(revolute.model, 1, 3)
    arrays = []
    for robot in (continuous, revolute):
        tick = _core(robot).step(q, v)
        points = SelfMotionPoints(robot).motion(q, tick.k_basis)
        arrays.append(build_markers(tick, q[0:3], q[3:7], "world", Time(), points).markers)
    assert [m.id for m in arrays[0]] == [m.id for m in arrays[1]] == [0, 1, 2, 3, 4]
    for a, b in zip(*arrays):
        assert np.allclose(_position(a.pose.position), _position(b.pose.position), atol=TOL)
        assert np.allclose([a.scale.x, a.scale.y, a.scale.z], [b.scale.x, b.scale.y, b.scale.z],
                           rtol=0, atol=TOL)
        for p, r in zip(a.points, b.points):
            assert np.allclose(_position(p), _position(r), rtol=0, atol=TOL)
