# SPDX-License-Identifier: Apache-2.0
"""``make demo``: the simulator and the dynamics node as two processes, a live view, plots.

    python -m ffm_dynamics.demos.demo [--seconds 20] [--output demo_output] [--params-file F]
        [--robot NAME]

Starts ``sim_node`` (MuJoCo, by default the panda on a 100 kg bus tracking a pass near a
singularity; with several end effectors the arms take turns) and ``dynamics_node``, each a
process of its own talking over DDS, watches the node's outputs for ``--seconds`` with a
terminal panel (80 columns, a row per EE) redrawn in place five times a second, stops both
(also on Ctrl-C), and writes the plots of :mod:`ffm_dynamics.figures.plots` to ``--output``.
``--robot NAME`` runs that robot, with the installed ``config/NAME.yaml`` when there is one.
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
WIDTH = 80  # [columns] of the live view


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


def node_parameters(params_file, robot):
    """The ``--ros-args`` of every node: the parameter file (``params_file``, else the
    installed ``config/ROBOT.yaml`` when ``robot`` has one, else ``config/ffm_dynamics.yaml``)
    and, with ``robot``, ``robot:=ROBOT``."""
    config = Path(get_package_share_directory('ffm_dynamics')) / 'config'
    if params_file is None and robot and (config / f'{robot}.yaml').is_file():
        params_file = config / f'{robot}.yaml'
    args = ['--ros-args', '--params-file', str(params_file or config / 'ffm_dynamics.yaml')]
    return args + (['-p', f'robot:={robot}'] if robot else [])


def add_node_arguments(parser, nodes):
    """``--output``, ``--params-file`` and ``--robot``, as both demos take them; ``nodes``
    names the nodes they start (``'both nodes'``, ``'the three nodes'``)."""
    parser.add_argument('--output', type=Path, default=Path('demo_output'),
                        help='folder for the plots')
    parser.add_argument('--params-file', type=Path, default=None,
                        help=f'parameters of {nodes} (default: the installed '
                        'config/ROBOT.yaml if any, else config/ffm_dynamics.yaml)')
    parser.add_argument('--robot', default='', help="the robot by name (sets robot:=NAME on "
                        f"{nodes}; default: the parameter file's)")


def check_params_file(parser, args, nodes):
    """Refuse (one line, exit 2) a ``--params-file`` that is no file; ``nodes`` as above."""
    if args.params_file is not None and not args.params_file.is_file():
        parser.error(f'--params-file {str(args.params_file)!r}: no such file; allowed: a YAML '
                     f'parameter file of {nodes}')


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
        self.held = {}
        self.n_hat = {}
        self.zeta = {}
        self.joint_names = []
        self.ee_frames = []
        self.latest = None
        self.latest_zeta = ()
        self.count = 0
        node.create_subscription(Conditioning, f'{namespace}/conditioning', self._conditioning,
                                 MONITOR_QOS)
        node.create_subscription(SelfMotion, f'{namespace}/self_motion', self._self_motion,
                                 MONITOR_QOS)
        node.create_subscription(ReducedDynamics, f'{namespace}/reduced_dynamics',
                                 self._reduced, MONITOR_QOS)

    def _conditioning(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        self.conditioning[stamp] = (
            msg.sigma_g, msg.sigma_min_j, msg.tier, msg.sigma_c2, msg.sigma_c3)
        self.held[stamp] = np.array(msg.ee_sigma_held, dtype=float)
        self.ee_frames = list(msg.ee_frames)
        self.latest = msg
        self.count += 1

    def _self_motion(self, msg):
        # The first self-motion direction: column 0 of the n x r basis (row-major).
        n_hat = np.asarray(msg.n_hat.data, dtype=float).reshape(msg.n_hat.rows, msg.n_hat.cols)
        first = n_hat[:, 0] if n_hat.shape[1] else np.zeros(0)
        self.n_hat[stamp_to_ns(msg.header.stamp)] = first
        self.joint_names = list(msg.joint_names)

    def _reduced(self, msg):
        zeta = tuple(msg.zeta)
        self.zeta[stamp_to_ns(msg.header.stamp)] = zeta[0] if zeta else 0.0
        self.latest_zeta = zeta

    def tiers_seen(self):
        return sorted({Tier(row[2]).name for row in self.conditioning.values()},
                      key=lambda name: Tier[name])

    def complete_stamps(self):
        """The stamps [ns], ascending, of the ticks whose three outputs arrived."""
        return sorted(set(self.conditioning) & set(self.n_hat) & set(self.zeta))

    def save_plots(self, directory):
        """The plots of :mod:`ffm_dynamics.figures.plots` over the ticks whose three outputs
        arrived (:meth:`complete_stamps`, at least one)."""
        stamps = self.complete_stamps()
        rows = np.array([self.conditioning[s] for s in stamps])
        t = (np.array(stamps) - stamps[0]) * 1e-9
        held = np.array([self.held[s] for s in stamps]).reshape(len(stamps), -1)
        several = held.shape[1] > 1
        return save_plots(directory, t, rows[:, 0], rows[:, 1], rows[:, 2].astype(int),
                          rows[:, 3], rows[:, 4], np.array([self.n_hat[s] for s in stamps]),
                          np.array([self.zeta[s] for s in stamps]), self.joint_names,
                          title='ffm_dynamics demo', ee_sigma_held=held if several else None,
                          ee_frames=self.ee_frames)


def _speeds(zeta, room):
    """The self-motion speeds as text of at most ``room`` characters."""
    if not zeta:
        return 'none (r = 0)'
    text = ' '.join(f'{z:+.4f}' for z in zeta)
    return text if len(text) <= room else text[:room - 4].rsplit(' ', 1)[0] + ' ...'


def panel(elapsed, seconds, rate, monitor):
    """The live view's lines, each at most :data:`WIDTH` characters: the run, sigma_G and
    the tier, the self-motion speeds, then a row per EE (its block and held sigma_min, the
    EE limiting sigma_G marked)."""
    head = f'ffm_dynamics demo   t {elapsed:6.1f} / {seconds:g} s'
    msg = monitor.latest
    if msg is None:
        return [f'{head}   waiting for the dynamics node...'[:WIDTH]]
    tier = Tier(msg.tier).name.lower()
    lines = [
        f'{head}   ticks {monitor.count}, {rate:.0f} ticks/s',
        f'sigma_G {msg.sigma_g:8.5f}  kappa {msg.kappa:9.1f}  sigma_min(J) '
        f'{msg.sigma_min_j:8.5f}  {tier} ({msg.ticks_in_tier})',
        f'thresholds c2 {msg.sigma_c2:g} c3 {msg.sigma_c3:g} lambda {msg.lambda_j:g}   zeta '
        + _speeds(monitor.latest_zeta, WIDTH - 45),
        f'{"end effector":<28} {"block sigma_min":>16} {"held sigma_min":>16}',
    ]
    for i, frame in enumerate(msg.ee_frames):
        # 62 columns of figures, then the mark: 80 in all.
        mark = ' <- limits sigma_G' if i == msg.limiting_ee and len(msg.ee_frames) > 1 else ''
        lines.append(f'{frame[:28]:<28} {msg.ee_sigma_block[i]:16.5f} '
                     f'{msg.ee_sigma_held[i]:16.5f}{mark}')
    return [line[:WIDTH] for line in lines]


class LiveView:
    """The panel redrawn in place on a terminal; otherwise one line of it a second."""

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
        lines = panel(elapsed, self.seconds, self.rate, monitor)
        if self.tty:
            if self.drawn:
                self.stream.write(f'\x1b[{self.drawn}F')
            self.stream.write(''.join(f'\x1b[2K{line}\n' for line in lines))
            self.drawn = len(lines)
        elif elapsed - self.last_line >= 1.0:
            msg = monitor.latest
            line = lines[0] if msg is None else (
                f't {elapsed:5.1f} s {self.rate:4.0f} ticks/s  sigma_G {msg.sigma_g:.5f}  '
                f'{Tier(msg.tier).name.lower()}  held '
                + ' '.join(f'{h:.4f}' for h in msg.ee_sigma_held))
            self.stream.write(line[:WIDTH] + '\n')
            self.last_line = elapsed
        self.stream.flush()


def _parse(argv):
    parser = OneLineParser(prog='ffm-demo', description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='how long to watch [s]')
    add_node_arguments(parser, 'both nodes')
    args = parser.parse_args(argv)
    check_params_file(parser, args, 'the two nodes')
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
        common = node_parameters(self.args.params_file, self.args.robot)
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
    return finish(demo.monitor, demo.interrupted, demo.args.output)


def finish(monitor, interrupted, output):
    """Write the plots of a run that has ended into ``output``; return the exit status. A
    run stopped by the user (``interrupted``) before a tick's three outputs arrived ends
    with status 0 and no plots; one that ran its time without ends with status 1."""
    stamps = [] if monitor is None else monitor.complete_stamps()
    if not stamps:
        what = ('published nothing' if monitor is None or not monitor.conditioning else
                'published no tick whose three outputs all arrived')
        if interrupted:
            print(f'ffm-demo: interrupted before the dynamics node {what}: no plots')
            return 0
        print(f'ffm-demo: the dynamics node {what}', file=sys.stderr)
        return 1
    paths = monitor.save_plots(output)
    print(f'\n{monitor.count} ticks, tiers seen: {", ".join(monitor.tiers_seen())}')
    for path in paths:
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
