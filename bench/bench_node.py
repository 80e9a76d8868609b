# SPDX-License-Identifier: Apache-2.0
"""Node benchmark: the dynamics node fed at 1 kHz by another process, against a relay baseline.

    python bench/bench_node.py [--rate 1000] [--seconds 10] [--memory-seconds 60]
        [--robot panda]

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

With the node's defaults, the node runs once with each serving loop of its ``executor``
parameter (the project's lean loop, rclpy's ``SingleThreadedExecutor`` and its
``EventsExecutor``), side by side: rate, p50, p99, and CPU per tick (user + system time of
the server process, all its threads, over the measured window, per output), so that the choice
of loop is measured. The servers' resident memory (``VmRSS`` of /proc/PID/status) is sampled
through each run; a last run of the node alone, ``--memory-seconds`` (60) at ``--rate``, checks
that it stays flat: growth from the start to the end of its measured window (past the warm-up,
when the model and the DDS buffers are made) under ``MEMORY_GROWTH_LIMIT`` prints PASS, else
FAIL and exit status 1.

Relay and node (lean) also run real-time tuned where this machine
allows it: the machine's CPU wake-up latency held at ``--cpu-latency`` us while the server
runs (the node's ``cpu_dma_latency``; a CPU woken from idle is slow to wake and then runs
the tick from cold caches), and, given ``--priority``, the server's threads under SCHED_FIFO
(its ``thread_priority``; not by default: with the load and the receiver at normal priority,
which they keep throughout, a server under SCHED_FIFO can hold them off and so lengthen its
own measured tail). The relay is tuned the same way.
Then the runs of issue 19, all outputs subscribed: an I/O relay beside the node for each
serving loop, the relay taking both inputs raw and answering each joint state with three
payloads made once, of the node's output sizes, so that node / I/O relay is the node's own
work (targets ``IO_TARGETS``); an overload run, joint states at ``OVERLOAD_RATE`` with the
default ``backlog`` (newest) beside ``backlog: all`` (target: p99 of the served ticks under
``OVERLOAD_P99_MS`` at delivery, DDS's reception in the receiver, whose own callback may lag
behind it: both are printed), the load and the receiver under SCHED_FIFO
(``INSTRUMENT_PRIORITY``) where this machine allows it, the node not, and once more with
the instruments at normal priority; and the first ``FIRST_SECONDS`` after the load starts, with no
warm-up, relay, I/O relay and node side by side (the largest latency in each
``PROFILE_STEP``, how many were answered and the largest gap between two outputs). The
steady-rate and first-seconds node runs use ``backlog: all``, ticking every input as the
relays answer each.
The exit status is 1 when a target (the I/O ratios, the overload p99, memory) is missed.
Writes bench/results/node.json (``--results``; node_ROBOT.json for another ``--robot``), with
the machine (CPU model, cores, load). At the defaults, about nine minutes.

``--robot NAME`` (a robot by name, as the node's ``robot`` parameter takes it; default the
panda) runs the node on that robot with its ``config/NAME.yaml`` when there is one (else
``config/ffm_dynamics.yaml`` and ``robot:=NAME``); the load then sends that robot's joints
about its home configuration (the panda's about ``Q_ARM``), and the I/O relays answer with
payloads of that robot's output sizes.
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
from machine import machine as run_machine
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, load_robot
from ffm_dynamics.core.robot import ROBOTS
from ffm_dynamics.nodes.dynamics_node import INPUT_QOS, OUTPUT_QOS
from ffm_dynamics.ros import lean_wait, raw_publish, stopping
from ffm_dynamics.ros.realtime import request_cpu_dma_latency, set_fifo_priority
from ffm_dynamics.ros.spin import EXECUTORS, serve, spin_with_fast_inputs
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import stamp_ns_from_cdr
from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics.sim.trajectory import HOME_CONFIGURATIONS
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion

RESULTS = Path(__file__).parent / 'results' / 'node.json'
# [s] of load before the measured window: it leaves out Fast DDS's occasional start-up hold of
# the load's publishing, a third of a second within about 2 s of its first message
# (docs/benchmarks.md, "The first seconds").
WARMUP = 3.0
LINGER = 1.0  # [s] the load stays after its last message
# [periods] the load catches up on a lag of up to this many; stalled for longer, it drops the
# slots it missed rather than send them in a burst that a steady source would never make.
MAX_BEHIND = 2
# [s] the step of a run's latency profile (the largest latency in each).
PROFILE_STEP = 0.25
# Targets of the node against the I/O relay served by the same loop, all outputs subscribed
# (issue 19): CPU per tick, p50, p99 at most these multiples of the relay's.
IO_TARGETS = {'cpu_ms_per_tick': 1.3, 'p50_ms': 1.5, 'p99_ms': 1.5}
# Overload: joint states at OVERLOAD_RATE [Hz] for OVERLOAD_SECONDS, several times what the
# node ticks; with the default backlog (newest) the served ticks' p99 at delivery must stay
# under OVERLOAD_P99_MS.
OVERLOAD_RATE = 5000.0
OVERLOAD_SECONDS = 5.0
OVERLOAD_P99_MS = 20.0
# SCHED_FIFO priority of the instruments (the load and the receiver) in the overload run, as a
# robot runs its sensor driver and its controller, while the node keeps normal scheduling.
# Starved at normal priority, the receiver's reading of the node's outputs falls behind and
# its reliable reader then gets them in batches 25-65 ms late (as when a sample lost from Fast
# DDS's shared memory holds every later one until it is repaired), which was the whole tail
# measured (docs/benchmarks.md, "A starved subscriber"). The run with the instruments at
# normal priority is printed beside it.
INSTRUMENT_PRIORITY = 20
# [s] of the first-seconds run: no warm-up, the window starts at the load's first message.
FIRST_SECONDS = 3.0
# [s] between two samples of the server's CPU time and memory by the receiver.
SAMPLE_PERIOD = 0.1
# [MB] the memory run's resident-memory growth over its measured window that still passes:
# allocation noise (the allocator's arenas, DDS history buffers) stays well under it, while a
# leak of even 100 bytes per tick shows as 6 MB in 60 s at 1 kHz.
MEMORY_GROWTH_LIMIT = 5.0
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')  # [1/s] the unit of /proc/PID/stat's CPU times
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'ffm_dynamics.yaml'
Q_ARM = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8]  # the panda's [rad]
# The bus of config/ffm_dynamics.yaml, for the robot the load and the I/O relays describe.
BUS = {'base_mass': 100.0, 'base_inertia': [10.0, 10.0, 10.0]}


def config_file(robot):
    """The node's parameter file for ``robot``: config/ROBOT.yaml if any, else the default."""
    own = CONFIG.parent / f'{robot}.yaml'
    return own if own.is_file() else CONFIG


