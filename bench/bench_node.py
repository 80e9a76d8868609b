"""Node benchmark: the dynamics node fed at 1 kHz by another process, against a relay baseline.

    python bench/bench_node.py [--rate 1000] [--seconds 10]

Three processes: a load publisher (joint_states and base_state at ``--rate``, each joint state
stamped with its publish time), the node under test, and this one, which receives the node's
``~/conditioning`` (and the two other outputs) and takes latency on ``~/conditioning`` as
receipt time minus stamp (one host, one clock). The
baseline is a relay that answers each joint state with an empty Conditioning and does no
math: the ratios below say what the dynamics cost on top of rclpy and DDS on this machine.

Both servers run twice: with normal scheduling, then with their threads under SCHED_FIFO at
``--priority`` (the node's ``thread_priority`` parameter; the relay the same way), where
this machine allows it. The load and the receiver keep normal scheduling throughout.
Writes bench/results/node.json.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ffm_dynamics import stopping
from ffm_dynamics.conversions import joint_state_msg, odometry_msg, stamp_from_ns, stamp_to_ns
from ffm_dynamics.node import INPUT_QOS, OUTPUT_QOS
from ffm_dynamics.realtime import set_fifo_priority
from ffm_dynamics.spin import spin_until_stopped

RESULTS = Path(__file__).parent / 'results' / 'node.json'
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'ffm_dynamics.yaml'
JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
Q_ARM = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]


def publish(rate, seconds, start_delay):
    """The load: base_state and joint_states at ``rate`` for ``seconds``, paced by deadline."""
    rclpy.init()
    node = rclpy.create_node('ffm_bench_load')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    joint_pub = node.create_publisher(JointState, 'joint_states', qos)
    base_pub = node.create_publisher(Odometry, 'base_state', qos)
    deadline = time.monotonic() + 30.0
    while joint_pub.get_subscription_count() == 0 or base_pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            sys.exit('load: no subscriber')
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(start_delay)  # let the late side of discovery settle before the clock starts
    period = 1.0 / rate
    count = round(rate * seconds)
    t0 = time.monotonic()
    for k in range(count):
        wait = t0 + k * period - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
        phase = 0.5 * np.sin(2.0 * np.pi * 0.2 * k * period)
        q_arm = np.add(Q_ARM, phase)
        stamp = stamp_from_ns(time.time_ns())
        base_pub.publish(odometry_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.01, 0, 0),
                                      (0, 0, 0.02), stamp, 'world', 'panda_link0'))
        joint_pub.publish(joint_state_msg(JOINTS, q_arm, np.full(7, 0.1), np.zeros(7),
                                          stamp_from_ns(time.time_ns())))
    print(count, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def relay(priority):
    """Baseline: answer every joint state with a Conditioning carrying its stamp, no math."""
    stop = stopping.init()
    node = rclpy.create_node('ffm_dynamics')
    pub = node.create_publisher(Conditioning, '~/conditioning', OUTPUT_QOS)
    out = Conditioning()

    def answer(msg):
        out.header.stamp = msg.header.stamp
        pub.publish(out)
    node.create_subscription(JointState, 'joint_states', answer, INPUT_QOS)
    node.create_subscription(Odometry, 'base_state', lambda msg: None, INPUT_QOS)
    if priority and (refused := set_fifo_priority(priority)):
        sys.exit(f'relay: {refused}')
    try:
        spin_until_stopped(node, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _child(args):
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.stdout.read()


def _drop(msg):
    """Receive and forget."""


def measure(server_args, rate, seconds, full_output):
    """Run the load against one server; return its figures. Both children end in any case."""
    server = _child(server_args)
    load = None
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        load, latencies = _receive(
            context, server, rate, seconds, full_output,
            lambda: _child([__file__, 'publish', str(rate), str(seconds)]))
        load_output = _stop(load)
    finally:
        if load is not None:
            _stop(load)
        _stop(server)
        rclpy.try_shutdown(context=context)
    if load.returncode != 0:
        raise RuntimeError(f'the load publisher failed: {load_output}')
    sent = int(load_output.split()[-1])
    lat = np.array(latencies) * 1e-6
    return {'sent': sent, 'received': len(lat), 'skipped': sent - len(lat),
            'output_rate_hz': len(lat) / seconds,
            'p50_ms': float(np.percentile(lat, 50)) if len(lat) else float('nan'),
            'p99_ms': float(np.percentile(lat, 99)) if len(lat) else float('nan')}


def _receive(context, server, rate, seconds, full_output, start_load):
    """Receive the server's outputs while the load runs; return (load process, latencies)."""
    node = rclpy.create_node('ffm_bench_receiver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    latencies = []

    def received(msg):
        latencies.append(time.time_ns() - stamp_to_ns(msg.header.stamp))
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Conditioning, '/ffm_dynamics/conditioning', received, deep)
    # With --all-outputs the other outputs are received too (and dropped).
    if full_output:
        node.create_subscription(SelfMotion, '/ffm_dynamics/self_motion', _drop, deep)
        node.create_subscription(ReducedDynamics, '/ffm_dynamics/reduced_dynamics', _drop,
                                 deep)
    deadline = time.monotonic() + 30.0
    while node.count_publishers('/ffm_dynamics/conditioning') == 0:
        if time.monotonic() > deadline:
            raise RuntimeError('the server never came up:\n' + _stop(server))
        executor.spin_once(timeout_sec=0.05)
    load = start_load()
    end = time.monotonic() + seconds + 40.0
    while load.poll() is None and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    drain = time.monotonic() + 1.0
    while time.monotonic() < drain:
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    node.destroy_node()
    return load, latencies


