# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the node's in-process cost per joint state (``make bench``): input bytes in,
the three serialized outputs out, with no DDS, against the compiled floor of the same run.

The node's own path, as ``config/ffm_dynamics.yaml`` builds it (panda on a 100 kg bus): a base
state and a joint state per tick, as the simulator sends them at 1 kHz, each as the CDR bytes
a raw subscription takes, read by the compiled readers (:mod:`ffm_dynamics.runtime.cdr`: the
base state checked to its ``(q_base, v_base)``, the arm joints picked in model order), paired,
stepped and written as CDR bytes by the compiled tick
(:class:`~ffm_dynamics.runtime.session.Session` with ``compiled``,
:meth:`~ffm_dynamics.core.DynamicsCore.step_cdr_parts`). Beside it, in the same loop on the same
inputs: the library's path (the Python readers, the ``Tick`` of ``DynamicsCore.step``, written
by :class:`~ffm_dynamics.runtime.cdr_out.OutputWriter`, as ``ffm-analyze`` runs), and the
compiled floor (``CompiledTick.unavoidable``: the Pinocchio calls and the SVDs of a tick,
as ``bench_core.py`` measures it) at each input's state. Prints the medians of each part and
the ratio of the node's path to the floor; writes bench/results/pipeline.json; exits 1 when
that ratio is above :data:`TARGET_RATIO`.
"""

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from ffm_dynamics.bag.params_file import load_dynamics
from ffm_dynamics.core import Tier
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import (
    CompiledJointStateReader,
    base_state_from_cdr,
    compiled_base_q_v_from_cdr,
    joint_state_from_cdr,
)
from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics.runtime.inputs import JointStateReader
from ffm_dynamics.runtime.session import Served, Session
from ffm_dynamics_core_cpp import CompiledTick

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'ffm_dynamics.yaml'
RESULTS = Path(__file__).resolve().parent / 'results' / 'pipeline.json'
#: Target of issue 19: input bytes to the three serialized outputs, per joint state, at most
#: this multiple of the compiled floor.
TARGET_RATIO = 2.0
ROUNDS, STATES = 7, 400
Q_ARM = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
PERIOD_NS = 1_000_000  # 1 kHz
T0_NS = 1_800_000_000_000_000_000


def inputs(robot, count):
    """``count`` (base state, joint state) CDR pairs of one stamp each, 1 ms apart: the arm
    swinging about ``Q_ARM``, the base drifting and turning slowly (world frame)."""
    pairs = []
    names = list(robot.joint_names)
    for k in range(count):
        t = k * PERIOD_NS * 1e-9
        phase = 2.0 * np.pi * t + np.arange(len(names))
        stamp = stamp_from_ns(T0_NS + k * PERIOD_NS)
        joint = joint_state_msg(names, Q_ARM + 0.3 * np.sin(phase), 0.6 * np.pi * np.cos(phase),
                                np.zeros(len(names)), stamp)
        half = 0.05 * t
        base = odometry_msg((0.01 * t, 0.0, 0.0), (0.0, 0.0, np.sin(half), np.cos(half)),
                            (0.01, 0.0, 0.0), (0.0, 0.0, 0.1), stamp, 'world', robot.base_frame)
        pairs.append((serialize_message(base), serialize_message(joint)))
    return pairs


class TimedCore:
    """The core, its ``step`` and ``step_cdr_parts`` timed: the session's own share is the
    rest."""

    def __init__(self, core):
        self.core = core
        self.n = core.n
        self.step_ns = 0

    def step(self, q, v):
        """``core.step(q, v)``, its duration kept in :attr:`step_ns`."""
        start = time.perf_counter_ns()
        tick = self.core.step(q, v)
        self.step_ns = time.perf_counter_ns() - start
        return tick

    def step_cdr_parts(self, *args, **kwargs):
        """``core.step_cdr_parts(...)``, its duration kept in :attr:`step_ns`."""
        start = time.perf_counter_ns()
        outputs = self.core.step_cdr_parts(*args, **kwargs)
        self.step_ns = time.perf_counter_ns() - start
        return outputs

    def reset(self):
        """``core.reset()``."""
        self.core.reset()


def floor_states(robot, pairs):
    """Pinocchio's ``(q, v)`` of each input pair, for the compiled floor."""
    states = []
    for base_raw, joint_raw in pairs:
        base, joints = base_state_from_cdr(base_raw), joint_state_from_cdr(joint_raw)
        q = np.concatenate((base.position, base.quaternion, joints.position))
        states.append((robot.pinocchio_configuration(q),
                       np.concatenate((base.twist, joints.velocity))))
    return states


PARTS = ('node', 'decode_compiled', 'step_cdr', 'decode', 'pair_step', 'step', 'write',
         'floor')