def arm_configuration(robot):
    """The load's mean joint positions [rad, m]: ``Q_ARM`` for the panda, else the robot's
    home (:data:`ffm_dynamics.sim.trajectory.HOME_CONFIGURATIONS`)."""
    return list(Q_ARM) if robot == 'panda' else list(HOME_CONFIGURATIONS[robot])


def load_arguments(robot):
    """What the load needs of ``robot``, as its command line takes it: the base frame, the
    joint names and their mean positions (comma-separated)."""
    description = load_robot(robot, **BUS)
    return [description.base_frame, ','.join(description.joint_names),
            ','.join(repr(q) for q in arm_configuration(robot))]


def publish(rate, seconds, start_delay, warmup, base_frame, joint_names, q_arm, priority=0):
    """The load: base_state (child frame ``base_frame``) and joint_states (``joint_names``
    about ``q_arm``) at ``rate`` for ``warmup`` + ``seconds``, paced by deadline; prints how
    many of the measured window it sent, the stamp [ns] of the first, and how many slots of it
    were dropped (the load stalled, see ``MAX_BEHIND``). ``priority`` > 0: all its threads
    (the DDS ones too, made after) under SCHED_FIFO at that priority."""
    if priority and (refused := set_fifo_priority(priority)):
        sys.exit(f'load: {refused}')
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
                        stamp_from_ns(0), 'world', base_frame)
    n = len(joint_names)
    joints = joint_state_msg(joint_names, q_arm, np.full(n, 0.1), np.zeros(n),
                             stamp_from_ns(0))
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
        joints.position = array('d', [q + phase for q in q_arm])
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


