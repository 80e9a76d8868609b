# SPDX-License-Identifier: Apache-2.0
"""The node, as its own process over DDS, publishes exactly the core's Tick on the same inputs."""

import numpy as np
import pinocchio as pin
import pytest
import yaml
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ffm_dynamics.core import DynamicsCore, load_robot, state_from_ros
from helpers.node_driver import CONFIG, PROBE_Q, PROBE_V, NodeDriver
from helpers.robot_io import joint_state, odometry, random_states

# Same computation on the same inputs in two processes: only float64 serialisation
# (lossless) lies between them, so 1e-12 leaves room for nothing but libm differences.
TOL = 1e-12
T0 = 1_800_000_000_000_000_000
DT = 2_000_000  # 2 ms between ticks, as a 500 Hz robot


def _config_core(robot_name=None):
    """The robot (``robot_name`` if given) and thresholds of config/ffm_dynamics.yaml, read
    here from the file."""
    p = yaml.safe_load(CONFIG.read_text())["/**"]["ros__parameters"]
    robot = load_robot(robot_name or p["robot"], base_mass=p["base_mass"], base_com=p["base_com"],
                       base_inertia=p["base_inertia"])
    return robot, DynamicsCore(robot, sigma_c2=p["sigma_c2"], sigma_c3=p["sigma_c3"],
                               lambda_j=p["lambda_j"], hysteresis=p["hysteresis"])


def _matrix(msg):
    return np.asarray(msg.data).reshape(msg.rows, msg.cols)


