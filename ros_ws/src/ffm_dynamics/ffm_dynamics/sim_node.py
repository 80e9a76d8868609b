"""``sim_node``: the MuJoCo free-flying robot as a ROS 2 node.

Simulates the robot the dynamics node loads (the same robot parameters, read by the same
code: :mod:`ffm_dynamics.params`), its arm tracking the
scripted pass near a singularity of :mod:`ffm_dynamics.sim.trajectory`, and publishes
(relative names, reliable, depth 10, so best-effort and reliable subscribers both connect):

- ``joint_states`` (``sensor_msgs/JointState``): arm joint positions [rad or m], velocities
  [rad/s or m/s] and the tracker's torques as effort [N m or N];
- ``base_state`` (``nav_msgs/Odometry``): the base pose in ``world_frame``, the base twist in
  the base frame (``child_frame_id`` = the base link's name), Pinocchio's free-flyer velocity;
- ``/clock`` (``rosgraph_msgs/Clock``) when ``publish_clock`` is true.

Every message of one publish carries the same stamp: the node's clock at start plus the
simulated time, which follows the wall clock when ``real_time`` is true and runs ahead of it
otherwise (then use ``/clock`` and ``use_sim_time`` on the consumers). The simulation takes
``round(1 / (publish_rate * timestep))`` physics steps between publishes. With ``duration``
> 0 the node exits 0 after that much simulated time.

With ``control_mode`` ``torque`` there is no scripted motion: the robot starts at ``home``
with the base at ``base_orientation`` and zero momentum, and only the torques commanded on
``joint_commands`` and ``base_command`` move it, held until replaced and zero after
``command_timeout`` (:mod:`ffm_dynamics.sim_torque`; ``/diagnostics`` WARN meanwhile).
"""

import math
import sys
import threading
import time

import numpy as np

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from . import stopping
from .conversions import joint_state_msg, odometry_msg, stamp_from_ns
from .params import (B, D, DA, S, declare_robot_parameters, declare_table, example_robot_name,
                     load_robot_from_parameters, parameter_value)
from .sim.mjcf import INTEGRATORS
from .sim.simulator import Simulator
from .sim_torque import TorqueInputs
from .sim.trajectory import (ComputedTorqueTracker, DEFAULT_KD, DEFAULT_KP, DEFAULT_PERIOD,
                             DEFAULT_SIGMA_TURN, plan_pass)

CONTROL_MODES = ('trajectory', 'torque')

#: Behind the schedule by more than this [s] (a stalled machine), real time is re-anchored
#: instead of catching up in a burst.
MAX_LAG = 0.1

# The simulator's own parameters (all read-only), rows as in :mod:`ffm_dynamics.params`:
# (name, default or the type of a parameter left unset, type, description, limits).
PARAMETERS = (
    ('publish_rate', 500.0, D, 'joint_states and base_state rate [Hz]',
     {'lo': 1.0, 'hi': 10000.0}),
    ('real_time', True, B, 'pace the simulation to the wall clock; false: as fast as possible',
     {}),
    ('publish_clock', False, B, 'publish the simulated time on /clock', {}),
    ('duration', 0.0, D, 'simulated time after which the node exits [s]; 0: run until stopped',
     {'lo': 0.0, 'hi': 1.0e9}),
    ('world_frame', 'world', S, 'frame of the base pose (header.frame_id of base_state)', {}),
    ('timestep', 1e-3, D, 'physics time step [s]', {'lo': 1e-5, 'hi': 1e-2}),
    ('integrator', 'RK4', S, f'MuJoCo integrator: {", ".join(INTEGRATORS)}', {}),
    ('home', Parameter.Type.DOUBLE_ARRAY, DA,
     "arm start configuration [rad or m]; unset: the robot's default", {}),
    ('target', Parameter.Type.DOUBLE_ARRAY, DA,
     'far end of the joint-space line toward a singularity [rad or m]; unset: zeros', {}),
    ('sigma_turn', DEFAULT_SIGMA_TURN, D, 'sigma_G at which the arm turns back (below the '
     "dynamics node's sigma_c3 so all three tiers occur)", {'lo': 0.0, 'hi': 1.0e3}),
    ('period', DEFAULT_PERIOD, D, 'duration of one pass home -> near-singular -> home [s]',
     {'lo': 0.1, 'hi': 1.0e6}),
    ('kp', DEFAULT_KP, D, 'tracker position gain [1/s^2]', {'lo': 0.0, 'hi': 1.0e6}),
    ('kd', DEFAULT_KD, D, 'tracker velocity gain [1/s]', {'lo': 0.0, 'hi': 1.0e4}),
    ('control_mode', 'trajectory', S, f"{' or '.join(CONTROL_MODES)}: the scripted pass, or "
     'only the torques commanded on joint_commands and base_command move the robot', {}),
    ('command_timeout', 0.05, D, 'torque mode: a command older than this falls to zero '
     '[s of simulated time]', {'lo': 1e-4, 'hi': 1.0e3}),
    ('lockstep', False, B, 'torque mode, real_time false: after each publish wait for the '
     'commands computed from it before stepping on', {}),
    ('base_orientation', [0.0, 0.0, 0.0, 1.0], DA,
     'initial base orientation R_wb, quaternion x y z w (normalised); the robot starts at '
     'home with zero angular momentum', {}),
    ('com_velocity', [0.0, 0.0, 0.0], DA, 'initial velocity of the system CoM, world frame '
     '[m/s] (3): its linear momentum, constant under the internal and base torques', {}),
)


