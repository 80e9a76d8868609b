"""Serving a node whose input subscriptions run at 1 kHz: a lean wait loop beside the executor.

rclpy's executors rebuild their wait set and wrap every callback in a task on each wake-up,
about 0.15 ms of Python per message on these machines: at 1 kHz on two input topics that is
most of a core. :func:`spin_with_fast_inputs` waits on the given subscriptions alone, then
takes every message there is, one per subscription per round in the order given, and calls
their callbacks directly; everything else of the node (parameter services, timers) is served by a
``SingleThreadedExecutor`` at most every ``SERVICE_PERIOD``, on the same thread, so no
callback ever runs concurrently with another. Given ``wake_on`` (the node's tick trigger,
``joint_states``), it wakes only for those: a base state published just before its joint
state is then taken in the same wake-up, one wake-up per tick instead of two, and one that
comes alone waits at most a ``SERVICE_PERIOD``. Both loops here end when the
:class:`~ffm_dynamics.stopping.StopRequest` given is set (or the context shuts down), within a
``SERVICE_PERIOD``.

It uses rclpy's wait-set binding (``rclpy.impl.implementation_singleton``), the one the
executors themselves use, as shipped with ROS 2 Jazzy's rclpy 7.x.
"""

import time
from contextlib import ExitStack

from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ['SERVICE_PERIOD', 'spin_until_stopped', 'spin_with_fast_inputs']

#: Longest wait between two services of the node's other entities [s]: parameter requests and
#: timers (diagnostics at 1 Hz) are answered within it.
SERVICE_PERIOD = 0.01


def spin_until_stopped(node, stop):
    """Serve ``node`` with a ``SingleThreadedExecutor`` until ``stop`` or a context shutdown."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop.requested:
            executor.spin_once(timeout_sec=SERVICE_PERIOD)
    finally:
        executor.shutdown()


def spin_with_fast_inputs(node, subscriptions, stop, wake_on=None):
    """Serve ``node`` until ``stop`` or a context shutdown; ``subscriptions`` by the lean loop,
    woken by a message on one of ``wake_on`` (a subset of them; default all)."""
    wake_on = tuple(subscriptions if wake_on is None else wake_on)
    context = node.context
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    wait_set = _rclpy.WaitSet(len(wake_on), 0, 0, 0, 0, 0, context.handle)
    timeout_ns = int(SERVICE_PERIOD * 1e9)
    next_service = time.monotonic()
    try:
        with ExitStack() as handles:
            handles.enter_context(context.handle)
            for sub in subscriptions:
                handles.enter_context(sub.handle)
            while context.ok() and not stop.requested:
                _serve_ready(wait_set, wake_on, subscriptions, timeout_ns)
                now = time.monotonic()
                if now >= next_service:
                    executor.spin_once(timeout_sec=0.0)
                    next_service = now + SERVICE_PERIOD
    finally:
        executor.shutdown()


def _serve_ready(wait_set, wake_on, subscriptions, timeout_ns):
    """Wait up to ``timeout_ns`` for a message on ``wake_on``; then run the callback of every
    message ready on ``subscriptions``."""
    wait_set.clear_entities()
    for sub in wake_on:
        wait_set.add_subscription(sub.handle)
    wait_set.wait(timeout_ns)
    # Rounds of one message per subscription, in the order given, until all are empty: a base
    # state that arrived while a joint state was being served is taken before the next joint
    # state, as the order of arrival has it.
    took = True
    while took:
        took = False
        for sub in subscriptions:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is not None:
                sub.callback(taken[0])
                took = True