def _assert_outputs_equal(out, tick):
    c, s, r = out["conditioning"], out["self_motion"], out["reduced_dynamics"]
    for field in ("sigma_g", "sigma_max", "kappa", "sigma_min_j", "lambda_j", "sigma_c2",
                  "sigma_c3"):
        assert getattr(c, field) == pytest.approx(getattr(tick, field), rel=TOL, abs=TOL), field
    assert c.tier == int(tick.tier)
    assert c.ticks_in_tier == tick.ticks_in_tier
    assert list(c.ee_frames) == list(tick.ee_frames)
    np.testing.assert_allclose(c.ee_sigma_block, tick.ee_sigma_block, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(c.ee_sigma_held, tick.ee_sigma_held, rtol=TOL, atol=TOL)
    assert c.limiting_ee == tick.limiting_ee
    assert s.r == tick.r
    for field, value in (("n_hat", tick.n_basis), ("k_hat", tick.k_basis),
                         ("z_a", tick.z_basis), ("mu_k", tick.mu_k_matrix)):
        assert (getattr(s, field).rows, getattr(s, field).cols) == value.shape, field
        np.testing.assert_allclose(_matrix(getattr(s, field)), value, rtol=TOL, atol=TOL,
                                   err_msg=field)
    np.testing.assert_allclose(s.zeta, tick.zetas, rtol=TOL, atol=TOL)
    assert s.frozen == tick.frozen
    assert s.ruler_alignment == pytest.approx(tick.ruler_sigma_min, rel=TOL)
    assert r.mass == pytest.approx(tick.mass, rel=TOL)
    np.testing.assert_allclose([r.v_c.x, r.v_c.y, r.v_c.z], tick.v_c, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(r.nu_e_oplus, tick.nu_e_oplus, rtol=TOL, atol=TOL)
    np.testing.assert_allclose(r.zeta, tick.zetas, rtol=TOL, atol=TOL)
    for field, value in (("gamma", tick.gamma), ("gamma_dot", tick.gamma_ext_dot),
                         ("m_hat", tick.m_hat), ("c_hat", tick.c_hat),
                         ("m_breve", tick.m_breve), ("c_breve", tick.c_breve),
                         ("c_c", tick.c_c)):
        # c_c is zero up to round-off: its entries are sums of terms of c_hat's size that
        # cancel, so they agree between two computations only at c_hat's scale (seen: 3e-11
        # apart for the ur5, c_hat up to 900).
        scale = max(1.0, float(np.abs(tick.c_hat if field == "c_c" else value).max()))
        np.testing.assert_allclose(_matrix(getattr(r, field)), value, rtol=TOL,
                                   atol=TOL * scale, err_msg=field)
    assert r.decoupling_residual == pytest.approx(tick.decoupling_residual, rel=TOL, abs=TOL)
    assert len(r.ee_poses_com) == len(tick.ee_frames)
    for pose, p_ce, r_we in zip(r.ee_poses_com, tick.ee_positions_com, tick.ee_rotations):
        position, orientation = pose.position, pose.orientation
        np.testing.assert_allclose([position.x, position.y, position.z], p_ce, rtol=TOL,
                                   atol=TOL)
        rotation = pin.Quaternion(orientation.w, orientation.x, orientation.y,
                                  orientation.z).toRotationMatrix()
        np.testing.assert_allclose(rotation, r_we, atol=TOL)


def _assert_base_is_the_input(reduced, q, v):
    """The base orientation and rate of the message are those of the base state paired."""
    o = reduced.base_orientation
    np.testing.assert_allclose([o.x, o.y, o.z, o.w], q[3:7] / np.linalg.norm(q[3:7]),
                               rtol=TOL, atol=TOL)
    np.testing.assert_allclose([reduced.w_b.x, reduced.w_b.y, reduced.w_b.z], v[3:6],
                               rtol=TOL, atol=TOL)


def _core_tick(core, driver, k, probe, q, v):
    """The core's tick of the state ``(q, v)`` the node ticked as its ``k``-th, the core first
    brought to the node's history on ``k == 0`` (the node's answers to the ``probe`` state
    ``(q, v)`` of its start-up)."""
    if k == 0:
        for _ in range(driver.probe_ticks()):
            core.step(*probe)
    return core.step(*state_from_ros(q[0:3], q[3:7], v[0:6], q[7:], v[6:]))


def test_outputs_equal_the_core_tick_and_carry_the_joint_state_stamp():
    robot, core = _config_core()
    driver = NodeDriver()
    try:
        for k, (q, v) in enumerate(random_states(robot.model, 25, seed=7)):
            ns = T0 + k * DT
            driver.base(odometry(q, v, ns - DT // 2))
            # Joints permuted and an extra joint: matching is by name.
            msg = joint_state(robot.joint_names, q, v, ns, order=[6, 0, 5, 1, 4, 2, 3],
                              extra=[("panda_finger_joint1", 0.01, 0.0)])
            out = driver.tick(msg)
            tick = _core_tick(core, driver, k, (PROBE_Q, PROBE_V), q, v)
            _assert_outputs_equal(out, tick)
            _assert_base_is_the_input(out["reduced_dynamics"], q, v)
            for o in out.values():
                assert (o.header.stamp.sec, o.header.stamp.nanosec) == divmod(ns, 10**9)
            assert out["conditioning"].header.frame_id == "panda_link0"
            assert out["reduced_dynamics"].header.frame_id == "world"
            assert list(out["self_motion"].joint_names) == list(robot.joint_names)
    finally:
        driver.close()


def test_six_joint_arm_outputs_over_dds():
    """For r = 0, the self-motion matrices go out with no column, everything else as the
    core's tick."""
    robot, core = _config_core("ur5")
    probe_q = np.array([0, 0, 0, 0, 0, 0, 1, 0, -1.5, 1.5, 0, 0.8, 0], dtype=float)
    driver = NodeDriver("-p", "robot:=ur5", probe=(robot.joint_names, probe_q, np.zeros(12)))
    try:
        for k, (q, v) in enumerate(random_states(robot.model, 3, seed=5)):
            ns = T0 + k * DT
            driver.base(odometry(q, v, ns))
            out = driver.tick(joint_state(robot.joint_names, q, v, ns))
            _assert_outputs_equal(out, _core_tick(core, driver, k, (probe_q, np.zeros(12)), q, v))
            s = out["self_motion"]
            assert s.r == 0 and len(s.n_hat.data) == len(s.k_hat.data) == len(s.z_a.data) == 0
            assert list(s.joint_names) == list(robot.joint_names)
            assert out["conditioning"].header.frame_id == robot.base_frame
    finally:
        driver.close()


def test_two_arm_outputs_over_dds():
    """Baxter (m = 2 EEs, n = 14, r = 2) by name: the node answers with the core's tick, the
    EEs in the order of its default ee_frames, in more than one tier (thresholds set between
    the states' sigma_G values, the node given the same)."""
    robot, core = _config_core("baxter")
    states = random_states(robot.model, 6, seed=9)
    sigmas = [DynamicsCore(robot, sigma_c2=0.04, sigma_c3=0.01,
                           lambda_j=0.01).step(q, v).sigma_g for q, v in states]
    # Between the path's sigma_G values: some ticks exact, some damped, some frozen.
    low, mid, high = np.quantile(sigmas, [0.2, 0.5, 0.8])
    thresholds = {"sigma_c2": float(high), "sigma_c3": float(mid), "lambda_j": float(low)}
    core.set_thresholds(**thresholds)
    probe_q, probe_v = states[0]
    driver = NodeDriver("-p", "robot:=baxter",
                        *sum((["-p", f"{k}:={v!r}"] for k, v in thresholds.items()), []),
                        probe=(robot.joint_names, probe_q, probe_v))
    tiers = set()
    try:
        for k, (q, v) in enumerate(states):
            ns = T0 + k * DT
            driver.base(odometry(q, v, ns, child=robot.base_frame))
            out = driver.tick(joint_state(robot.joint_names, q, v, ns))
            tick = _core_tick(core, driver, k, (probe_q, probe_v), q, v)
            _assert_outputs_equal(out, tick)
            _assert_base_is_the_input(out["reduced_dynamics"], q, v)
            tiers.add(tick.tier)
        c = out["conditioning"]
        assert list(c.ee_frames) == ["left_gripper", "right_gripper"]
        assert out["self_motion"].r == 2
        assert len(tiers) > 1
    finally:
        driver.close()


def test_remapped_inputs_and_namespace():
    robot, core = _config_core()
    driver = NodeDriver("-r", "__ns:=/robot1", "-r", "joint_states:=/arm/joint_states",
                        "-r", "base_state:=/bus/odom", node_ns="/robot1/ffm_dynamics",
                        joint_topic="/arm/joint_states", base_topic="/bus/odom")
    try:
        q, v = random_states(robot.model, 1, seed=3)[0]
        driver.base(odometry(q, v, T0))
        out = driver.tick(joint_state(robot.joint_names, q, v, T0))
        for _ in range(driver.probe_ticks()):
            core.step(PROBE_Q, PROBE_V)
        _assert_outputs_equal(out, core.step(q, v))
    finally:
        driver.close()


def test_best_effort_publishers_are_served_too():
    robot, _ = _config_core()
    driver = NodeDriver()
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    try:
        joint_pub = driver.listener.publisher("joint_states", JointState, best_effort)
        base_pub = driver.listener.publisher("base_state", Odometry, best_effort)
        driver.listener.wait_for_subscribers(joint_pub)
        driver.listener.wait_for_subscribers(base_pub)
        q, v = random_states(robot.model, 1, seed=11)[0]
        # Best effort may lose the first samples of a new match: resend until answered.
        for attempt in range(40):
            ns = T0 + attempt * DT
            base_pub.publish(odometry(q, v, ns))
            joint_pub.publish(joint_state(robot.joint_names, q, v, ns))
            try:
                driver.listener.spin_until(
                    lambda: any(m.header.stamp.sec == ns // 10**9 and
                                m.header.stamp.nanosec == ns % 10**9
                                for m in driver.outputs("conditioning")), 0.5, "an answer")
                break
            except TimeoutError:
                continue
        else:
            raise AssertionError("no answer to best-effort publishers\n" + driver.process.output)
    finally:
        driver.close()
