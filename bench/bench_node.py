"""Node benchmark: the dynamics node fed at 1 kHz by another process, against a relay baseline.

    python bench/bench_node.py [--rate 1000] [--seconds 10]

Three processes: a load publisher (base_state then joint_states at ``--rate``, both stamped
with the time just before the pair is published), the node under test, and this one, which
receives the node's ``~/conditioning`` (and the two other outputs) and takes latency on
``~/conditioning`` as receipt time minus stamp (one host, one clock). The load runs
``WARMUP`` seconds of warm-up before the ``--seconds`` measured; stalled, it drops the slots
it missed instead of catching up in a burst (reported). Load and receiver are kept light
(messages refilled, raw subscriptions on the node's own lean loop), since on two cores every
instrument competes with the node. The baseline is a relay served the same way that answers
each joint state with an empty Conditioning and does no math: the ratios below say what the
dynamics cost on top of rclpy and DDS on this machine.

Both servers run twice: with the node's defaults, then real-time tuned where this machine
allows it: the machine's CPU wake-up latency held at ``--cpu-latency`` us while the server
runs (the node's ``cpu_dma_latency``; a CPU woken from idle is slow to wake and then runs
the tick from cold caches), and, given ``--priority``, the server's threads under SCHED_FIFO
(its ``thread_priority``; not by default: with the load and the receiver at normal priority,
which they keep throughout, a server under SCHED_FIFO can hold them off and so lengthen its
own measured tail). The relay is tuned the same way.
Writes bench/results/node.json (``--results``).
"""

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import time
from array import array
from pathlib import Path

import numpy as np
import rclpy
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ffm_dynamics import stopping
from ffm_dynamics.cdr import stamp_ns_from_cdr
from ffm_dynamics.stamps import stamp_from_ns
from ffm_dynamics.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.node import INPUT_QOS, OUTPUT_QOS
from ffm_dynamics.realtime import request_cpu_dma_latency, set_fifo_priority
from ffm_dynamics.spin import spin_with_fast_inputs

RESULTS = Path(__file__).parent / 'results' / 'node.json'
# [s] of load before the measured window. Some 1.5 s after the load's first message, Fast DDS
# now and then holds deliveries for a third of a second, once (5 times in some 70 runs; at
# 1.3 to 1.7 s where timed, never later; perhaps its SHM port health check, eProsima/Fast-DDS
# issue 6535, by the 333 ms): a start-up transient, which the window is to leave out.
WARMUP = 3.0
LINGER = 1.0  # [s] the load stays after its last message
# [periods] the load catches up on a lag of up to this many; stalled for longer, it drops the
# slots it missed rather than send them in a burst that a steady source would never make.
MAX_BEHIND = 2
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'ffm_dynamics.yaml'
JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
Q_ARM = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]


