# SPDX-License-Identifier: Apache-2.0
"""Control-loop benchmark: the loop's delay through the three processes, against a relay.

    python bench/bench_control.py [--seconds 5] [--rate 200]

The loop's delay is the wall time from the simulator publishing a state to its holding both
commands computed from it, measured by the simulator (one process, one clock) in lockstep,
so each state is answered before the next and nothing queues. Run twice: through the
dynamics node and ``coordinated_controller``, and through a relay that answers each joint
state with zero commands at once (no math, one hop instead of two): the ratio says what the
dynamics and the law cost on top of rclpy and DDS on this machine.
Writes bench/results/control.json (``--results``).
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ffm_dynamics.ros import stopping

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'ffm_dynamics.yaml'
MAX_SAMPLES = 2000  # the simulator keeps the last 2000 delays
START_TIMEOUT = 60.0  # [s] for three processes to start on a loaded machine
KEYS = ('loop_delay_p50_ms', 'loop_delay_p95_ms', 'loop_delay_p99_ms', 'loop_delay_max_ms',
        'loop_delay_samples')


def relay():
    """Answer each joint state with zero commands of its stamp, until stopped."""
    stop = stopping.init()
    node = rclpy.create_node('bench_control_relay')
    qos = QoSProfile(depth=10)
    joints_pub = node.create_publisher(JointState, 'joint_commands', qos)
    base_pub = node.create_publisher(WrenchStamped, 'base_command', qos)
    wrench = WrenchStamped()

    def answer(msg):
        command = JointState(name=msg.name, effort=[0.0] * len(msg.name))
        command.header.stamp = msg.header.stamp
        wrench.header.stamp = msg.header.stamp
        joints_pub.publish(command)
        base_pub.publish(wrench)

    node.create_subscription(JointState, 'joint_states', answer, qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.requested and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


def _loop(children, seconds, rate):
    """Run the simulator in lockstep beside ``children`` until its status holds the delays of
    ``seconds`` of simulated time (as reported every second); that status."""
    node = rclpy.create_node('bench_control')
    status = {}

    def store(msg):
        for s in msg.status:
            if s.name.endswith('torque commands'):
                status.update({kv.key: kv.value for kv in s.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', store, 10)
    procs = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                              start_new_session=True) for args in children]
    sim = subprocess.Popen([
        sys.executable, '-m', 'ffm_dynamics.nodes.sim_node', '--ros-args', '--params-file',
        str(CONFIG), '-p', 'control_mode:=torque', '-p', 'real_time:=false', '-p',
        'lockstep:=true', '-p', f'publish_rate:={rate}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    wanted = min(seconds * rate, MAX_SAMPLES)
    deadline = time.monotonic() + START_TIMEOUT + 20.0 * seconds
    try:
        while float(status.get('loop_delay_samples', 0)) < wanted:
            if sim.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError('the simulator ended or the loop did not close in time')
            executor.spin_once(timeout_sec=0.1)
    finally:
        for proc in procs + [sim]:
            stopping.stop_process_group(proc, 10.0)
        node.destroy_node()
    return {key: float(status[key]) for key in KEYS if key in status}


def main(argv=None):
    """Both runs, their figures and ratios; exit status 1 when a run gave no figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='simulated time [s]')
    parser.add_argument('--rate', type=float, default=200.0, help='states per second [Hz]')
    parser.add_argument('--results', type=Path, default=ROOT / 'bench' / 'results' /
                        'control.json')
    parser.add_argument('--relay', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.relay:
        relay()
        return 0
    stopping.init()
    python = sys.executable
    runs = {
        'relay': [[python, str(Path(__file__).resolve()), '--relay']],
        'loop': [[python, '-m', 'ffm_dynamics.nodes.dynamics_node', '--ros-args', '--params-file',
                  str(CONFIG)],
                 [python, '-m', 'ffm_dynamics.nodes.controller_node', '--ros-args',
                  '--params-file', str(CONFIG), '-p', 'circle_radius:=0.05']],
    }
    started = time.monotonic()
    results = {name: _loop(children, args.seconds, args.rate) for name, children in runs.items()}
    rclpy.try_shutdown()
    print(f'control loop, lockstep at {args.rate:g} Hz, {args.seconds:g} s simulated '
          f'({time.monotonic() - started:.0f} s wall):')
    for name, figures in results.items():
        print(f'  {name:<6} ' + '  '.join(f'{k.removeprefix("loop_delay_")} {v:g}'
                                           for k, v in figures.items()))
    ratios = {}
    if all(k in results[name] for name in runs for k in KEYS[:3]):
        ratios = {k.removeprefix('loop_delay_'): results['loop'][k] / results['relay'][k]
                  for k in KEYS[:3]}
        print('  loop / relay: ' + '  '.join(f'{k} {v:.2f}' for k, v in ratios.items()))
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps({'rate_hz': args.rate, 'seconds': args.seconds,
                                        **results, 'ratios': ratios}, indent=2) + '\n')
    return 0 if ratios else 1


if __name__ == '__main__':
    sys.exit(main())