def measure(robot, params, cores, pairs, rounds):
    """Per-joint-state timings [us] of each part of :data:`PARTS`, over ``rounds`` passes
    over ``pairs``: the node's path (``node``: the two inputs' bytes to a session, three
    outputs' bytes out; of it, ``step_cdr`` (``DynamicsCore.step_cdr_parts``) and, timed
    apart on the same bytes, the compiled readers' ``decode_compiled``), the library's
    (``decode`` by the Python readers, then ``pair_step``, of which ``step``, then
    ``write``) and the compiled ``floor``, interleaved input by input."""
    node_core, library_core = (TimedCore(core) for core in cores)
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    floor = CompiledTick(robot.model, tuple(robot.ee_frame_ids), tuple(Tier))
    states = floor_states(robot, pairs)
    floor.step(*states[0])  # the matrices its floor's SVDs take
    read_joint_state = CompiledJointStateReader(JointStateReader(robot.joint_names)).read
    timings = {part: [] for part in PARTS}
    clock = time.perf_counter_ns
    for _ in range(rounds):
        sessions = []
        for core, cdr in ((node_core, True), (library_core, False)):
            core.reset()
            sessions.append(Session(core, robot.joint_names, world_frame=params.world_frame,
                                    stale_timeout=params.stale_timeout, compiled=cdr))
        node, library = sessions
        for (base_raw, joint_raw), (q, v) in zip(pairs, states):
            t0 = clock()
            node.base_state(base_raw)
            served = node.joint_state(joint_raw)
            t1 = clock()
            assert isinstance(served, Served) and served.outputs.reduced_dynamics, served
            step_cdr_ns = node_core.step_ns
            compiled_base_q_v_from_cdr(base_raw)
            read_joint_state(joint_raw)
            t2 = clock()
            base = base_state_from_cdr(base_raw)
            joints = joint_state_from_cdr(joint_raw)
            t3 = clock()
            library.base_state(base)
            served = library.joint_state(joints)
            t4 = clock()
            assert isinstance(served, Served), served
            tick, stamp_ns = served.tick, served.stamp_ns
            writer.conditioning(tick, stamp_ns)
            writer.self_motion(tick, stamp_ns)
            writer.reduced_dynamics(tick, stamp_ns, served.world_frame, served.q_base,
                                    served.v_base)
            t5 = clock()
            floor.unavoidable(q, v)
            t6 = clock()
            for part, ns in (('node', t1 - t0), ('decode_compiled', t2 - t1),
                             ('step_cdr', step_cdr_ns), ('decode', t3 - t2),
                             ('pair_step', t4 - t3), ('step', library_core.step_ns),
                             ('write', t5 - t4), ('floor', t6 - t5)):
                timings[part].append(ns * 1e-3)
    return timings


def main(argv=None):
    """Measure, print the table, write the JSON; exit 1 when over :data:`TARGET_RATIO`."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rounds', type=int, default=ROUNDS,
                        help=f'passes over the {STATES} input pairs (default {ROUNDS})')
    parser.add_argument('--results', type=Path, default=RESULTS, help='JSON file to write')
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f'--rounds {args.rounds}: at least 1')
    at_start = machine()
    robot, params, node_core = load_dynamics(CONFIG)
    library_core = load_dynamics(CONFIG)[2]
    pairs = inputs(robot, STATES)
    timings = measure(robot, params, (node_core, library_core), pairs, args.rounds)
    at_end = machine()
    med = {part: float(np.median(values)) for part, values in timings.items()}
    total = {'node': med['node'],
             'library': float(np.median(np.sum([timings[p] for p in
                                                 ('decode', 'pair_step', 'write')], axis=0)))}
    ratio = total['node'] / med['floor']
    calls = args.rounds * STATES
    print(f'pipeline bench: one joint state (and its base state) from CDR bytes to the three '
          f'serialized outputs, in-process, median of {calls} each, same run')
    print(f'machine: {at_start["cpu"]}, {at_start["cores"]} cores, 1-minute load '
          f'{at_start["load_1min"]:.1f} at the start, {at_end["load_1min"]:.1f} at the end')
    print(f'{"":<52}{"median [us]":>12}')
    rows = (('node: bytes in, 3 outputs out (Session, compiled)', med['node']),
            ('  of which decode (compiled readers, apart)', med['decode_compiled']),
            ('  of which DynamicsCore.step_cdr_parts', med['step_cdr']),
            ('library: decode (Python readers)', med['decode']),
            ('library: pair + step (Session, Tick)', med['pair_step']),
            ('  of which DynamicsCore.step', med['step']),
            ('library: write (OutputWriter, 3 outputs)', med['write']),
            ('total, the library\'s path', total['library']),
            ('compiled floor (CompiledTick.unavoidable)', med['floor']))
    for label, value in rows:
        print(f'{label:<52}{value:>12.1f}')
    print(f'ratio node\'s path / compiled floor: {ratio:.2f}')
    met = ratio <= TARGET_RATIO
    print(f'target: the node\'s path at most {TARGET_RATIO:g}x the compiled floor: '
          + ('met' if met else f'NOT met ({ratio:.2f}x; of the path: decode '
             f'{med["decode_compiled"] / total["node"]:.0%}, step_cdr '
             f'{med["step_cdr"] / total["node"]:.0%}, the session\'s own share '
             f'{(med["node"] - med["step_cdr"] - med["decode_compiled"]) / total["node"]:.0%})'))
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps({
        'robot': robot.source, 'calls': calls, 'median_us': med, 'total_us': total,
        'ratio_to_floor': ratio, 'target_ratio': TARGET_RATIO, 'met': met,
        'python': platform.python_version(), 'numpy': np.__version__,
        'machine': {**at_start, 'load_1min_end': at_end['load_1min']},
    }, indent=2) + '\n')
    print(f'wrote {args.results}')
    return 0 if met else 1


if __name__ == '__main__':
    sys.exit(main())