def publish(rate, seconds, start_delay, warmup):
    """The load: base_state and joint_states at ``rate`` for ``warmup`` + ``seconds``, paced
    by deadline; prints how many of the measured window it sent, the stamp [ns] of the first,
    and how many slots of it were dropped (the load stalled, see ``MAX_BEHIND``)."""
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
    # The load is an instrument: two messages made once and refilled, no collector pauses.
    base = odometry_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.01, 0, 0), (0, 0, 0.02),
                        stamp_from_ns(0), 'world', 'panda_link0')
    joints = joint_state_msg(JOINTS, Q_ARM, np.full(7, 0.1), np.zeros(7), stamp_from_ns(0))
    gc.freeze()
    period = 1.0 / rate
    first = round(rate * warmup)
    end = first + round(rate * seconds)
    sent = dropped = 0
    first_stamp_ns = None
    t0 = time.monotonic()
    k = 0
    while k < end:
        wait = t0 + k * period - time.monotonic()
        if wait > 0.0:
            time.sleep(wait)
        elif wait < -MAX_BEHIND * period:
            # This process was stalled: drop the slots missed rather than send them in a burst
            # that no sensor would make (and that would overflow the server's input queue).
            missed = min(int(-wait / period), end - k)
            dropped += max(0, k + missed - max(k, first))
            k += missed
            if k >= end:
                break
        phase = 0.5 * math.sin(2.0 * math.pi * 0.2 * k * period)
        joints.position = array('d', [q + phase for q in Q_ARM])
        # One stamp for the pair, taken before either is published, as a state estimator
        # stamps one instant: latency then counts from the start of the pair's publishing.
        stamp_ns = time.time_ns()
        base.header.stamp = joints.header.stamp = stamp_from_ns(stamp_ns)
        base_pub.publish(base)
        joint_pub.publish(joints)
        if k >= first:
            sent += 1
            if first_stamp_ns is None:
                first_stamp_ns = stamp_ns
        k += 1
    # Stay a while: the last samples still sit in this process's shared-memory segments until
    # the server has taken them, and leaving now would lose them.
    time.sleep(LINGER)
    print(sent, first_stamp_ns or 0, dropped, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def relay(priority, cpu_latency):
    """Baseline: answer every joint state with a Conditioning carrying its stamp, no math.

    Served as the node serves its inputs (raw subscriptions, the lean loop), so that the
    ratios are the dynamics' own cost; the joint state's stamp is read from its CDR bytes.
    Tuned as the node is by ``thread_priority`` (``priority`` > 0) and ``cpu_dma_latency``
    (``cpu_latency`` >= 0).
    """
    stop = stopping.init()
    node = rclpy.create_node('ffm_dynamics')
    pub = node.create_publisher(Conditioning, '~/conditioning', OUTPUT_QOS)
    out = Conditioning()

    def answer(raw):
        out.header.stamp = stamp_from_ns(stamp_ns_from_cdr(raw))
        pub.publish(out)
    inputs = (node.create_subscription(Odometry, 'base_state', _drop, INPUT_QOS, raw=True),
              node.create_subscription(JointState, 'joint_states', answer, INPUT_QOS,
                                       raw=True))
    latency_request, refusals = _tune(priority, cpu_latency)
    if refusals:
        sys.exit(f'relay: {"; ".join(refusals)}')
    gc.freeze()
    try:
        spin_with_fast_inputs(node, inputs, stop, wake_on=inputs[1:])
    finally:
        if latency_request is not None:
            latency_request.close()
        node.destroy_node()
        rclpy.try_shutdown()


def _child(args):
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)


def _stop(proc):
    stopping.stop_process_group(proc, timeout=10.0)
    return proc.stdout.read()


def _drop(raw):
    """Receive and forget."""


class _Until:
    """A stop request for :func:`spin_with_fast_inputs` that is set once ``done()`` holds."""

    def __init__(self, done):
        self._done = done

    @property
    def requested(self):
        return self._done()


def measure(server_args, rate, seconds, full_output, warmup=WARMUP):
    """Run the load against one server; return its figures. Both children end in any case.

    Only the outputs of joint states after the first ``warmup`` seconds count (the first
    ones meet the start-up of DDS: a reliable match still being completed, the one-off hold
    described at ``WARMUP``). ``largest_gap_ms`` is the longest
    time between the stamps of two consecutive outputs counted, ``gap_at_s`` where it began.
    """
    server = _child(server_args)
    load = None
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        load, received = _receive(
            context, server, rate, seconds, full_output,
            lambda: _child([__file__, 'publish', str(rate), str(seconds), str(warmup)]))
        load_output = _stop(load)
    finally:
        if load is not None:
            _stop(load)
        _stop(server)
        rclpy.try_shutdown(context=context)
    if load.returncode != 0:
        raise RuntimeError(f'the load publisher failed: {load_output}')
    sent, first_stamp_ns, dropped = (int(x) for x in load_output.split()[-3:])
    stamps = np.array([stamp for stamp, _ in received if stamp >= first_stamp_ns],
                      dtype=np.int64)
    lat = np.array([latency for stamp, latency in received if stamp >= first_stamp_ns]) * 1e-6
    gaps = np.diff(stamps) * 1e-6
    gap = int(np.argmax(gaps)) if gaps.size else 0
    return {'sent': sent, 'load_dropped': dropped, 'received': len(lat),
            'skipped': sent - len(lat),
            'output_rate_hz': len(lat) / seconds,
            'warmup_s': warmup, 'warmup_received': len(received) - len(lat),
            'largest_gap_ms': float(gaps[gap]) if gaps.size else float('nan'),
            'gap_at_s': float((stamps[gap] - first_stamp_ns) * 1e-9) if gaps.size else 0.0,
            'p50_ms': float(np.percentile(lat, 50)) if len(lat) else float('nan'),
            'p99_ms': float(np.percentile(lat, 99)) if len(lat) else float('nan')}


