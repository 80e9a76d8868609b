# SPDX-License-Identifier: Apache-2.0
"""``sim_node``: the MuJoCo free-flying robot as a ROS 2 node.

Simulates the robot the dynamics node loads (the same robot parameters, read by the same
code: :mod:`ffm_dynamics.ros.params`), its arm tracking the
scripted pass near a singularity of :mod:`ffm_dynamics.sim.trajectory`, and publishes
(relative names, reliable, depth 10, so best-effort and reliable subscribers both connect):

- ``joint_states`` (``sensor_msgs/JointState``): arm joint positions [rad or m], velocities
  [rad/s or m/s] and the tracker's torques as effort [N m or N];
- ``base_state`` (``nav_msgs/Odometry``): the base pose in ``world_frame``, the base twist in
  the base frame (``child_frame_id`` = the base link's name), Pinocchio's free-flyer velocity;
- ``/clock`` (``rosgraph_msgs/Clock``) when ``publish_clock`` is true;
- ``/robot_description`` (``std_msgs/String``, reliable, transient local), once: the URDF of
  the robot simulated, from which the dynamics node can build its model
  (``robot_description_topic``).

Every message of one publish carries the same stamp: the node's clock at start plus the
simulated time, which follows the wall clock when ``real_time`` is true and runs ahead of it
otherwise (then use ``/clock`` and ``use_sim_time`` on the consumers). The simulation takes
``round(1 / (publish_rate * timestep))`` physics steps between publishes. With ``duration``
> 0 the node exits 0 after that much simulated time.

With ``control_mode`` ``torque`` there is no scripted motion: the robot starts at ``home``
with the base at ``base_orientation`` and zero momentum, and only the torques commanded on
``joint_commands`` and ``base_command`` move it, held until replaced and zero after
``command_timeout`` (:mod:`ffm_dynamics.ros.sim_torque`; ``/diagnostics`` WARN meanwhile).
"""

import math
import sys
import threading
import time

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ffm_dynamics.ros import qos_overrides, stopping
from ffm_dynamics.ros.params import (
    ROBOT_PARAMETERS,
    UNSET_ARRAY,
    Param,
    ParameterError,
    Type,
    declare,
    example_robot_name,
    is_unset_array,
    refused,
    robot_from_values,
    warn_unknown,
)
from ffm_dynamics.ros.robot_description import publish_robot_description, urdf_of_parameters
from ffm_dynamics.ros.sim_torque import TorqueInputs
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cli import USAGE_STATUS
from ffm_dynamics.sim.mjcf import INTEGRATORS
from ffm_dynamics.sim.simulator import Simulator
from ffm_dynamics.sim.trajectory import (
    DEFAULT_KD,
    DEFAULT_KP,
    DEFAULT_PERIOD,
    DEFAULT_SIGMA_TURN,
    ComputedTorqueTracker,
    plan_pass,
)

CONTROL_MODES = ('trajectory', 'torque')

#: Behind the schedule by more than this [s] (a stalled machine), real time is re-anchored
#: instead of catching up in a burst.
MAX_LAG = 0.1


# Rules of the array parameters that a type cannot say.
def _quaternion(value):
    norm = math.sqrt(sum(x * x for x in value)) if len(value) == 4 else 0.0
    if math.isfinite(norm) and norm > 0.0:
        return None
    return 'a non-zero quaternion x y z w (4 finite numbers)'


def _finite3(value):
    return None if len(value) == 3 and all(map(math.isfinite, value)) else '3 finite numbers'