def initial_base_quaternion(values):
    """The ``base_orientation`` parameter as a unit quaternion x y z w; ValueError if unusable."""
    quat = np.asarray(values, dtype=float)
    norm = float(np.linalg.norm(quat)) if quat.shape == (4,) else 0.0
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError(f'base_orientation={list(values)!r} is not a non-zero quaternion '
                         'x y z w (4 finite numbers)')
    return quat / norm


class SimNode(Node):
    """The simulator node: parameters, the simulation, its publishers and its pacing loop.

    Raises ``ValueError`` from the constructor when a parameter is unusable, with a message
    naming it.
    """

    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        declare_robot_parameters(self)
        self.robot = load_robot_from_parameters(self)
        declare_table(self, PARAMETERS, lambda name: True)
        p = {name: parameter_value(self, name) for name, *_ in PARAMETERS}
        if p['integrator'] not in INTEGRATORS:
            raise ValueError(f"integrator={p['integrator']!r} is not one of {INTEGRATORS}")
        base_quaternion = initial_base_quaternion(p['base_orientation'])
        torque_mode = p['control_mode'] == 'torque'
        if p['control_mode'] not in CONTROL_MODES:
            raise ValueError(f"control_mode={p['control_mode']!r} is not one of {CONTROL_MODES}")
        try:
            motion = plan_pass(self.robot, home=p['home'], target=p['target'],
                               sigma_turn=p['sigma_turn'], period=p['period'],
                               name=example_robot_name(self))
        except ValueError as exc:
            raise ValueError(f'trajectory (home, target, sigma_turn): {exc}') from exc
        self.motion = motion
        self.sim = Simulator(self.robot, timestep=p['timestep'], integrator=p['integrator'],
                             tracker=None if torque_mode else
                             ComputedTorqueTracker(motion, kp=p['kp'], kd=p['kd']))
        com_velocity = np.asarray(p['com_velocity'], dtype=float)
        if com_velocity.shape != (3,) or not np.isfinite(com_velocity).all():
            raise ValueError(f"com_velocity={list(p['com_velocity'])!r} is not 3 finite numbers "
                             '[m/s]')
        self.sim.reset(motion.home, base_quaternion_xyzw=base_quaternion,
                       com_velocity=com_velocity)
        self.steps_per_publish = max(1, round(1.0 / (p['publish_rate'] * self.sim.timestep)))
        self.period = self.steps_per_publish * self.sim.timestep
        self.real_time = p['real_time']
        self.duration = p['duration']
        self.world_frame = p['world_frame']
        qos = QoSProfile(depth=10)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', qos)
        self.base_pub = self.create_publisher(Odometry, 'base_state', qos)
        self.clock_pub = (self.create_publisher(Clock, '/clock', qos)
                          if p['publish_clock'] else None)
        self.start_ns = self.get_clock().now().nanoseconds
        self.published = 0
        self.torque = None
        if torque_mode:
            self.torque = TorqueInputs(self, self.sim.joint_names, p['command_timeout'],
                                       p['lockstep'] and not self.real_time)
            self.create_timer(1.0, self.torque.publish_diagnostics)
        self.get_logger().info(
            f'simulating {self.robot.source} ({self.robot.n} joints, base '
            f'{self.sim.base_frame}) with {p["integrator"]} at {self.sim.timestep * 1e3:g} ms; '
            f'publishing every {self.period * 1e3:g} ms, '
            f'{"real time" if self.real_time else "as fast as possible"}; turning at '
            f'{motion.depth:.4f} of the way to the target (sigma_G = {p["sigma_turn"]:g})')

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
            if self.torque is not None:
                applied = self.torque.command(self.start_ns + round(self.sim.time * 1e9))
                self.sim.apply(applied.joint_torques, applied.base_torque)
            self.sim.step(self.steps_per_publish)
            self.publish()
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
    """Console script ``sim_node``: returns 0 on a clean stop, 1 on a bad parameter."""
    stop = stopping.init(args=args)
    node = None
    executor = SingleThreadedExecutor()
    spinner = threading.Thread(target=_serve, args=(executor,), name='sim_node_services')
    try:
        node = SimNode()
        executor.add_node(node)
        spinner.start()
        node.run(stop)
    except ValueError as exc:
        print(f'sim_node: {exc}', file=sys.stderr)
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
