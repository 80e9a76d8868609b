# SPDX-License-Identifier: Apache-2.0
"""``make demo``: the simulator and the dynamics node as two processes, a live view, plots.

    python -m ffm_dynamics.demos.demo [--seconds 20] [--output demo_output] [--params-file F]

Starts ``sim_node`` (MuJoCo, the panda on a 100 kg bus tracking a pass near a singularity)
and ``dynamics_node``, each a process of its own talking over DDS, watches the node's
outputs for ``--seconds`` with a terminal view that refreshes five times a second, stops
both (also on Ctrl-C), and writes the plots of :mod:`ffm_dynamics.figures.plots` to ``--output``.
Exit status 0 when the node answered, 1 when it never did, 2 with one line for a bad argument
or parameter (a node's own line).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ffm_dynamics.core import Tier
from ffm_dynamics.figures.plots import save_plots
from ffm_dynamics.ros import stopping
from ffm_dynamics.ros.stamps import stamp_to_ns
from ffm_dynamics.runtime.cli import USAGE_STATUS, OneLineParser, exit_usage
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion

__all__ = ['main']

# What the monitor listens with: reliable and deep, so the plots miss no tick.
MONITOR_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
REFRESH = 0.2  # live view period [s]
STOP_TIMEOUT = 10.0  # [s] for a child to end after SIGINT, before SIGKILL


class Child:
    """A child process in a session of its own: Ctrl-C reaches the demo, which stops it."""

    def __init__(self, name, args):
        self.name = name
        self.popen = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, start_new_session=True,
                                      text=True)

    def stop(self):
        """SIGINT, as Ctrl-C; SIGKILL if it has not ended within ``STOP_TIMEOUT``; its output."""
        stopping.stop_process_group(self.popen, STOP_TIMEOUT)
        return self.popen.stdout.read()


def console_script(name):
    """The console script ``ros2 run ffm_dynamics NAME`` would start."""
    return str(Path(get_package_prefix('ffm_dynamics')) / 'lib' / 'ffm_dynamics' / name)


def check_children(children, prog):
    """Raise ``RuntimeError`` with its output if a child has ended; a child that refused its
    arguments (exit 2) makes ``prog`` exit 2 with the child's one line."""
    for child in children:
        if child.popen.poll() is not None:
            output = child.stop()
            if child.popen.returncode == USAGE_STATUS:  # its one line says why
                exit_usage(prog, output.strip().splitlines()[-1])
            raise RuntimeError(f'{child.name} ended early:\n{output}')


class Monitor:
    """Records the dynamics node's outputs by stamp, for the live view and the plots."""

    def __init__(self, node, namespace='/ffm_dynamics'):
        self.conditioning = {}
        self.n_hat = {}
        self.zeta = {}
        self.joint_names = []
        self.latest = None
        self.latest_zeta = 0.0
        self.count = 0
        node.create_subscription(Conditioning, f'{namespace}/conditioning', self._conditioning,
                                 MONITOR_QOS)
        node.create_subscription(SelfMotion, f'{namespace}/self_motion', self._self_motion,
                                 MONITOR_QOS)
        node.create_subscription(ReducedDynamics, f'{namespace}/reduced_dynamics',
                                 self._reduced, MONITOR_QOS)

    def _conditioning(self, msg):
        self.conditioning[stamp_to_ns(msg.header.stamp)] = (
            msg.sigma_g, msg.sigma_min_j, msg.tier, msg.sigma_c2, msg.sigma_c3)
        self.latest = msg
        self.count += 1

    def _self_motion(self, msg):
        self.n_hat[stamp_to_ns(msg.header.stamp)] = np.array(msg.n_hat)
        self.joint_names = list(msg.joint_names)

    def _reduced(self, msg):
        self.zeta[stamp_to_ns(msg.header.stamp)] = msg.zeta
        self.latest_zeta = msg.zeta

    def tiers_seen(self):
        return sorted({Tier(row[2]).name for row in self.conditioning.values()},
                      key=lambda name: Tier[name])

    def save_plots(self, directory):
        """The plots of :mod:`ffm_dynamics.figures.plots` over the ticks whose three outputs
        arrived."""
        stamps = sorted(set(self.conditioning) & set(self.n_hat) & set(self.zeta))
        rows = np.array([self.conditioning[s] for s in stamps])
        t = (np.array(stamps) - stamps[0]) * 1e-9
        return save_plots(directory, t, rows[:, 0], rows[:, 1], rows[:, 2].astype(int),
                          rows[:, 3], rows[:, 4], np.array([self.n_hat[s] for s in stamps]),
                          np.array([self.zeta[s] for s in stamps]), self.joint_names,
                          title='ffm_dynamics demo')