def io_relay(executor, robot_name):
    """Baseline of the same I/O as the node: take both inputs raw and answer each joint state
    with three payloads made once, of the node's output sizes (a tick of ``robot_name``
    written by the node's own writer), its stamp copied in; no decoding, no math.

    Served by ``executor`` (:data:`ffm_dynamics.ros.spin.EXECUTORS`) and publishing through
    :func:`ffm_dynamics.ros.raw_publish.sender` as the node is, so that node / I/O relay is
    the node's own work: decode, pair, tick, write.
    """
    robot = load_robot(robot_name, **BUS)
    q = np.concatenate(([0, 0, 0, 0, 0, 0, 1.0], arm_configuration(robot_name)))
    # The sizes depend on n, m and r only: any thresholds do.
    thresholds = SUGGESTED_THRESHOLDS.get(robot_name, SUGGESTED_THRESHOLDS['panda'])
    tick = DynamicsCore(robot, **thresholds).step(q, np.zeros(robot.model.nv))
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    payloads = [bytearray(writer.conditioning(tick, 0)), bytearray(writer.self_motion(tick, 0)),
                bytearray(writer.reduced_dynamics(tick, 0, 'world', q[:7], np.zeros(6)))]
    stop = stopping.init()
    node = rclpy.create_node('ffm_dynamics')
    pubs = [node.create_publisher(t, f'~/{name}', OUTPUT_QOS) for t, name in (
        (Conditioning, 'conditioning'), (SelfMotion, 'self_motion'),
        (ReducedDynamics, 'reduced_dynamics'))]
    refused = lean_wait.unsupported()
    pairs = [(payload, raw_publish.sender(pub, refused)) for payload, pub in zip(payloads, pubs)]

    def answer(raw):
        for payload, send in pairs:
            payload[4:12] = raw[4:12]  # header.stamp, after the 4-byte encapsulation
            send(bytes(payload))
    inputs = (node.create_subscription(Odometry, 'base_state', _drop, INPUT_QOS, raw=True),
              node.create_subscription(JointState, 'joint_states', answer, INPUT_QOS,
                                       raw=True))
    gc.freeze()
    try:
        serve(node, stop, executor, inputs, wake_on=inputs[1:])
    finally:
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


class _ProcessProbe:
    """Samples of a process's CPU time and resident memory, read from /proc, at most one per
    ``SAMPLE_PERIOD``: ``samples`` holds (wall time [ns], CPU time [s], VmRSS [kB])."""

    def __init__(self, pid):
        self._stat = Path(f'/proc/{pid}/stat')
        self._status = Path(f'/proc/{pid}/status')
        self._next = 0.0
        self.samples = []

    def poll(self):
        """Take a sample when one is due (the process may have ended: then none)."""
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + SAMPLE_PERIOD
        try:
            # utime and stime, fields 14 and 15, counted after the parenthesised command name
            fields = self._stat.read_text().rsplit(')', 1)[1].split()
            rss = next(line for line in self._status.read_text().splitlines()
                       if line.startswith('VmRSS:'))
        except (OSError, StopIteration):
            return
        cpu = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
        self.samples.append((time.time_ns(), cpu, int(rss.split()[1])))


def _usage(samples, receipts_ns, start_ns):
    """CPU time per output [ms], CPU share [% of one core] and resident memory at the start
    and the end [MB] over the samples from ``start_ns`` to the last receipt (wall times)."""
    inside = [s for s in samples if receipts_ns.size and start_ns <= s[0] <= receipts_ns[-1]]
    if len(inside) < 2:
        return {'cpu_ms_per_tick': float('nan'), 'cpu_percent': float('nan'),
                'rss_start_mb': float('nan'), 'rss_end_mb': float('nan')}
    (t0, cpu0, rss0), (t1, cpu1, rss1) = inside[0], inside[-1]
    ticks = int(np.count_nonzero((receipts_ns > t0) & (receipts_ns <= t1)))
    return {'cpu_ms_per_tick': (cpu1 - cpu0) * 1e3 / ticks if ticks else float('nan'),
            'cpu_percent': (cpu1 - cpu0) * 100.0 / ((t1 - t0) * 1e-9),
            'rss_start_mb': rss0 / 1024.0, 'rss_end_mb': rss1 / 1024.0}


