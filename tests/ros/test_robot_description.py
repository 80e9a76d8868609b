# SPDX-License-Identifier: Apache-2.0
"""The model from a ``robot_description`` topic: the intake in-process, the node over DDS."""

import os

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("ffm_dynamics_msgs", reason="needs the built workspace (make build)")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from ffm_dynamics.core import DynamicsCore, load_robot  # noqa: E402
from ffm_dynamics.core.robot import example_urdf  # noqa: E402
from ffm_dynamics.ros.robot_description import ROBOT_DESCRIPTION_QOS  # noqa: E402
from ffm_dynamics.runtime.description_intake import DescriptionIntake, DescriptionStatus  # noqa: E402
from ffm_dynamics_msgs.msg import Conditioning, SelfMotion  # noqa: E402
from helpers.listener import Listener  # noqa: E402
from helpers.node_driver import RELIABLE, dynamics_node_command  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402
from helpers.robot_io import joint_state, odometry  # noqa: E402

XARM7 = example_urdf("xarm7").read_text()


def _xarm7(urdf):
    return load_robot(urdf_string=urdf, ee_frame="link_eef")


def test_the_intake_builds_keeps_rebuilds_and_refuses_with_one_line():
    intake = DescriptionIntake(_xarm7)
    assert intake.waiting
    refused = intake.offer("<robot name='broken'><link name=")
    assert refused.status == DescriptionStatus.REFUSED and refused.model is None
    assert refused.reason and "\n" not in refused.reason and intake.waiting
    assert intake.offer("  ").status == DescriptionStatus.REFUSED
    built = intake.offer(XARM7)
    assert built.status == DescriptionStatus.BUILT and built.model.base_frame == "link_base"
    assert intake.offer(XARM7).status == DescriptionStatus.UNCHANGED
    # A URDF without the EE frame asked for: refused, the xarm7 stays in use.
    ur5 = intake.offer(example_urdf("ur5").read_text())
    assert ur5.status == DescriptionStatus.REFUSED and "link_eef" in ur5.reason
    assert ur5.model is built.model and intake.refused == 3
    again = intake.offer(XARM7 + "\n<!-- republished -->\n")
    assert again.status == DescriptionStatus.REBUILT and again.model is not built.model
    # Same robot, same model: the mass matrices agree exactly at a random configuration.
    first, second = built.model.model, again.model.model
    q = pin.randomConfiguration(first, -np.ones(first.nq), np.ones(first.nq))
    assert np.array_equal(pin.crba(first, first.createData(), q),
                          pin.crba(second, second.createData(), q))


