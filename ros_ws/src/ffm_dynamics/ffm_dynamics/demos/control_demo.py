# SPDX-License-Identifier: Apache-2.0
"""``make demo-control``: the closed loop in three processes, a live view, plots.

    python -m ffm_dynamics.demos.control_demo [--seconds 8] [--output demo_output]
        [--params-file F] [--robot NAME] [--real-time] [--rate 200]

Runs the simulator in torque mode, the dynamics node and ``coordinated_controller`` twice,
each time from rest at the home pose: each EE follows a circle of 5 cm in 4 s relative to the
system CoM (every other EE mirrored) while the base attitude is held, first with the PD
alone, then with the feed-forward, the same gains. ``--robot NAME`` runs that robot (as
``make demo``). By default in lockstep: the simulator runs as fast as
possible and waits for the commands answering each state, so the loop closes with a hold of
one period (1 / ``--rate``) whatever the machine's load; ``--real-time`` paces it to the
wall clock instead, where three Python processes need a machine that keeps up with
``--rate``. Prints the loop delay the simulator measured (state published to both commands
computed from it received) and writes ``control_*.png`` to ``--output``. Exit status 0 when
both runs closed the loop (or Ctrl-C / SIGTERM stopped it: every signal only asks, the nodes
are always stopped), 1 otherwise, 2 with one line for a bad argument or parameter (a node's
own line).
"""

import os
import signal
import sys
import time

import numpy as np
import pinocchio as pin
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from matplotlib.figure import Figure
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from ffm_dynamics.ros import stopping
from ffm_dynamics.ros.params import (
    ROBOT_PARAMETERS,
    ParameterError,
    robot_from_values,
    values_from_file,
)
from ffm_dynamics.ros.stamps import stamp_to_ns
from ffm_dynamics.runtime.cli import OneLineParser, exit_usage
from ffm_dynamics_msgs.msg import ControllerState

from .demo import (
    MONITOR_QOS,
    REFRESH,
    WIDTH,
    Child,
    add_node_arguments,
    check_children,
    check_params_file,
    console_script,
    node_parameters,
)

__all__ = ['main']

RADIUS, PERIOD = 0.05, 4.0  # [m], [s] the circle
MOMENTUM_EVERY = 10  # [ticks] between centroidal momenta computed for the plot


class Recorder:
    """One run's record: the controller's state, the dynamics node's momenta, the states."""

    def __init__(self, node, robot):
        self.robot = robot
        self.data = robot.model.createData()
        # (stamp, position errors (3 m), orientation errors (3 m), base error, base force)
        self.states = []
        self.momenta = []  # (stamp, linear (3), angular about the CoM (3)), world frame
        self.bases = {}
        self.joints_seen = 0
        self.sim_status = {}
        self.latest = None
        node.create_subscription(ControllerState, 'coordinated_controller/state',
                                 self._state, MONITOR_QOS)
        node.create_subscription(Odometry, 'base_state', self._base, MONITOR_QOS)
        node.create_subscription(JointState, 'joint_states', self._joints, MONITOR_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 10)

    @property
    def m(self):
        """Number of end effectors."""
        return self.robot.m

    def _state(self, msg):
        f = msg.base_force
        self.states.append((stamp_to_ns(msg.header.stamp), *msg.position_error,
                            *msg.orientation_error, *msg.base_error, f.x, f.y, f.z))
        self.latest = msg

    def _base(self, msg):
        self.bases[stamp_to_ns(msg.header.stamp)] = msg
        while len(self.bases) > 100:
            self.bases.pop(next(iter(self.bases)))

    def _joints(self, msg):
        self.joints_seen += 1
        base = self.bases.get(stamp_to_ns(msg.header.stamp))
        if base is None or self.joints_seen % MOMENTUM_EVERY:
            return
        p, o = base.pose.pose.position, base.pose.pose.orientation
        lin, ang = base.twist.twist.linear, base.twist.twist.angular
        q = self.robot.pinocchio_configuration(
            np.concatenate(((p.x, p.y, p.z, o.x, o.y, o.z, o.w), msg.position)))
        v = np.concatenate(((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), msg.velocity))
        h = pin.computeCentroidalMomentum(self.robot.model, self.data, q, v)
        self.momenta.append((stamp_to_ns(msg.header.stamp), *h.linear, *h.angular))

    def _diagnostics(self, msg):
        for status in msg.status:
            if status.name.endswith('torque commands'):
                self.sim_status = {kv.key: kv.value for kv in status.values}

    def arrays(self):
        """``(t, position errors (T, m, 3), orientation errors (T, m, 3), base errors (T, 3),
        base force (T, 3), tm, momenta (Tm, 6))`` from the first tick."""
        states = np.array(self.states)
        start, m = states[0, 0], self.m
        momenta = np.array(self.momenta) if self.momenta else np.zeros((0, 7))
        t = (states[:, 0] - start) * 1e-9
        position = states[:, 1:1 + 3 * m].reshape(-1, m, 3)
        orientation = states[:, 1 + 3 * m:1 + 6 * m].reshape(-1, m, 3)
        rest = states[:, 1 + 6 * m:]
        return (t, position, orientation, rest[:, 0:3], rest[:, 3:6],
                (momenta[:, 0] - start) * 1e-9, momenta[:, 1:])