class LiveView:
    """A few lines redrawn in place on a terminal, one line a second otherwise."""

    def __init__(self, seconds, stream=sys.stdout):
        self.seconds = seconds
        self.stream = stream
        self.tty = stream.isatty()
        self.drawn = 0
        self.last_line = -1.0
        self.last_count = 0
        self.last_time = time.monotonic()
        self.rate = 0.0

    def update(self, elapsed, monitor):
        now = time.monotonic()
        if now - self.last_time >= 1.0:
            self.rate = (monitor.count - self.last_count) / (now - self.last_time)
            self.last_count, self.last_time = monitor.count, now
        msg = monitor.latest
        if msg is None:
            lines = [f'ffm_dynamics demo  t = {elapsed:5.1f} / {self.seconds:g} s   '
                     'waiting for the dynamics node...']
        else:
            tier = Tier(msg.tier).name
            lines = [
                f'ffm_dynamics demo  t = {elapsed:5.1f} / {self.seconds:g} s   '
                f'ticks/s {self.rate:6.1f}   ticks {monitor.count}',
                f'  sigma_G {msg.sigma_g:9.5f}   kappa {msg.kappa:10.1f}   '
                f'sigma_min(J_oplus) {msg.sigma_min_j:9.5f}',
                f'  tier    {tier:<7} (sigma_c2 {msg.sigma_c2:g}, sigma_c3 {msg.sigma_c3:g}, '
                f'lambda {msg.lambda_j:g})   zeta {monitor.latest_zeta:+9.5f}',
            ]
        if self.tty:
            if self.drawn:
                self.stream.write(f'\x1b[{self.drawn}F')
            self.stream.write(''.join(f'\x1b[2K{line}\n' for line in lines))
            self.drawn = len(lines)
        elif elapsed - self.last_line >= 1.0:
            self.stream.write(' | '.join(line.strip() for line in lines) + '\n')
            self.last_line = elapsed
        self.stream.flush()


def _parse(argv):
    parser = OneLineParser(prog='ffm-demo', description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='how long to watch [s]')
    parser.add_argument('--output', type=Path, default=Path('demo_output'),
                        help='folder for the plots')
    parser.add_argument('--params-file', type=Path, default=None,
                        help='parameters of both nodes (default: the installed '
                        'config/ffm_dynamics.yaml)')
    args = parser.parse_args(argv)
    if args.params_file is not None and not args.params_file.is_file():
        parser.error(f'--params-file {str(args.params_file)!r}: no such file; allowed: a YAML '
                     'parameter file of the two nodes')
    return args


class Demo:
    """The two node processes and the monitor; ``run`` watches, ``stop`` ends the nodes."""

    def __init__(self, args):
        self.args = args
        self.children = []
        self.monitor = None
        self.interrupted = False

    def run(self):
        """Start both nodes and watch them for ``--seconds``; Ctrl-C or SIGTERM ends early."""
        # Every signal only asks: the nodes, in sessions of their own, are always stopped.
        stop = stopping.init()
        params = str(self.args.params_file or Path(
            get_package_share_directory('ffm_dynamics')) / 'config' / 'ffm_dynamics.yaml')
        common = ['--ros-args', '--params-file', params]
        self.children.append(Child('sim_node', [console_script('sim_node'), *common]))
        self.children.append(Child('dynamics_node', [console_script('dynamics_node'), *common]))
        node = rclpy.create_node('ffm_demo_monitor')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        self.monitor = Monitor(node)
        view = LiveView(self.args.seconds)
        start = time.monotonic()
        next_draw = start
        try:
            while (elapsed := time.monotonic() - start) < self.args.seconds:
                if stop.requested:
                    self.interrupted = True
                    break
                check_children(self.children, 'ffm-demo')
                executor.spin_once(timeout_sec=0.01)
                if time.monotonic() >= next_draw:
                    view.update(elapsed, self.monitor)
                    next_draw += REFRESH
        finally:
            node.destroy_node()
            rclpy.try_shutdown()

    def stop(self):
        """End the nodes: all asked at once, so that their shutdowns overlap, then each waited
        for (a repeated SIGINT is the same request to them)."""
        for child in self.children:
            if child.popen.poll() is None:
                os.killpg(child.popen.pid, signal.SIGINT)
        for child in reversed(self.children):
            child.stop()


def main(argv=None):
    """Run the demo; see the module docstring."""
    demo = Demo(_parse(argv))
    try:
        demo.run()
    except KeyboardInterrupt:
        demo.interrupted = True
    except RuntimeError as exc:
        print(f'\nffm-demo: {exc}', file=sys.stderr)
        return 1
    finally:
        if demo.interrupted:
            print('\ninterrupted: stopping the nodes', flush=True)
        demo.stop()
    monitor = demo.monitor
    if monitor is None or not monitor.conditioning:
        print('ffm-demo: the dynamics node published nothing', file=sys.stderr)
        return 1
    paths = monitor.save_plots(demo.args.output)
    print(f'\n{monitor.count} ticks, tiers seen: {", ".join(monitor.tiers_seen())}')
    for path in paths:
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