def _receive(context, server, rate, seconds, full_output, start_load):
    """Receive the server's outputs while the load runs; return (load process, [(stamp [ns],
    latency [ns])]).

    The receiver is an instrument too: raw subscriptions (the stamp read from the CDR bytes)
    served by the node's own lean loop, so that it takes as little of the two cores as it can.
    """
    node = rclpy.create_node('ffm_bench_receiver', context=context)
    latencies = []

    def received(raw):
        now = time.time_ns()
        stamp = stamp_ns_from_cdr(raw)
        latencies.append((stamp, now - stamp))
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    subscriptions = [node.create_subscription(Conditioning, '/ffm_dynamics/conditioning',
                                              received, deep, raw=True)]
    # With --all-outputs the other outputs are received too (and dropped).
    if full_output:
        subscriptions += [
            node.create_subscription(SelfMotion, '/ffm_dynamics/self_motion', _drop, deep,
                                     raw=True),
            node.create_subscription(ReducedDynamics, '/ffm_dynamics/reduced_dynamics',
                                     _drop, deep, raw=True)]
    deadline = time.monotonic() + 30.0
    while node.count_publishers('/ffm_dynamics/conditioning') == 0:
        if time.monotonic() > deadline:
            raise RuntimeError('the server never came up:\n' + _stop(server))
        time.sleep(0.05)
    load = start_load()
    end = time.monotonic() + seconds + 40.0
    drain_end = []

    def done():
        """After the load has ended (or the time is up), one more second for the last ones."""
        now = time.monotonic()
        if not drain_end:
            if load.poll() is None and now < end:
                return False
            drain_end.append(now + 1.0)
        return now >= drain_end[0]
    gc.freeze()
    spin_with_fast_inputs(node, subscriptions, _Until(done), wake_on=subscriptions[:1])
    node.destroy_node()
    return load, latencies


def _tune(priority, cpu_latency):
    """Tune this process as the node's ``thread_priority`` (``priority`` > 0) and
    ``cpu_dma_latency`` (``cpu_latency`` >= 0) do; return the latency request to hold (or
    None) and the refusals."""
    refusals = []
    if priority and (refused := set_fifo_priority(priority)):
        refusals.append(refused)
    request = None
    if cpu_latency >= 0:
        request, refused = request_cpu_dma_latency(cpu_latency)
        if refused:
            refusals.append(refused)
    return request, refusals


def _refusal(priority, cpu_latency):
    """None when this machine lets a process be tuned so (see :func:`_tune`), else why not."""
    probe = subprocess.run([sys.executable, __file__, 'probe', str(priority), str(cpu_latency)],
                           capture_output=True, text=True)
    return probe.stderr.strip() if probe.returncode else None