#: The simulator's own parameters (all read-only); see :mod:`ffm_dynamics.ros.params`.
SIM_PARAMETERS = (
    Param('publish_rate', Type.DOUBLE, 500.0, 'joint_states and base_state rate [Hz]',
          range=(1.0, 10000.0)),
    Param('real_time', Type.BOOL, True,
          'pace the simulation to the wall clock; false: as fast as possible'),
    Param('publish_clock', Type.BOOL, False, 'publish the simulated time on /clock'),
    Param('duration', Type.DOUBLE, 0.0,
          'simulated time after which the node exits [s]; 0: run until stopped',
          range=(0.0, 1.0e9)),
    Param('world_frame', Type.STRING, 'world',
          'frame of the base pose (header.frame_id of base_state)'),
    Param('timestep', Type.DOUBLE, 1e-3, 'physics time step [s]', range=(1e-5, 1e-2)),
    Param('integrator', Type.STRING, 'RK4', 'MuJoCo integrator', choices=INTEGRATORS),
    Param('home', Type.DOUBLE_ARRAY, UNSET_ARRAY,
          "arm start configuration [rad or m]; [nan] = the robot's default"),
    Param('target', Type.DOUBLE_ARRAY, UNSET_ARRAY,
          'far end of the joint-space line toward a singularity [rad or m]; [nan] = zeros'),
    Param('sigma_turn', Type.DOUBLE, DEFAULT_SIGMA_TURN, 'sigma_G at which the arm turns back '
          "(below the dynamics node's sigma_c3 so all three tiers occur)", range=(0.0, 1.0e3)),
    Param('period', Type.DOUBLE, DEFAULT_PERIOD,
          'duration of one pass home -> near-singular -> home [s]', range=(0.1, 1.0e6)),
    Param('kp', Type.DOUBLE, DEFAULT_KP, 'tracker position gain [1/s^2]', range=(0.0, 1.0e6)),
    Param('kd', Type.DOUBLE, DEFAULT_KD, 'tracker velocity gain [1/s]', range=(0.0, 1.0e4)),
    Param('control_mode', Type.STRING, 'trajectory', 'trajectory: the scripted pass; torque: '
          'only the torques commanded on joint_commands and base_command move the robot',
          choices=CONTROL_MODES),
    Param('command_timeout', Type.DOUBLE, 0.05, 'torque mode: a command older than this falls '
          'to zero [s of simulated time]', range=(1e-4, 1.0e3)),
    Param('lockstep', Type.BOOL, False, 'torque mode, real_time false: after each publish wait '
          'for the commands computed from it before stepping on'),
    Param('base_orientation', Type.DOUBLE_ARRAY, (0.0, 0.0, 0.0, 1.0),
          'initial base orientation R_wb, quaternion x y z w (normalised); the robot starts at '
          'home with zero angular momentum', rule=_quaternion),
    Param('com_velocity', Type.DOUBLE_ARRAY, (0.0, 0.0, 0.0), 'initial velocity of the system '
          'CoM, world frame [m/s] (3): its linear momentum, constant under the internal and '
          'base torques', rule=_finite3),
)
#: Everything sim_node declares, in order.
SIM_NODE_PARAMETERS = ROBOT_PARAMETERS + SIM_PARAMETERS