def _fifo_refusal(priority):
    """None when this machine lets a process use SCHED_FIFO at ``priority``, else why not."""
    probe = subprocess.run([sys.executable, '-c', 'import sys; from ffm_dynamics.realtime '
                            f'import set_fifo_priority as s; r = s({priority}); '
                            'sys.exit(r) if r else None'], capture_output=True, text=True)
    return probe.stderr.strip() if probe.returncode else None


def _table(title, rows, rate):
    relay, node = rows
    print(f'\n{title}')
    print(f'{"":14}{"sent":>7}{"outputs":>9}{"skipped":>9}{"rate Hz":>9}{"p50 ms":>9}'
          f'{"p99 ms":>9}')
    for name, r in (('relay (base)', relay), ('dynamics', node)):
        print(f'{name:14}{r["sent"]:7d}{r["received"]:9d}{r["skipped"]:9d}'
              f'{r["output_rate_hz"]:9.1f}{r["p50_ms"]:9.3f}{r["p99_ms"]:9.3f}')
    print(f'ratio dynamics / relay: p50 {node["p50_ms"] / relay["p50_ms"]:.2f}x, '
          f'p99 {node["p99_ms"] / relay["p99_ms"]:.2f}x')
    print(f'target: {rate:g} Hz sustained, no tick skipped, p99 under 2 ms: '
          f'{"met" if node["skipped"] == 0 and node["p99_ms"] < 2.0 else "NOT met"}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='input rate [Hz]')
    parser.add_argument('--seconds', type=float, default=10.0, help='load duration [s]')
    parser.add_argument('--priority', type=int, default=50,
                        help='SCHED_FIFO priority of the second run (1-99); 0 = no such run')
    parser.add_argument('--all-outputs', action='store_true',
                        help='also receive ~/self_motion and ~/reduced_dynamics (the receiver '
                        'then competes for the two cores too)')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    script = str(Path(__file__).resolve())
    node_args = ['-m', 'ffm_dynamics.node', '--ros-args', '--params-file', str(CONFIG)]
    runs = {'normal': ([script, 'relay', '0'], node_args)}
    refusal = _fifo_refusal(args.priority) if args.priority else 'not asked for'
    if refusal is None:
        runs[f'sched_fifo_{args.priority}'] = (
            [script, 'relay', str(args.priority)],
            [*node_args, '-p', f'thread_priority:={args.priority}'])
    results = {'rate_hz': args.rate, 'seconds': args.seconds}
    print(f'node benchmark: {args.rate:g} Hz joint_states + base_state for {args.seconds:g} s '
          'from another process')
    for name, (relay_args, server_args) in runs.items():
        rows = (measure(relay_args, args.rate, args.seconds, full_output=False),
                measure(server_args, args.rate, args.seconds, full_output=args.all_outputs))
        results[name] = dict(zip(('relay', 'dynamics'), rows))
        _table(f'{name.replace("_", " ")} scheduling of relay and node (load and receiver: '
               'normal)', rows, args.rate)
    if refusal is not None:
        print(f'\nno SCHED_FIFO run: {refusal}')
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'publish':
        publish(float(sys.argv[2]), float(sys.argv[3]), start_delay=1.0)
    elif len(sys.argv) > 1 and sys.argv[1] == 'relay':
        relay(int(sys.argv[2]))
    else:
        main()
