"""Serving a node whose input subscriptions run at 1 kHz: a lean wait loop beside the executor.

rclpy's executors rebuild their wait set and wrap every callback in a task on each wake-up:
about 0.15 ms of Python per message on these machines, and a ``spin_once`` that finds nothing
to do costs 0.3 ms (more under load). At 1 kHz on two input topics that is most of a core.

:func:`spin_with_fast_inputs` keeps one wait set of its own: the given fast subscriptions
(only those of ``wake_on``, the node's tick trigger, when given) and the node's other
request-driven entities (its timers, services, clients and other subscriptions). After each
wait it takes every fast message there is, one per subscription per round in the order given,
and calls their callbacks directly; only when one of the other entities is ready does it hand
the node to a ``SingleThreadedExecutor`` for one ``spin_once``, on the same thread, so no
callback ever runs concurrently with another. Parameter requests and timers (diagnostics) are
then served as soon as they are due, at no cost per tick. Guard conditions and waitables (QoS
event handlers) are left to the executor, which is also run every ``FULL_SERVICE_PERIOD``.

With ``wake_on``, a fast message on another subscription (a base state published just before
its joint state) is taken in the same wake-up as the next ``wake_on`` one, one wake-up per
tick instead of two; one that comes alone waits at most a ``SERVICE_PERIOD``. Both loops here
end within a ``SERVICE_PERIOD`` of the :class:`~ffm_dynamics.stopping.StopRequest` given being
set (or of the context shutting down).

It uses rclpy's wait-set binding (``rclpy.impl.implementation_singleton``), the one the
executors themselves use, as shipped with ROS 2 Jazzy's rclpy 7.x.
"""

import time
from contextlib import ExitStack

from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ['FULL_SERVICE_PERIOD', 'SERVICE_PERIOD', 'spin_until_stopped',
           'spin_with_fast_inputs']

#: Longest wait [s] of a loop here before it checks for a stop request, and of a fast message
#: not in ``wake_on`` before it is taken.
SERVICE_PERIOD = 0.01
#: Longest time [s] between two executor passes of :func:`spin_with_fast_inputs`: what its own
#: wait set leaves out (guard conditions, waitables such as QoS event handlers) waits that long.
FULL_SERVICE_PERIOD = 0.5
_SERVICE_PERIOD_NS = int(SERVICE_PERIOD * 1e9)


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
    woken by a message on one of ``wake_on`` (a subset of them; default all) or by another
    entity of the node being ready."""
    subscriptions = tuple(subscriptions)
    wake_on = subscriptions if wake_on is None else tuple(wake_on)
    context = node.context
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        with ExitStack() as handles:
            handles.enter_context(context.handle)
            for sub in subscriptions:
                handles.enter_context(sub.handle)
            while _serve_until_executor_due(node, subscriptions, wake_on, stop):
                executor.spin_once(timeout_sec=0.0)
    finally:
        executor.shutdown()


def _serve_until_executor_due(node, subscriptions, wake_on, stop):
    """Serve the fast subscriptions until the executor is due (True) or ``stop`` or a context
    shutdown (False). The node's other entities are gathered afresh on each call: only a
    callback, run by the executor in between, can add one."""
    context = node.context
    with _WaitSet(node, subscriptions, wake_on) as wait_set:
        next_full = time.monotonic() + FULL_SERVICE_PERIOD
        while context.ok() and not stop.requested:
            others_ready = wait_set.wait(_SERVICE_PERIOD_NS)
            _take_all(subscriptions, stop)
            if others_ready or time.monotonic() >= next_full:
                return True
    return False


class _WaitSet:
    """The lean loop's wait set: ``wake_on`` and the node's other timers, services, clients and
    subscriptions, whose handles it holds while in use (``with``)."""

    def __init__(self, node, fast, wake_on):
        fast = set(fast)
        others = [s.handle for s in node.subscriptions if s not in fast]
        self._subs = [s.handle for s in wake_on] + others
        self._others = others
        self._timers = [t.handle for t in node.timers]
        self._clients = [c.handle for c in node.clients]
        self._services = [s.handle for s in node.services]
        self._context = node.context
        self._handles = ExitStack()

    def __enter__(self):
        for handle in (*self._subs, *self._timers, *self._clients, *self._services):
            self._handles.enter_context(handle)
        self._other_pointers = {handle.pointer for handle in self._others}
        self._wait_set = _rclpy.WaitSet(len(self._subs), 0, len(self._timers),
                                        len(self._clients), len(self._services), 0,
                                        self._context.handle)
        return self

    def __exit__(self, *exc):
        self._wait_set.destroy_when_not_in_use()
        return self._handles.__exit__(*exc)

    def wait(self, timeout_ns):
        """Wait up to ``timeout_ns`` (less when a timer is due first); True when one of the
        node's other entities is ready for the executor."""
        wait_set = self._wait_set
        wait_set.clear_entities()
        for handle in self._subs:
            wait_set.add_subscription(handle)
        for handle in self._timers:
            wait_set.add_timer(handle)
        for handle in self._clients:
            wait_set.add_client(handle)
        for handle in self._services:
            wait_set.add_service(handle)
        wait_set.wait(timeout_ns)
        # Per tick: only the kinds the node has are asked for.
        if self._other_pointers and not self._other_pointers.isdisjoint(
                wait_set.get_ready_entities('subscription')):
            return True
        if self._services and wait_set.get_ready_entities('service'):
            return True
        if self._clients and wait_set.get_ready_entities('client'):
            return True
        if not self._timers:
            return False
        # rcl may report a cancelled timer; the executor runs only one that is ready.
        ready = wait_set.get_ready_entities('timer')
        return bool(ready) and any(h.pointer in ready and h.is_timer_ready()
                                   for h in self._timers)


def _take_all(subscriptions, stop):
    """Run the callback of every message ready on ``subscriptions``: rounds of one message per
    subscription, in the order given, until all are empty, so that a base state that arrived
    while a joint state was being served is taken before the next joint state, as the order of
    arrival has it. A stop request ends the rounds: inputs faster than the node can serve
    never leave the subscriptions empty."""
    took = True
    while took and not stop.requested:
        took = False
        for sub in subscriptions:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is not None:
                sub.callback(taken[0])
                took = True