class SimNode(Node):
    """The simulator node: parameters, the simulation, its publishers and its pacing loop.

    Raises :class:`~ffm_dynamics.ros.params.ParameterError` from the constructor when a
    parameter is unusable, and ``numpy.linalg.LinAlgError`` when planning the pass fails
    numerically (not a parameter's fault).
    """

    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        p = declare(self, SIM_NODE_PARAMETERS)
        self.robot = robot_from_values(p)
        home, target = (None if is_unset_array(p[name]) else p[name]
                        for name in ('home', 'target'))
        torque_mode = p['control_mode'] == 'torque'
        try:
            motion = plan_pass(self.robot, home=home, target=target,
                               sigma_turn=p['sigma_turn'], period=p['period'],
                               name=example_robot_name(p))
        except np.linalg.LinAlgError:
            raise
        except ValueError as exc:
            raise ParameterError('home, target, sigma_turn', None,
                                 f'no pass to plan: {exc}') from exc
        self.motion = motion
        self.sim = Simulator(self.robot, timestep=p['timestep'], integrator=p['integrator'],
                             tracker=None if torque_mode else
                             ComputedTorqueTracker(motion, kp=p['kp'], kd=p['kd']))
        quaternion = np.asarray(p['base_orientation'])
        self.sim.reset(motion.home, base_quaternion_xyzw=quaternion / np.linalg.norm(quaternion),
                       com_velocity=np.asarray(p['com_velocity']))
        self.steps_per_publish = max(1, round(1.0 / (p['publish_rate'] * self.sim.timestep)))
        self.period = self.steps_per_publish * self.sim.timestep
        self.real_time = p['real_time']
        self.duration = p['duration']
        self.world_frame = p['world_frame']
        qos = QoSProfile(depth=10)
        self.joint_pub = qos_overrides.publisher(self, JointState, 'joint_states', qos)
        self.base_pub = qos_overrides.publisher(self, Odometry, 'base_state', qos)
        self.clock_pub = (self.create_publisher(Clock, '/clock', qos)
                          if p['publish_clock'] else None)
        self.description_pub = publish_robot_description(self, urdf_of_parameters(p))
        self.start_ns = self.get_clock().now().nanoseconds
        self.published = 0
        self.step_failures = 0
        self.torque = None
        if torque_mode:
            self.torque = TorqueInputs(self, self.sim.joint_names, p['command_timeout'],
                                       p['lockstep'] and not self.real_time)
            self.create_timer(1.0, self.torque.publish_diagnostics)
        warn_unknown(self, overrides=True)
        self.get_logger().info(
            f'simulating {self.robot.source} ({self.robot.n} joints, base '
            f'{self.sim.base_frame}) with {p["integrator"]} at {self.sim.timestep * 1e3:g} ms; '
            f'publishing every {self.period * 1e3:g} ms, '
            f'{"real time" if self.real_time else "as fast as possible"}; turning at '
            f'{", ".join(f"{d:.4f}" for d in motion.depths)} of the way to the target '
            f'(sigma_G = {p["sigma_turn"]:g}{", the arms in turn" if self.robot.m > 1 else ""})')

    def publish(self):
        """Publish the current state on joint_states, base_state (and /clock)."""
        q, v = self.sim.state()
        stamp_ns = self.start_ns + round(self.sim.time * 1e9)
        stamp = stamp_from_ns(stamp_ns)
        if self.torque is not None:
            self.torque.published(stamp_ns)
        n = self.sim.n
        # Base state first: a dynamics node pairs each joint state with the latest base state
        # not after it, so the one of the same stamp must be there when the joint state is.
        self.base_pub.publish(odometry_msg(
            q[0:3], q[3:7], v[0:3], v[3:6], stamp, self.world_frame, self.sim.base_frame))
        self.joint_pub.publish(joint_state_msg(
            self.sim.joint_names, q[7:7 + n], v[6:6 + n], self.sim.effort, stamp))
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=stamp))
        self.published += 1

    def run(self, stop):
        """Step and publish until ``stop`` is set (or ``duration`` of simulated time passed)."""
        self.publish()
        anchor = time.monotonic()
        anchored_at = 0
        lagged = 0
        while rclpy.ok() and not stop.requested:
            if self.duration > 0.0 and self.sim.time >= self.duration - 0.5 * self.period:
                return
            try:
                if self.torque is not None:
                    applied = self.torque.command(self.start_ns + round(self.sim.time * 1e9))
                    self.sim.apply(applied.joint_torques, applied.base_torque)
                self.sim.step(self.steps_per_publish)
                self.publish()
            except Exception as exc:  # noqa: BLE001 - nothing at run time ends the node
                self.step_failures += 1
                self.get_logger().error(
                    f'simulation step failed, state not published ({self.step_failures} '
                    f'times so far): {type(exc).__name__}: {exc}', throttle_duration_sec=5.0)
            if not self.real_time:
                continue
            deadline = anchor + (self.published - anchored_at) * self.period
            delay = deadline - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            elif delay < -MAX_LAG:
                lagged += 1
                anchor, anchored_at = time.monotonic(), self.published
                self.get_logger().warning(
                    f'{-delay:.3f} s behind real time; re-anchored ({lagged} times so far)',
                    throttle_duration_sec=5.0)


def _serve(executor):
    """Serve the node's services (parameters) until the executor or the context shuts down."""
    try:
        executor.spin()
    except ExternalShutdownException:
        pass


def main(args=None):
    """Console script ``sim_node``: returns 0 on a clean stop, 2 with one line for a bad
    parameter, 1 for a failed start-up."""
    stop = stopping.init(args=args)
    node = None
    executor = SingleThreadedExecutor()
    spinner = threading.Thread(target=_serve, args=(executor,), name='sim_node_services')
    try:
        node = SimNode()
        executor.add_node(node)
        spinner.start()
        node.run(stop)
    except (ParameterError, ParameterException) as exc:
        print(f'sim_node: {refused(exc)}', file=sys.stderr)
        return USAGE_STATUS
    except np.linalg.LinAlgError as exc:
        print(f'sim_node: numerical failure planning the pass: {exc}', file=sys.stderr)
        return 1
    finally:
        executor.shutdown(timeout_sec=1.0)
        if spinner.is_alive():
            spinner.join()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