def measure(server_args, rate, seconds, full_output, load_args, warmup=WARMUP,
            instrument_priority=0):
    """Run the load (``load_args``: :func:`load_arguments`) against one server; return its
    figures. Both children end in any case. ``instrument_priority`` > 0: the load and this
    process's receiving under SCHED_FIFO at that priority (the server keeps normal scheduling).

    Only the outputs of joint states after the first ``warmup`` seconds count (the first
    ones meet the start-up of DDS: a reliable match still being completed, the one-off hold
    described at ``WARMUP``). ``largest_gap_ms`` is the longest
    time between the stamps of two consecutive outputs counted, ``gap_at_s`` where it began;
    the CPU and memory figures are those of :func:`_usage` over the same window.
    """
    server = _child(server_args)
    load = None
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        load, received, samples = _receive(
            context, server, rate, seconds, full_output,
            lambda: _child([__file__, 'publish', str(rate), str(seconds), str(warmup),
                            *load_args, str(instrument_priority)]), instrument_priority)
        load_output = _stop(load)
    finally:
        if load is not None:
            _stop(load)
        _stop(server)
        rclpy.try_shutdown(context=context)
    if load.returncode != 0:
        raise RuntimeError(f'the load publisher failed: {load_output}')
    sent, first_stamp_ns, dropped = (int(x) for x in load_output.split()[-3:])
    counted = np.array([row for row in received if row[0] >= first_stamp_ns],
                       dtype=np.int64).reshape(-1, 3)
    stamps = counted[:, 0]
    receipts = stamps + counted[:, 1]
    lat = counted[:, 1] * 1e-6
    delivered = counted[:, 2] * 1e-6
    gaps = np.diff(stamps) * 1e-6
    gap = int(np.argmax(gaps)) if gaps.size else 0
    # The largest latency [ms] in each PROFILE_STEP of the window, by the outputs' stamps.
    slot = (stamps - first_stamp_ns) // int(PROFILE_STEP * 1e9)
    profile = [float(lat[slot == i].max()) if np.any(slot == i) else float('nan')
               for i in range(math.ceil(seconds / PROFILE_STEP))]
    return {'sent': sent, 'load_dropped': dropped, 'received': len(lat),
            'skipped': sent - len(lat),
            'output_rate_hz': len(lat) / seconds,
            'warmup_s': warmup, 'warmup_received': len(received) - len(lat),
            'largest_gap_ms': float(gaps[gap]) if gaps.size else float('nan'),
            'gap_at_s': float((stamps[gap] - first_stamp_ns) * 1e-9) if gaps.size else 0.0,
            'p50_ms': float(np.percentile(lat, 50)) if len(lat) else float('nan'),
            'p99_ms': float(np.percentile(lat, 99)) if len(lat) else float('nan'),
            'delivered_p50_ms': float(np.percentile(delivered, 50)) if len(lat) else float('nan'),
            'delivered_p99_ms': float(np.percentile(delivered, 99)) if len(lat) else float('nan'),
            'max_ms_by_step': profile,
            **_usage(samples, receipts, first_stamp_ns)}


