# SPDX-License-Identifier: Apache-2.0
"""``ffm-record``: write what is heard on some topics into a new bag, like ``ros2 bag record``.

    ffm-record OUT --topics T [T ...] [--storage mcap|sqlite3] [--duration S]

For machines without rosbag2. Each topic is subscribed once a publisher of it appears, with
its type from the graph and a QoS adapted to the publishers as rosbag2 does: reliable when
every publisher offers reliable, best effort otherwise (so best-effort publishers are heard
too), transient local only when all of them offer it. Messages are written as the CDR bytes
taken, logged at their receipt time on the ROS clock [ns]. Ctrl-C (SIGINT) or SIGTERM, or
``--duration`` seconds from the first message recorded (so that discovery, however long it
takes, is not counted in them), ends the recording: what has been received is written, then
the bag is closed (rosbag2 layout, metadata version 9, MCAP by default). Exit 0, or 2 with one line
for a bad argument.
"""

import os
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ffm_dynamics.ros import stopping
from ffm_dynamics.runtime.cli import OneLineParser

from .bagio import STORAGES, add_topic, message_class, open_writer, run_cli

__all__ = ['Recorder', 'main', 'recording_qos']

PROG = 'ffm-record'
DISCOVERY_PERIOD = 0.05  # [s] how often the graph is looked at for new publishers
DEPTH = 1000  # [messages] subscription queue: a long pause of the writer loses nothing
DRAIN_SPINS = 50  # at most this many idle-free spins to take what arrived before the stop


def recording_qos(publishers_info) -> QoSProfile:
    """A subscription QoS that every publisher in ``publishers_info`` matches."""
    profiles = [info.qos_profile for info in publishers_info]
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    transient = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        depth=DEPTH, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


class Recorder:
    """Subscribe to ``topics`` as they appear and write every message taken to ``writer``."""

    def __init__(self, node, writer, topics):
        self.node = node
        self.writer = writer
        self.pending = list(topics)
        self.counts = {topic: 0 for topic in topics}
        self.first_monotonic = None
        """[s] ``time.monotonic()`` when the first message was taken; None before."""
        self.subscriptions = {}
        node.create_timer(DISCOVERY_PERIOD, self.discover)

    def discover(self):
        """Subscribe to every pending topic that now has a publisher."""
        if not self.pending:
            return
        types = dict(self.node.get_topic_names_and_types())
        for topic in list(self.pending):
            infos = self.node.get_publishers_info_by_topic(topic)
            if topic not in types or not infos:
                continue
            msgtype = types[topic][0]
            connection = add_topic(self.writer, topic, msgtype)
            qos = recording_qos(infos)
            self.subscriptions[topic] = self.node.create_subscription(
                message_class(msgtype), topic,
                lambda raw, topic=topic, conn=connection: self._write(topic, conn, raw),
                qos, raw=True)
            self.pending.remove(topic)
            self.node.get_logger().info(
                f'recording {topic} ({msgtype}, {qos.reliability.name.lower()})')

    def _write(self, topic, connection, raw):
        if self.first_monotonic is None:
            self.first_monotonic = time.monotonic()
        self.writer.write(connection, self.node.get_clock().now().nanoseconds, raw)
        self.counts[topic] += 1


def _parser():
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('output', help='bag directory to create')
    parser.add_argument('--topics', nargs='+', required=True, metavar='TOPIC',
                        help='absolute topic names to record')
    parser.add_argument('--storage', choices=sorted(STORAGES), default='mcap')
    parser.add_argument('--duration', type=float, default=0.0, metavar='S',
                        help='stop S seconds after the first message recorded [s]; 0 = '
                        'until interrupted')
    return parser


def _record(executor, recorder, duration, stop):
    def running():
        first = recorder.first_monotonic
        return duration <= 0.0 or first is None or time.monotonic() < first + duration
    while not stop.requested and running():
        executor.spin_once(timeout_sec=0.1)
    for _ in range(DRAIN_SPINS):
        before = sum(recorder.counts.values())
        executor.spin_once(timeout_sec=0.02)
        if sum(recorder.counts.values()) == before:
            break


def _run(argv):
    parser = _parser()
    args = parser.parse_args(argv)
    if not args.duration >= 0.0:  # NaN too
        parser.error(f'--duration {args.duration}: seconds >= 0 (0 = until interrupted)')
    topics = [t if t.startswith('/') else f'/{t}' for t in args.topics]
    writer = open_writer(args.output, args.storage)
    # Further signals are ignored too: what was received is always written and the bag closed.
    stop = stopping.init()
    node = rclpy.create_node(f'ffm_record_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        recorder = Recorder(node, writer, topics)
        _record(executor, recorder, args.duration, stop)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        writer.close()
    counts = ', '.join(f'{t}: {n}' for t, n in recorder.counts.items())
    print(f'{PROG}: {args.output}: {counts}')
    if recorder.pending:
        print(f'{PROG}: no publisher seen on {", ".join(recorder.pending)}', file=sys.stderr)
    return 0


def main(argv=None):
    """Console script ``ffm-record``."""
    sys.exit(run_cli(PROG, _run, argv))


if __name__ == '__main__':
    main()
