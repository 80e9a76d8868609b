# SPDX-License-Identifier: Apache-2.0
"""``ffm-replay``: publish a bag's messages with their original timing, like ``ros2 bag play``.

    ffm-replay BAG [--rate R] [--topics T [T ...]] [--loop]
               [--wait-for-subscribers N] [--wait-timeout S] [--settle S]

For machines without rosbag2. Messages go out as the CDR bytes the bag stores (stamps
untouched), in log-time order, message ``k`` at ``start + (log_k - log_0) / R`` on the
monotonic clock. Publishers are reliable and volatile (keep last 1000), which both reliable and
best-effort subscribers match. ``--wait-for-subscribers N`` holds the start until every
publisher has ``N`` matched subscriptions, then ``--settle`` seconds more, so that the far end
of a fresh DDS match is ready too before the first message (its first samples could be lost
otherwise); no subscriber in ``--wait-timeout`` seconds is an error. At the end it waits for
reliable subscribers to acknowledge everything and stays half a second more for best-effort
ones. ``--loop`` starts over at the end until interrupted (Ctrl-C or SIGTERM). Exit 0 when done
or interrupted; 2 with one line for a bad bag or argument, 1 when no subscriber came.
"""

import os
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ffm_dynamics.ros import stopping
from ffm_dynamics.runtime.cli import OneLineParser

from .bagio import BagError, message_class, messages, open_bag, run_cli

__all__ = ['main']

PROG = 'ffm-replay'
REPLAY_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
POLL = 0.01  # [s] graph polling period while waiting for subscribers
FLUSH_TIMEOUT = 5.0  # [s] at most this long for reliable subscribers to acknowledge the end
# [s] then stay this long: best-effort subscribers acknowledge nothing, and the last samples
# sit in this process's shared-memory segments until they have taken them.
LINGER = 0.5


def _parser():
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag to play (directory, or its .mcap / .db3 file)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (2 = twice as fast) [-]')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='play only these topics (default: all)')
    parser.add_argument('--loop', action='store_true', help='start over at the end')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='start once every topic has N matched subscriptions')
    parser.add_argument('--wait-timeout', type=float, default=30.0, metavar='S',
                        help='give up waiting for subscribers after S seconds')
    parser.add_argument('--settle', type=float, default=0.5, metavar='S',
                        help='seconds between the subscribers matching and the first message')
    return parser


def _select(reader, topics):
    connections = reader.connections
    if topics:
        present = {c.topic for c in connections}
        missing = [t for t in topics if t not in present]
        if missing:
            raise BagError(f'{reader.path}: no topic {", ".join(missing)} in the bag; its '
                           f'topics: {", ".join(sorted(present)) or "none"}')
        connections = [c for c in connections if c.topic in topics]
    if not connections:
        raise BagError(f'{reader.path}: no messages to play')
    return connections


def _wait_for_subscribers(publishers, count, timeout, stop):
    deadline = time.monotonic() + timeout
    for topic, pub in publishers.items():
        while pub.get_subscription_count() < count:
            if time.monotonic() > deadline:
                raise BagError(f'timed out after {timeout} s waiting for {count} '
                               f'subscriber(s) on {topic} (have {pub.get_subscription_count()})',
                               status=1)
            if stop.sleep(POLL):
                return


def _play(reader, connections, publishers, rate, stop):
    """Publish one pass of the bag, or until ``stop``; return the number of messages published."""
    start = time.monotonic()
    first = None
    count = 0
    for conn, log_ns, raw in messages(reader, connections):
        if first is None:
            first = log_ns
        delay = start + (log_ns - first) * 1e-9 / rate - time.monotonic()
        if stop.sleep(max(delay, 0.0)):
            break
        publishers[conn.topic].publish(bytes(raw))
        count += 1
    return count


def _run(argv):
    args = _parser().parse_args(argv)
    if not args.rate > 0.0:
        raise BagError(f'--rate {args.rate}: must be > 0')
    with open_bag(args.bag) as reader:
        connections = _select(reader, args.topics)
        types = {}
        for conn in connections:
            types.setdefault(conn.topic, message_class(conn.msgtype))
        stop = stopping.init()
        node = rclpy.create_node(f'ffm_replay_{os.getpid()}')
        try:
            publishers = {topic: node.create_publisher(cls, topic, REPLAY_QOS)
                          for topic, cls in types.items()}
            if args.wait_for_subscribers > 0:
                _wait_for_subscribers(publishers, args.wait_for_subscribers,
                                      args.wait_timeout, stop)
                stop.sleep(args.settle)
            total = 0
            while not stop.requested:
                total += _play(reader, connections, publishers, args.rate, stop)
                if not args.loop:
                    break
            if stop.requested:
                return 0
            for pub in publishers.values():
                pub.wait_for_all_acked(Duration(seconds=FLUSH_TIMEOUT))
            stop.sleep(LINGER)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(f'{PROG}: published {total} messages on {", ".join(sorted(types))}')
    return 0


def main(argv=None):
    """Console script ``ffm-replay``."""
    sys.exit(run_cli(PROG, _run, argv))


if __name__ == '__main__':
    main()