def _receive(context, server, rate, seconds, full_output, start_load, priority=0):
    """Receive the server's outputs while the load runs; return (load process, [(stamp [ns],
    latency [ns], delivery latency [ns])], the server's samples of :class:`_ProcessProbe`).
    ``priority`` > 0: every thread of this process under SCHED_FIFO at that priority while it
    receives (after the children are started, so that they do not inherit it), then normal
    scheduling again.
    Latency runs from the stamp to this process's callback; delivery latency to DDS's
    reception of the sample in this process (its ``received_timestamp``), before it waits for
    the callback: the part that is the server's and the transport's, not this instrument's.

    The receiver is an instrument too: raw subscriptions (the stamp read from the CDR bytes)
    served by the node's own lean loop, so that it takes as little of the two cores as it can.
    """
    node = rclpy.create_node('ffm_bench_receiver', context=context)
    latencies = []

    def received(raw, info):
        now = time.time_ns()
        stamp = stamp_ns_from_cdr(raw)
        latencies.append((stamp, now - stamp, info['received_timestamp'] - stamp))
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
    probe = _ProcessProbe(server.pid)
    end = time.monotonic() + seconds + 40.0
    drain_end = []

    def done():
        """After the load has ended (or the time is up), one more second for the last ones."""
        probe.poll()
        now = time.monotonic()
        if not drain_end:
            if load.poll() is None and now < end:
                return False
            drain_end.append(now + 1.0)
        return now >= drain_end[0]
    gc.freeze()
    if priority and (refused := set_fifo_priority(priority)):
        raise RuntimeError(f'receiver: {refused}')
    try:
        spin_with_fast_inputs(node, subscriptions, _Until(done), wake_on=subscriptions[:1])
    finally:
        if priority:
            _normal_scheduling()
    node.destroy_node()
    return load, latencies, probe.samples


def _normal_scheduling():
    """Every thread of this process back under SCHED_OTHER (from :func:`set_fifo_priority`)."""
    for tid in (int(t) for t in os.listdir('/proc/self/task')):
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except ProcessLookupError:
            continue  # a thread that ended meanwhile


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


# Rows of a run by key: the relay, then the node with each serving loop measured in it.
LABELS = {'relay': 'relay (base)', 'dynamics': 'dynamics lean',
          'dynamics_single_threaded': 'dyn. single_thr', 'dynamics_events': 'dynamics events',
          'io_relay_lean': 'I/O relay lean', 'io_relay_single_threaded': 'I/O relay s_thr',
          'io_relay_events': 'I/O relay events', 'dynamics_all': 'dyn. lean, all',
          'dynamics_plain': 'dyn. instr. norm'}
#: The node's row measured against each I/O relay's in the I/O run.
IO_PAIRS = {f'io_relay_{executor}': 'dynamics' if executor == 'lean' else f'dynamics_{executor}'
            for executor in EXECUTORS}


def _io_verdicts(rows):
    """Per executor, the node's ratios to the I/O relay's and whether each target is met."""
    verdicts = {}
    for relay_key, node_key in IO_PAIRS.items():
        relay, node = rows[relay_key], rows[node_key]
        ratios = {key: node[key] / relay[key] for key in IO_TARGETS}
        verdicts[node_key] = {'ratios': ratios, 'met': all(
            ratios[key] <= limit for key, limit in IO_TARGETS.items())}
    return verdicts


def _io_table(verdicts):
    """Print the I/O run's ratios and targets; return whether every target is met."""
    for node_key, verdict in verdicts.items():
        r = verdict['ratios']
        print(f'ratio {LABELS[node_key]} / its I/O relay: CPU per tick '
              f'{r["cpu_ms_per_tick"]:.2f}x, p50 {r["p50_ms"]:.2f}x, p99 {r["p99_ms"]:.2f}x '
              f'(targets {IO_TARGETS["cpu_ms_per_tick"]:g}x, {IO_TARGETS["p50_ms"]:g}x, '
              f'{IO_TARGETS["p99_ms"]:g}x): {"met" if verdict["met"] else "NOT met"}')
    return all(verdict['met'] for verdict in verdicts.values())


def _overload_table(rows, instrument_priority):
    """Print the overload run: the served ticks' latency with each backlog; return whether
    the default's p99 is under the target."""
    instruments = (f'under SCHED_FIFO {instrument_priority} but in the last row'
                   if instrument_priority else 'at normal priority')
    print(f'\noverload: joint states at {OVERLOAD_RATE:g} Hz, all outputs subscribed; the '
          f'load and the receiver {instruments}, the node at normal priority')
    print(f'{"":16}{"sent":>7}{"served":>8}{"not served":>11}{"p50 ms":>9}{"p99 ms":>9}'
          f'{"max ms":>9}{"delivered p50":>15}{"p99":>8}')
    for key, r in rows.items():
        print(f'{LABELS[key]:16}{r["sent"]:7d}{r["received"]:8d}{r["skipped"]:11d}'
              f'{r["p50_ms"]:9.3f}{r["p99_ms"]:9.3f}{max(r["max_ms_by_step"]):9.3f}'
              f'{r["delivered_p50_ms"]:15.3f}{r["delivered_p99_ms"]:8.3f}')
    # Judged at delivery: this receiver, Python taking three topics at a few kHz on the cores
    # the node and the load share, can fall tens of ms behind its own DDS reader (its
    # callback's p99) while every output reached it in time.
    met = rows['dynamics']['delivered_p99_ms'] < OVERLOAD_P99_MS
    print(f'target: backlog newest, p99 of the served ticks at delivery under '
          f'{OVERLOAD_P99_MS:g} ms: {"met" if met else "NOT met"}')
    return met