def _rms(t, position):
    """RMS position error of the worst EE from half a period on [m]."""
    late = position[t >= PERIOD / 2]
    return float(np.sqrt(np.mean(np.sum(late ** 2, axis=2), axis=0)).max())


def _angle(eps):
    return 2.0 * np.arcsin(np.minimum(1.0, np.linalg.norm(eps, axis=-1)))


def _run(args, robot, feed_forward, stop):
    """One closed-loop run of ``args.seconds``; its Recorder, or None when interrupted."""
    common = node_parameters(args.params_file, args.robot)
    timing = ['-p', f'publish_rate:={args.rate}']
    if not args.real_time:
        timing += ['-p', 'real_time:=false', '-p', 'lockstep:=true']
    # The simulator last, so that the loop starts when the other two are up.
    children = [
        Child('dynamics_node', [console_script('dynamics_node'), *common]),
        Child('coordinated_controller', [
            console_script('coordinated_controller'), *common, '-p', f'circle_radius:={RADIUS}',
            '-p', f'circle_period:={PERIOD}', '-p', f'feed_forward:={str(feed_forward).lower()}']),
        Child('sim_node', [console_script('sim_node'), *common, '-p', 'control_mode:=torque',
                           *timing])]
    node = rclpy.create_node('ffm_control_demo_monitor')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    recorder = Recorder(node, robot)
    label = 'PD + feed-forward' if feed_forward else 'PD alone'
    tty = sys.stdout.isatty()
    deadline, next_draw, last_line = time.monotonic() + 120.0, 0.0, -1.0
    try:
        while True:
            if stop.requested:
                return None
            check_children(children, 'ffm-demo-control')
            executor.spin_once(timeout_sec=0.01)
            msg = recorder.latest
            elapsed = ((stamp_to_ns(msg.header.stamp) - recorder.states[0][0]) * 1e-9
                       if msg is not None else 0.0)
            if elapsed >= args.seconds:
                return recorder
            if msg is None and time.monotonic() > deadline:
                raise RuntimeError('the controller never answered')
            if time.monotonic() >= next_draw:
                next_draw = time.monotonic() + REFRESH
                errors = np.reshape(msg.position_error, (-1, 3)) if msg is not None else ()
                line = (f'{label:<18} t {elapsed:5.2f} / {args.seconds:g} s  '
                        + ('waiting for the loop...' if msg is None else
                           'EE error ' + ' '.join(f'{np.linalg.norm(e) * 1e3:6.2f}'
                                                  for e in errors)
                           + f' mm  base force {abs(msg.base_force.x):.0e} N'
                           f'  clipped {msg.clipped}'))[:WIDTH]
                if tty:
                    print(f'\r\x1b[2K{line}', end='', flush=True)
                elif elapsed - last_line >= 1.0:
                    print(line, flush=True)
                    last_line = elapsed
    finally:
        if tty:
            print()
        node.destroy_node()
        # All asked at once, so that their shutdowns overlap, then each waited for.
        for child in children:
            if child.popen.poll() is None:
                os.killpg(child.popen.pid, signal.SIGINT)
        for child in reversed(children):
            child.stop()