def _table(title, rows, rate):
    relay, node = rows
    print(f'\n{title}')
    print(f'{"":14}{"sent":>7}{"outputs":>9}{"skipped":>9}{"rate Hz":>9}{"p50 ms":>9}'
          f'{"p99 ms":>9}')
    for name, r in (('relay (base)', relay), ('dynamics', node)):
        print(f'{name:14}{r["sent"]:7d}{r["received"]:9d}{r["skipped"]:9d}'
              f'{r["output_rate_hz"]:9.1f}{r["p50_ms"]:9.3f}{r["p99_ms"]:9.3f}')
    for name, r in (('relay', relay), ('dynamics', node)):
        if r['load_dropped']:
            print(f'  {name}: the load stalled and dropped {r["load_dropped"]} of its slots '
                  '(not counted as sent)')
        if r['skipped']:
            print(f'  {name}: {r["skipped"]} outputs missing; the longest stamp gap, '
                  f'{r["largest_gap_ms"]:.1f} ms, at {r["gap_at_s"]:.1f} s')
    print(f'ratio dynamics / relay: p50 {node["p50_ms"] / relay["p50_ms"]:.2f}x, '
          f'p99 {node["p99_ms"] / relay["p99_ms"]:.2f}x')
    print(f'target: {rate:g} Hz sustained, no tick skipped, p99 under 2 ms: '
          f'{"met" if node["skipped"] == 0 and node["p99_ms"] < 2.0 else "NOT met"}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='input rate [Hz]')
    parser.add_argument('--seconds', type=float, default=10.0, help='load duration [s]')
    parser.add_argument('--priority', type=int, default=0,
                        help='SCHED_FIFO priority of the tuned run (1-99); 0 (default) = '
                        'normal scheduling there too')
    parser.add_argument('--cpu-latency', type=int, default=0,
                        help='CPU wake-up latency [us] held in the tuned run; -1 = no request')
    parser.add_argument('--all-outputs', action='store_true',
                        help='also receive ~/self_motion and ~/reduced_dynamics (the receiver '
                        'then competes for the two cores too)')
    parser.add_argument('--results', type=Path, default=RESULTS, help='JSON file to write')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    script = str(Path(__file__).resolve())
    node_args = ['-m', 'ffm_dynamics.node', '--ros-args', '--params-file', str(CONFIG)]
    runs = {'normal': ([script, 'relay', '0', '-1'], node_args)}
    priority, latency, refusals = args.priority, args.cpu_latency, []
    if priority and (refused := _refusal(priority, -1)):
        priority, refusals = 0, refusals + [refused]
    if latency >= 0 and (refused := _refusal(0, latency)):
        latency, refusals = -1, refusals + [refused]
    tuning = ([f'SCHED_FIFO {priority}'] if priority else []) + (
        [f'cpu_dma_latency {latency} us'] if latency >= 0 else [])
    if tuning:
        runs['tuned'] = ([script, 'relay', str(priority), str(latency)],
                         [*node_args, '-p', f'thread_priority:={priority}',
                          '-p', f'cpu_dma_latency:={latency}'])
    results = {'rate_hz': args.rate, 'seconds': args.seconds,
               'tuning': ', '.join(tuning) or 'none'}
    print(f'node benchmark: {args.rate:g} Hz joint_states + base_state for {args.seconds:g} s '
          'from another process')
    titles = {'normal': "the node's defaults (normal scheduling, no CPU latency request)",
              'tuned': f"real-time tuned ({', '.join(tuning)}) relay and node"}
    for name, (relay_args, server_args) in runs.items():
        rows = (measure(relay_args, args.rate, args.seconds, full_output=False),
                measure(server_args, args.rate, args.seconds, full_output=args.all_outputs))
        results[name] = dict(zip(('relay', 'dynamics'), rows))
        _table(f'{titles[name]} (load and receiver: normal)', rows, args.rate)
    for refused in refusals:
        print(f'\nnot tuned: {refused}')
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'publish':
        publish(float(sys.argv[2]), float(sys.argv[3]), start_delay=1.0,
                warmup=float(sys.argv[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == 'relay':
        relay(int(sys.argv[2]), int(sys.argv[3]))
    elif len(sys.argv) > 1 and sys.argv[1] == 'probe':
        sys.exit('; '.join(_tune(int(sys.argv[2]), int(sys.argv[3]))[1]) or None)
    else:
        main()