def _first_seconds_table(rows, seconds):
    """Print the largest latency in each step of the first seconds, relay beside node."""
    print(f'\nfirst {seconds:g} s after the load starts (no warm-up): the largest '
          f'latency [ms] in each {PROFILE_STEP:g} s')
    for key, r in rows.items():
        print(f'{LABELS[key]:16}' + ''.join(f'{x:7.1f}' for x in r['max_ms_by_step']))
    # A hold of deliveries shows as a latency, samples lost in one as a gap between the stamps
    # of two consecutive outputs (the node ticks each here, backlog all, as the relays answer
    # each: with newest it would shed the joint states a hold queued up).
    for key, r in rows.items():
        print(f'{LABELS[key]:16}{r["received"]} of {r["sent"]} answered; largest gap '
              f'{r["largest_gap_ms"]:.1f} ms, {r["gap_at_s"]:.2f} s in')


def _table(title, rows, rate):
    """Print one run's rows (``relay`` first) side by side, its notes, ratios and target."""
    print(f'\n{title}')
    print(f'{"":16}{"sent":>7}{"outputs":>9}{"skipped":>9}{"rate Hz":>9}{"p50 ms":>9}'
          f'{"p99 ms":>9}{"CPU ms/tick":>13}{"CPU %":>7}{"RSS MB":>8}')
    for key, r in rows.items():
        print(f'{LABELS[key]:16}{r["sent"]:7d}{r["received"]:9d}{r["skipped"]:9d}'
              f'{r["output_rate_hz"]:9.1f}{r["p50_ms"]:9.3f}{r["p99_ms"]:9.3f}'
              f'{r["cpu_ms_per_tick"]:13.3f}{r["cpu_percent"]:7.1f}{r["rss_end_mb"]:8.1f}')
    for key, r in rows.items():
        if r['load_dropped']:
            print(f'  {LABELS[key]}: the load stalled and dropped {r["load_dropped"]} of its '
                  'slots (not counted as sent)')
        if r['skipped']:
            print(f'  {LABELS[key]}: {r["skipped"]} outputs missing; the longest stamp gap, '
                  f'{r["largest_gap_ms"]:.1f} ms, at {r["gap_at_s"]:.1f} s')
    relay = rows['relay']
    for key, r in rows.items():
        if key != 'relay':
            print(f'ratio {LABELS[key]} / relay: p50 {r["p50_ms"] / relay["p50_ms"]:.2f}x, '
                  f'p99 {r["p99_ms"] / relay["p99_ms"]:.2f}x, CPU per tick '
                  f'{r["cpu_ms_per_tick"] / relay["cpu_ms_per_tick"]:.2f}x')
    node = rows['dynamics']
    print(f'target: {rate:g} Hz sustained, no tick skipped, p99 under 2 ms: '
          f'{"met" if node["skipped"] == 0 and node["p99_ms"] < 2.0 else "NOT met"}')