def _status(listener):
    return listener.messages["/diagnostics"][-1].status[0]


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _xarm7_state():
    robot = load_robot("xarm7", base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    q = pin.neutral(robot.model)
    q[7:] = [0.0, -0.5, 0.0, 0.6, 0.0, 1.1, 0.0]
    return robot, q, np.zeros(robot.model.nv)


def test_the_node_waits_for_builds_from_refuses_and_rebuilds_on_the_description_topic():
    topic = f"/test_description_{os.getpid()}"
    node = Process(dynamics_node_command("-p", f"robot_description_topic:={topic}",
                                         "-p", "robot:=xarm7", "-p", "diagnostics_period:=0.2"))
    listener = Listener(f"ffm_description_test_{os.getpid()}")
    try:
        listener.subscribe("/diagnostics", DiagnosticArray)
        listener.subscribe("/ffm_dynamics/conditioning", Conditioning)
        listener.subscribe("/ffm_dynamics/markers", MarkerArray)  # a viewer from the start
        joints = listener.publisher("joint_states", JointState, RELIABLE)
        base = listener.publisher("base_state", Odometry, RELIABLE)
        description = listener.publisher(topic, String, ROBOT_DESCRIPTION_QOS)
        listener.wait_for_subscribers(joints, timeout=60.0)
        listener.wait_for_subscribers(base, timeout=60.0)
        robot, q, v = _xarm7_state()
        stamp = [10**9]

        def send():
            stamp[0] += 10**6
            base.publish(odometry(q, v, stamp[0], child="link_base"))
            joints.publish(joint_state(robot.joint_names, q, v, stamp[0]))

        def waiting_report():
            send()
            status = _status(listener) if listener.messages["/diagnostics"] else None
            return (status is not None and status.level == DiagnosticStatus.WARN
                    and "waiting for robot_description" in status.message
                    and float(_values(status)["joint_states_rate_hz"]) > 0.0)
        listener.spin_until(waiting_report, 60.0, "a waiting report with inputs arriving")
        assert not listener.messages["/ffm_dynamics/conditioning"]  # nothing served
        assert not listener.messages["/ffm_dynamics/markers"]

        description.publish(String(data="<robot name='x'><link name='a'>"))
        listener.spin_until(lambda: "refused" in _values(_status(listener)).get(
            "robot_description", ""), 30.0, "the refusal in /diagnostics")
        status = _status(listener)
        assert "waiting for robot_description" in status.message
        assert "\n" not in _values(status)["robot_description"]
        assert node.popen.poll() is None

        description.publish(String(data=XARM7))

        def ticked():
            send()
            return bool(listener.messages["/ffm_dynamics/conditioning"])
        listener.spin_until(ticked, 60.0, "a tick on the described xarm7")
        out = listener.messages["/ffm_dynamics/conditioning"][-1]
        assert out.header.frame_id == "link_base"  # the arm's base link, not the world anchor
        listener.wait_for("/ffm_dynamics/markers", timeout=30.0)

        description.publish(String(data=example_urdf("ur5").read_text()))  # no link_eef
        listener.spin_until(lambda: "keeping the model" in _values(_status(listener)).get(
            "robot_description", ""), 30.0, "the second refusal in /diagnostics")
        before = len(listener.messages["/ffm_dynamics/conditioning"])
        listener.spin_until(lambda: send() or len(
            listener.messages["/ffm_dynamics/conditioning"]) > before, 30.0, "still ticking")

        description.publish(String(data=XARM7 + "\n<!-- republished -->\n"))
        listener.spin_until(lambda: "model rebuilt, core reset" in node.output, 30.0,
                            "the rebuild in the log")
    finally:
        listener.close()
        code = node.stop(timeout=20.0)
    assert code == 0, node.output
    assert "refused (still waiting)" in node.output
    assert "refused (keeping the model in use)" in node.output
    assert "Traceback" not in node.output


def test_the_simulator_publishes_the_description_it_simulates_latched():
    sim = Process(python_module("ffm_dynamics.nodes.sim_node", "--ros-args", "-p", "robot:=xarm7",
                                "-r", "__node:=sim_description_test"))
    listener = Listener(f"ffm_description_sim_{os.getpid()}")
    try:
        listener.wait_for_publishers("/robot_description", timeout=60.0)
        # Subscribed after the one publication: transient local delivers it all the same.
        listener.subscribe("/robot_description", String, ROBOT_DESCRIPTION_QOS)
        published = listener.wait_for("/robot_description", timeout=30.0)[0].data
    finally:
        listener.close()
        assert sim.stop(timeout=20.0) == 0, sim.output
    assert published == XARM7


# A user's own arm: the xarm7 under another robot name, its wrist roll (joint7) continuous.
USER_ARM = XARM7.replace('<robot name="UF_ROBOT"', '<robot name="my_arm"').replace(
    '<joint name="joint7" type="revolute">', '<joint name="joint7" type="continuous">')


def test_a_user_urdf_takes_no_name_defaults_and_a_continuous_joint_is_its_angle():
    """The usual flow beside robot_state_publisher: a user's URDF on the topic and no other
    parameter (``robot`` left at panda). The panda's defaults (its finger joints) do not
    apply to another robot: no joint is locked, the EE frame is the one tip of the arm's
    chain, logged at start-up; the continuous joint's JointState position is its angle
    (here past pi). Outputs against a core built here from the same URDF, at the first tick
    of a state sent unchanged (1e-12: the same float64 computation in two processes)."""
    assert 'type="continuous"' in USER_ARM and 'name="my_arm"' in USER_ARM
    topic = f"/test_user_description_{os.getpid()}"
    node = Process(dynamics_node_command("-p", f"robot_description_topic:={topic}"))
    listener = Listener(f"ffm_user_description_{os.getpid()}")
    robot = load_robot(urdf_string=USER_ARM, base_mass=100.0, base_com=[0.0, 0.0, 0.0],
                       base_inertia=[10.0, 10.0, 10.0])  # as config/ffm_dynamics.yaml
    assert robot.ee_frames == ("link_eef",) and robot.continuous_joints == (6,)
    q = np.concatenate(([0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 1.0],
                        [0.2, -0.5, 0.1, 0.6, -0.2, 1.1, 4.0]))
    v = np.linspace(-0.3, 0.4, 13)
    try:
        listener.subscribe("/ffm_dynamics/conditioning", Conditioning)
        listener.subscribe("/ffm_dynamics/self_motion", SelfMotion)
        joints = listener.publisher("joint_states", JointState, RELIABLE)
        base = listener.publisher("base_state", Odometry, RELIABLE)
        description = listener.publisher(topic, String, ROBOT_DESCRIPTION_QOS)
        listener.wait_for_subscribers(joints, timeout=60.0)
        listener.wait_for_subscribers(base, timeout=60.0)
        description.publish(String(data=USER_ARM))
        stamp = [10**9]

        def ticked():
            stamp[0] += 10**6
            base.publish(odometry(q, v, stamp[0], child="link_base"))
            joints.publish(joint_state(robot.joint_names, q, v, stamp[0]))
            return all(listener.messages[f"/ffm_dynamics/{name}"]
                       for name in ("conditioning", "self_motion"))
        listener.spin_until(ticked, 60.0, "a tick on the user's arm")
        conditioning = listener.messages["/ffm_dynamics/conditioning"][0]
        motion = listener.messages["/ffm_dynamics/self_motion"][0]
    finally:
        listener.close()
        code = node.stop(timeout=20.0)
    assert code == 0, node.output
    assert "tips of the kinematic tree" in node.output and "['link_eef']" in node.output
    assert "cannot lock" not in node.output
    tick = DynamicsCore(robot, sigma_c2=0.04, sigma_c3=0.01, lambda_j=0.01).step(q, v)
    assert list(conditioning.ee_frames) == ["link_eef"]
    assert conditioning.sigma_g == pytest.approx(tick.sigma_g, rel=1e-12)
    np.testing.assert_allclose(conditioning.ee_sigma_block, tick.ee_sigma_block, rtol=1e-12)
    assert motion.r == 1 and list(motion.joint_names) == list(robot.joint_names)
    np.testing.assert_allclose(motion.n_hat.data, tick.n_basis.ravel(), rtol=0, atol=1e-12)
