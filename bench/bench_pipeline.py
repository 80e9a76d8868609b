# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the node's in-process cost per joint state (``make bench``): input bytes in,
the three serialized outputs out, with no DDS.

The node's own path, as ``config/ffm_dynamics.yaml`` builds it (panda on a 100 kg bus): a base
state and a joint state per tick, as the simulator sends them at 1 kHz, each as the CDR bytes
a raw subscription takes, decoded (:mod:`ffm_dynamics.runtime.cdr`), paired and stepped
(:class:`~ffm_dynamics.runtime.session.Session`), and the outputs written as CDR bytes
(:class:`~ffm_dynamics.runtime.cdr_out.OutputWriter`). Beside it, in the same loop on the same
ticks, the message path the writer replaces: rclpy messages filled field by field (the tests'
reference, ``tests/helpers/output_messages.py``) and serialized by rclpy. Prints the medians
of each part and the ratio of the two output paths; writes bench/results/pipeline.json.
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
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.runtime.cdr import base_state_from_cdr, joint_state_from_cdr
from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics.runtime.session import Served, Session

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))  # the message fillers, the writer's reference

from helpers.output_messages import (  # noqa: E402
    fill_conditioning,
    fill_reduced_dynamics,
    fill_self_motion,
    new_outputs,
)

CONFIG = ROOT / 'config' / 'ffm_dynamics.yaml'
RESULTS = Path(__file__).resolve().parent / 'results' / 'pipeline.json'
#: Target of issue 14: input bytes to the three serialized outputs, per joint state [us].
TARGET_US = 80.0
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
    """The core, its ``step`` timed: the session's own share of pair + step is the rest."""

    def __init__(self, core):
        self.core = core
        self.step_ns = 0

    def step(self, q, v):
        """``core.step(q, v)``, its duration kept in :attr:`step_ns`."""
        start = time.perf_counter_ns()
        tick = self.core.step(q, v)
        self.step_ns = time.perf_counter_ns() - start
        return tick

    def reset(self):
        """``core.reset()``."""
        self.core.reset()


def measure(robot, params, core, pairs, rounds):
    """Per-joint-state timings [us] of each part, over ``rounds`` passes over ``pairs``;
    ``step`` is the core's share of ``pair_step``."""
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    messages = new_outputs(robot.joint_names, robot.base_frame, params.world_frame)
    parts = ('decode', 'pair_step', 'write', 'fill', 'serialize')
    timings = {part: [] for part in (*parts, 'step')}
    timed = TimedCore(core)
    clock = time.perf_counter_ns
    for _ in range(rounds):
        core.reset()
        session = Session(timed, robot.joint_names, world_frame=params.world_frame,
                          stale_timeout=params.stale_timeout)
        for base_raw, joint_raw in pairs:
            t0 = clock()
            base = base_state_from_cdr(base_raw)
            joints = joint_state_from_cdr(joint_raw)
            t1 = clock()
            session.base_state(base)
            served = session.joint_state(joints)
            t2 = clock()
            assert isinstance(served, Served), served
            tick, stamp_ns = served.tick, served.stamp_ns
            writer.conditioning(tick, stamp_ns)
            writer.self_motion(tick, stamp_ns)
            writer.reduced_dynamics(tick, stamp_ns, served.world_frame, served.q_base,
                                    served.v_base)
            t3 = clock()
            stamp = stamp_from_ns(stamp_ns)
            filled = (fill_conditioning(messages[0], tick, stamp),
                      fill_self_motion(messages[1], tick, stamp),
                      fill_reduced_dynamics(messages[2], tick, stamp, served.q_base,
                                            served.v_base))
            t4 = clock()
            for msg in filled:
                serialize_message(msg)
            t5 = clock()
            for part, start, end in zip(parts, (t0, t1, t2, t3, t4), (t1, t2, t3, t4, t5)):
                timings[part].append((end - start) * 1e-3)
            timings['step'].append(timed.step_ns * 1e-3)
    return timings


def main(argv=None):
    """Measure, print the table, write the JSON; exit 1 when over :data:`TARGET_US`."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rounds', type=int, default=ROUNDS,
                        help=f'passes over the {STATES} input pairs (default {ROUNDS})')
    parser.add_argument('--results', type=Path, default=RESULTS, help='JSON file to write')
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f'--rounds {args.rounds}: at least 1')
    robot, params, core = load_dynamics(CONFIG)
    pairs = inputs(robot, STATES)
    timings = measure(robot, params, core, pairs, args.rounds)
    med = {part: float(np.median(values)) for part, values in timings.items()}
    total = {'bytes': float(np.median(np.sum([timings[p] for p in
                                               ('decode', 'pair_step', 'write')], axis=0))),
             'messages': float(np.median(np.sum([timings[p] for p in
                                                  ('decode', 'pair_step', 'fill', 'serialize')],
                                                 axis=0)))}
    write_ratio = med['write'] / (med['fill'] + med['serialize'])
    calls = args.rounds * STATES
    print(f'pipeline bench: one joint state (and its base state) from CDR bytes to the three '
          f'serialized outputs, in-process, median of {calls} each, same run')
    print(f'{"":<40}{"median [us]":>12}')
    rows = (('decode (base + joint state CDR)', med['decode']),
            ('pair + step (Session)', med['pair_step']),
            ('  of which DynamicsCore.step', med['step']),
            ('write: OutputWriter, 3 outputs', med['write']),
            ('  instead: fill 3 messages', med['fill']),
            ('  instead: rclpy serialize_message', med['serialize']),
            ('total, outputs as bytes', total['bytes']),
            ('total, outputs as messages', total['messages']))
    for label, value in rows:
        print(f'{label:<40}{value:>12.1f}')
    print(f'ratio write / (fill + serialize): {write_ratio:.3f}')
    met = total['bytes'] <= TARGET_US
    print(f'target: at most {TARGET_US:g} us per joint state: '
          + ('met' if met else f'NOT met, over by {total["bytes"] - TARGET_US:.1f} us, '
             f'of the total: pair + step {med["pair_step"] / total["bytes"]:.0%}, the core\'s '
             f'step alone {med["step"] / total["bytes"]:.0%}'))
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps({
        'robot': robot.source, 'calls': calls, 'median_us': med, 'total_us': total,
        'write_over_fill_serialize': write_ratio, 'target_us': TARGET_US, 'met': met,
        'python': platform.python_version(), 'numpy': np.__version__,
        'machine': platform.machine(),
    }, indent=2) + '\n')
    print(f'wrote {args.results}')
    return 0 if met else 1


if __name__ == '__main__':
    sys.exit(main())