def _memory(row, rate, seconds):
    """Print the memory run's figures and PASS or FAIL; return whether it passed."""
    growth = row['rss_end_mb'] - row['rss_start_mb']
    passed = growth < MEMORY_GROWTH_LIMIT
    print(f'\nmemory: the node (lean loop) at {rate:g} Hz for {seconds:g} s: resident '
          f'{row["rss_start_mb"]:.1f} MB after the warm-up, {row["rss_end_mb"]:.1f} MB at the '
          f'end, growth {growth:+.2f} MB (limit {MEMORY_GROWTH_LIMIT:g} MB): '
          f'{"PASS" if passed else "FAIL"}')
    if row['skipped']:
        print(f'  {row["skipped"]} outputs missing of {row["sent"]}')
    return passed


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='input rate [Hz]')
    parser.add_argument('--seconds', type=float, default=10.0, help='load duration [s]')
    parser.add_argument('--memory-seconds', type=float, default=60.0,
                        help='load duration of the memory run [s]; 0 = no memory run')
    parser.add_argument('--priority', type=int, default=0,
                        help='SCHED_FIFO priority of the tuned run (1-99); 0 (default) = '
                        'normal scheduling there too')
    parser.add_argument('--cpu-latency', type=int, default=0,
                        help='CPU wake-up latency [us] held in the tuned run; -1 = no request')
    parser.add_argument('--all-outputs', action='store_true',
                        help='also receive ~/self_motion and ~/reduced_dynamics (the receiver '
                        'then competes for the two cores too)')
    parser.add_argument('--robot', default='panda', choices=sorted(ROBOTS),
                        help="the node's robot by name (default panda)")
    parser.add_argument('--results', type=Path, default=None,
                        help=f'JSON file to write (default {RESULTS}, node_ROBOT.json beside it '
                        'for another robot)')
    args = parser.parse_args()
    if args.rate <= 0 or args.seconds <= 0 or args.memory_seconds < 0:
        parser.error('--rate and --seconds must be > 0, --memory-seconds >= 0')
    if args.results is None:
        args.results = RESULTS if args.robot == 'panda' else RESULTS.with_name(
            f'node_{args.robot}.json')
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    script = str(Path(__file__).resolve())
    load_args = load_arguments(args.robot)
    node_args = ['-m', 'ffm_dynamics.nodes.dynamics_node', '--ros-args',
                 '--params-file', str(config_file(args.robot)), '-p', f'robot:={args.robot}']
    # At a steady rate the node ticks every input as the relays answer each (backlog all);
    # the overload run measures the default, which sheds.
    every = [*node_args, '-p', 'backlog:=all']
    runs = {'normal': {'relay': [script, 'relay', '0', '-1'], 'dynamics': every,
                       'dynamics_single_threaded': [*every, '-p', 'executor:=single_threaded'],
                       'dynamics_events': [*every, '-p', 'executor:=events']}}
    io_runs = {}
    for relay_key, node_key in IO_PAIRS.items():
        executor = relay_key.removeprefix('io_relay_')
        io_runs[relay_key] = [script, 'io_relay', executor, args.robot]
        io_runs[node_key] = [*every, '-p', f'executor:={executor}']
    priority, latency, refusals = args.priority, args.cpu_latency, []
    if priority and (refused := _refusal(priority, -1)):
        priority, refusals = 0, refusals + [refused]
    if latency >= 0 and (refused := _refusal(0, latency)):
        latency, refusals = -1, refusals + [refused]
    if instrument_refusal := _refusal(INSTRUMENT_PRIORITY, -1):
        refusals.append(f'the overload run\'s instruments at normal priority: '
                        f'{instrument_refusal}')
    tuning = ([f'SCHED_FIFO {priority}'] if priority else []) + (
        [f'cpu_dma_latency {latency} us'] if latency >= 0 else [])
    if tuning:
        runs['tuned'] = {'relay': [script, 'relay', str(priority), str(latency)],
                         'dynamics': [*every, '-p', f'thread_priority:={priority}',
                                      '-p', f'cpu_dma_latency:={latency}']}
    machine = run_machine()
    results = {'robot': args.robot, 'rate_hz': args.rate, 'seconds': args.seconds,
               'tuning': ', '.join(tuning) or 'none', 'machine': machine}
    print(f'node benchmark, {args.robot}: {args.rate:g} Hz joint_states + base_state for '
          f"{args.seconds:g} s from another process; {machine['cpu']}, {machine['cores']} "
          f"cores, 1-minute load {machine['load_1min']:.1f}")
    titles = {'normal': "the node's defaults (normal scheduling, no CPU latency request) with "
                        'each serving loop',
              'tuned': f"real-time tuned ({', '.join(tuning)}) relay and node"}
    for name, servers in runs.items():
        rows = {key: measure(server_args, args.rate, args.seconds,
                             full_output=args.all_outputs and key != 'relay', load_args=load_args)
                for key, server_args in servers.items()}
        results[name] = rows
        _table(f'{titles[name]} (load and receiver: normal)', rows, args.rate)
    rows = {key: measure(server_args, args.rate, args.seconds, full_output=True,
                         load_args=load_args) for key, server_args in io_runs.items()}
    _table('I/O relays (the three outputs, pre-made) and the node, each serving loop, all '
           'outputs subscribed', {'relay': results['normal']['relay'], **rows}, args.rate)
    verdicts = _io_verdicts(rows)
    results['io'] = {**rows, 'verdicts': verdicts}
    io_met = _io_table(verdicts)
    overload_seconds = min(OVERLOAD_SECONDS, args.seconds)
    instruments = 0 if instrument_refusal else INSTRUMENT_PRIORITY
    rows = {'dynamics': measure(node_args, OVERLOAD_RATE, overload_seconds, full_output=True,
                                load_args=load_args, instrument_priority=instruments),
            'dynamics_all': measure([*node_args, '-p', 'backlog:=all'], OVERLOAD_RATE,
                                    overload_seconds, full_output=True, load_args=load_args,
                                    instrument_priority=instruments)}
    if instruments:
        rows['dynamics_plain'] = measure(node_args, OVERLOAD_RATE, overload_seconds,
                                         full_output=True, load_args=load_args)
    overload_met = _overload_table(rows, instruments)
    results['overload'] = {**rows, 'rate_hz': OVERLOAD_RATE, 'p99_target_ms': OVERLOAD_P99_MS,
                           'instrument_priority': instruments, 'met': overload_met}
    first = min(FIRST_SECONDS, args.seconds)
    rows = {'relay': measure([script, 'relay', '0', '-1'], args.rate, first,
                             full_output=False, load_args=load_args, warmup=0.0),
            'io_relay_lean': measure(io_runs['io_relay_lean'], args.rate, first,
                                     full_output=True, load_args=load_args, warmup=0.0),
            'dynamics': measure(every, args.rate, first, full_output=True,
                                load_args=load_args, warmup=0.0)}
    _first_seconds_table(rows, first)
    results['first_seconds'] = {**rows, 'step_s': PROFILE_STEP}
    passed = io_met and overload_met
    if args.memory_seconds:
        row = measure(every, args.rate, args.memory_seconds, full_output=args.all_outputs,
                      load_args=load_args)
        memory_passed = _memory(row, args.rate, args.memory_seconds)
        passed = passed and memory_passed
        results['memory'] = {'seconds': args.memory_seconds, 'limit_mb': MEMORY_GROWTH_LIMIT,
                             'growth_mb': row['rss_end_mb'] - row['rss_start_mb'],
                             'passed': memory_passed, 'dynamics': row}
    for refused in refusals:
        print(f'\nnot tuned: {refused}')
    args.results.parent.mkdir(parents=True, exist_ok=True)
    results['passed'] = passed
    args.results.write_text(json.dumps(results, indent=2) + '\n')
    return 0 if passed else 1


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == 'publish':
        publish(float(sys.argv[2]), float(sys.argv[3]), start_delay=1.0,
                warmup=float(sys.argv[4]), base_frame=sys.argv[5],
                joint_names=sys.argv[6].split(','),
                q_arm=[float(q) for q in sys.argv[7].split(',')], priority=int(sys.argv[8]))
    elif len(sys.argv) > 1 and sys.argv[1] == 'relay':
        relay(int(sys.argv[2]), int(sys.argv[3]))
    elif len(sys.argv) > 1 and sys.argv[1] == 'io_relay':
        io_relay(sys.argv[2], sys.argv[3])
    elif len(sys.argv) > 1 and sys.argv[1] == 'probe':
        sys.exit('; '.join(_tune(int(sys.argv[2]), int(sys.argv[3]))[1]) or None)
    else:
        sys.exit(main())
