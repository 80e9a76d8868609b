# SPDX-License-Identifier: Apache-2.0
"""``~/markers``: the marker numbers against Pinocchio and the core in-process, then the node's
over DDS."""

import numpy as np
import pinocchio as pin
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier, load_robot
from ffm_dynamics.ros.markers import SELF_MOTION_SECONDS, TIER_COLOURS, Elbow, build_markers
from helpers.node_driver import PROBE_Q, PROBE_V, NodeDriver
from helpers.robot_io import random_states

# Each marker number is a few products and sums of O(1) float64 terms apart from Pinocchio's
# own: a few ulps, so 1e-12 [m, m/s] leaves nothing but round-off.
TOL = 1e-12


def _robot():
    return load_robot("panda", base_mass=100.0, base_com=[0.05, 0.0, 0.0],
                      base_inertia=[10.0, 11.0, 12.0])


def _by_id(markers):
    return {m.id: m for m in markers.markers}


def _rotation(o):
    return pin.Quaternion(o.w, o.x, o.y, o.z).normalized().toRotationMatrix()


def _position(p):
    return np.array([p.x, p.y, p.z])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_com_the_ee_and_v_c_are_where_pinocchio_puts_them_in_the_world(seed):
    robot = _robot()
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])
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
    p_e = data.oMf[robot.ee_frame_id].translation
    assert np.allclose(_position(markers[2].pose.position), p_e, rtol=0, atol=TOL)
    assert all(m.header.frame_id == "odom" and m.header.stamp.sec == 7
               for m in markers.values())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_ellipsoid_is_the_image_of_unit_joint_speeds_under_j_oplus(seed):
    robot = _robot()
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])
    (q, v), = random_states(robot.model, 1, seed)
    tick = core.step(q, v)
    ellipsoid = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time()))[2]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    r_we = data.oMf[robot.ee_frame_id].rotation
    axes = _rotation(ellipsoid.pose.orientation)
    radii = np.array([ellipsoid.scale.x, ellipsoid.scale.y, ellipsoid.scale.z]) / 2.0
    # The ellipsoid {J_lin qdot : |qdot| <= 1} in world axes is {x : x^T (A A^T)^-1 x <= 1},
    # A = R_we J_lin: its shape matrix A A^T is axes diag(radii^2) axes^T.
    a = r_we.dot(tick.j_oplus[:3])
    np.testing.assert_allclose(axes.dot(np.diag(radii ** 2)).dot(axes.T), a.dot(a.T),
                               rtol=0, atol=TOL)
    # Each axis is stretched by its radius: |A^T axis_i| = radius_i.
    np.testing.assert_allclose(np.linalg.norm(a.T.dot(axes), axis=0), radii, rtol=0, atol=TOL)
    assert np.isclose(np.linalg.det(axes), 1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_self_motion_arrow_is_where_the_elbow_goes_under_k_hat(seed):
    """The arrow starts at the elbow joint's origin (Pinocchio's forward kinematics) and
    points along d/dt of that origin under k_hat: a central difference through
    pin.integrate(q, +-h k_hat), whose error (h^2 times the third derivative, ~1e-10 m/s)
    sets the tolerance."""
    robot = _robot()
    model = robot.model
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])
    (q, v), = random_states(model, 1, seed)
    tick = core.step(q, v)
    elbow = Elbow(model)
    markers = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time(),
                                   elbow.motion(q, tick.k_hat)))
    arrow = markers[4]
    data = model.createData()

    def origin(config):
        pin.forwardKinematics(model, data, config)
        return data.oMi[elbow.joint_id].translation.copy()
    h = 1e-5
    velocity = (origin(pin.integrate(model, q, h * tick.k_hat))
                - origin(pin.integrate(model, q, -h * tick.k_hat))) / (2 * h)
    assert model.names[elbow.joint_id] == "panda_joint4"
    assert np.allclose(_position(arrow.points[0]), origin(q), rtol=0, atol=TOL)
    drawn = (_position(arrow.points[1]) - _position(arrow.points[0])) / SELF_MOTION_SECONDS
    assert np.allclose(drawn, velocity, rtol=0, atol=1e-8)
    assert np.linalg.norm(velocity) > 1e-3  # the elbow does move under the self-motion


def test_a_six_joint_arm_has_no_self_motion_arrow():
    robot = load_robot("ur5")
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["ur5"])
    (q, v), = random_states(robot.model, 1, 0)
    tick = core.step(q, v)
    markers = build_markers(tick, q[0:3], q[3:7], "world", Time(),
                            Elbow(robot.model).motion(q, np.zeros(robot.model.nv)))
    assert [m.id for m in markers.markers] == [0, 1, 2, 3]


def test_the_colour_follows_the_tier():
    robot = _robot()
    core = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"])
    q, v = PROBE_Q, PROBE_V
    sigma = core.step(q, v).sigma_g
    seen = {}
    # Thresholds around the same sigma_G give each tier in turn (frozen needs an earlier tick).
    for sigma_c2, sigma_c3 in ((sigma / 2, sigma / 4), (2 * sigma, sigma / 2),
                               (3 * sigma, 2 * sigma)):
        core.set_thresholds(sigma_c2=sigma_c2, sigma_c3=sigma_c3)
        tick = core.step(q, v)
        markers = _by_id(build_markers(tick, q[0:3], q[3:7], "world", Time()))
        colour = markers[2].color
        seen[tick.tier] = (colour.r, colour.g, colour.b, colour.a)
        assert tick.tier.name in markers[3].text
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