def _plots(runs, directory):
    """The three figures; their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    fig = Figure(figsize=(11, 5))
    for i, (name, rec) in enumerate(runs.items()):
        t, position, _, _, _, _, _ = rec.arrays()
        ax = fig.add_subplot(1, 2, i + 1)
        w = 2.0 * np.pi / PERIOD
        target = RADIUS * np.stack((np.sin(w * t), 1.0 - np.cos(w * t)), axis=1)
        ax.plot(target[:, 0] * 1e3, target[:, 1] * 1e3, 'k--', lw=1, label='target')
        for k, frame in enumerate(rec.robot.ee_frames):
            # Every other EE runs its circle mirrored in y: drawn unmirrored, over the target.
            sign = -1.0 if k % 2 else 1.0
            ax.plot((target[:, 0] + sign * position[:, k, 1]) * 1e3,
                    (target[:, 1] + position[:, k, 2]) * 1e3, lw=1.2,
                    label=f'{frame} (relative to the CoM)')
        ax.set_title(f'{name}: RMS error {_rms(t, position) * 1e3:.3g} mm')
        ax.set_xlabel('y - y0 [mm] (world; odd EEs mirrored)')
        ax.set_ylabel('z - z0 [mm] (world)')
        ax.set_aspect('equal')
        ax.legend(loc='upper right', fontsize=8)
    fig.suptitle(f'EE circles ({RADIUS * 100:g} cm, {PERIOD:g} s) relative to the system CoM')
    paths.append(directory / 'control_tracking.png')
    fig.savefig(paths[-1], dpi=110)

    fig = Figure(figsize=(11, 8))
    axes = [fig.add_subplot(3, 1, k + 1) for k in range(3)]
    for name, rec in runs.items():
        t, position, orientation, base, _, _, _ = rec.arrays()
        for k, frame in enumerate(rec.robot.ee_frames):
            label = name if rec.m == 1 else f'{name}, {frame}'
            axes[0].semilogy(t, np.linalg.norm(position[:, k], axis=1) * 1e3 + 1e-9,
                             label=label)
            axes[1].semilogy(t, _angle(orientation[:, k]) + 1e-12, label=label)
        axes[2].semilogy(t, _angle(base) + 1e-12, label=name)
    for ax, label in zip(axes, ('EE position error [mm]', 'EE orientation error [rad]',
                                'base attitude error [rad]')):
        ax.set_ylabel(label)
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel('time [s]')
    paths.append(directory / 'control_errors.png')
    fig.savefig(paths[-1], dpi=110)

    fig = Figure(figsize=(11, 8))
    axes = [fig.add_subplot(3, 1, k + 1) for k in range(3)]
    for name, rec in runs.items():
        t, _, _, _, force, tm, momenta = rec.arrays()
        axes[0].plot(t, np.abs(force).max(axis=1), label=name)
        if len(tm):
            axes[1].plot(tm, np.linalg.norm(momenta[:, 0:3] - momenta[0, 0:3], axis=1),
                         label=name)
            axes[2].plot(tm, momenta[:, 3:6], label=[f'{name} {a}' for a in 'xyz'])
    labels = ('|base force| of the law [N]\n(never commanded)',
              '|p(t) - p(0)| linear\nmomentum [kg m/s]', 'angular momentum about\nthe CoM '
              '[kg m^2/s]')
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel('time [s]')
    paths.append(directory / 'control_momentum.png')
    fig.savefig(paths[-1], dpi=110)
    return paths


def _parse(argv):
    parser = OneLineParser(prog='ffm-demo-control', description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=8.0,
                        help='simulated time of each of the two runs [s]')
    add_node_arguments(parser, 'the three nodes')
    parser.add_argument('--real-time', action='store_true',
                        help='pace the simulator to the wall clock (default: lockstep, as '
                        'fast as possible with each state answered before the next)')
    parser.add_argument('--rate', type=float, default=200.0,
                        help='simulator publish rate: states, ticks and commands [Hz]')
    args = parser.parse_args(argv)
    if not args.seconds > 0.0:
        parser.error(f'--seconds {args.seconds:g}: must be > 0')
    if not 1.0 <= args.rate <= 10000.0:
        parser.error(f'--rate {args.rate:g}: must be in [1, 10000] Hz')
    check_params_file(parser, args, 'the three nodes')
    return args


def main(argv=None):
    """Run the demo; see the module docstring."""
    args = _parse(argv)
    stop = stopping.init()
    params = node_parameters(args.params_file, args.robot)[2]
    # The simulator's robot, whose states the momenta are computed from.
    try:
        values = values_from_file(params, 'sim_node', ROBOT_PARAMETERS)
        if args.robot:
            values['robot'] = args.robot
        robot = robot_from_values(values)
    except (ParameterError, OSError, ValueError) as exc:
        rclpy.try_shutdown()
        exit_usage('ffm-demo-control', f'--params-file {params!r}: {exc}')
    runs = {}
    try:
        for feed_forward in (False, True):
            recorder = _run(args, robot, feed_forward, stop)
            if recorder is None:
                print('\ninterrupted: the nodes are stopped', flush=True)
                break
            runs['PD + feed-forward' if feed_forward else 'PD alone'] = recorder
    except RuntimeError as exc:
        print(f'\nffm-demo-control: {exc}', file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()
    if not runs:
        return 0 if stop.requested else 1
    for name, rec in runs.items():
        s = rec.sim_status
        t, position, _, _, force, _, _ = rec.arrays()
        print(f'{name}: {len(t)} ticks, RMS EE error {_rms(t, position) * 1e3:.3g} mm (worst '
              f'EE), largest base force '
              f'of the law {np.abs(force).max():.2g} N; loop delay (state published to its '
              f'commands received) p50 {s.get("loop_delay_p50_ms", "?")} ms, p95 '
              f'{s.get("loop_delay_p95_ms", "?")} ms, p99 {s.get("loop_delay_p99_ms", "?")} '
              f'ms, max {s.get("loop_delay_max_ms", "?")} ms')
    for path in _plots(runs, args.output):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
