# SPDX-License-Identifier: Apache-2.0
"""Ctrl-C and SIGTERM as a request to stop that the serving loops check, never an exception.

rclpy's own signal handlers chain to Python's, which raises ``KeyboardInterrupt`` wherever the
main thread happens to be. Inside pybind11 (an rclpy call converting its arguments or a taken
message) that comes out as an unrelated ``RuntimeError``, "Unable to convert call argument",
and a program stopped by Ctrl-C then fails. :func:`init` starts rclpy without its handlers and
installs :class:`StopRequest`'s, which only set a flag: every loop of the project's programs
waits at most a fraction of a second at a time and ends when the flag is set. A repeated
signal is the same request: a terminal's Ctrl-C reaches every process of its group and
``ros2 launch`` then forwards its own SIGINT, so each node gets two a few milliseconds apart,
and the second must not kill it in the middle of its shutdown. A program never escalates on
its own; whoever started it does (launch sends SIGTERM, then SIGKILL, on its own timeouts).
:func:`stop_process_group` is that other side: how the project's programs stop the ones they
started.
"""

import atexit
import os
import select
import signal
import subprocess

import rclpy
from rclpy import logging
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions

from ffm_dynamics.runtime.cli import exit_usage, prog_name, ros_arguments_error

__all__ = ['SIGNALS', 'StopRequest', 'init', 'stop_process_group']

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Set once SIGINT or SIGTERM has arrived; every later one is the same request (ignored)."""

    def __init__(self):
        # No lock may be taken in the handler: it runs in the main thread between two
        # bytecodes, possibly inside a wait on that very lock (``threading.Event.set`` there
        # deadlocks). A flag, and a pipe that sleepers select on, take none.
        self._requested = False
        self._wake_read, self._wake_write = os.pipe2(os.O_NONBLOCK | os.O_CLOEXEC)

    def install(self) -> 'StopRequest':
        """Handle ``SIGNALS`` from now on (call from the main thread)."""
        for signum in SIGNALS:
            signal.signal(signum, self._handle)
        atexit.register(_ignore_signals)
        return self

    def _handle(self, signum, frame):
        if not self._requested:
            self._requested = True
            os.write(self._wake_write, b'!')  # never read: it keeps every select woken

    @property
    def requested(self) -> bool:
        """Whether a stop has been requested."""
        return self._requested

    def sleep(self, seconds: float) -> bool:
        """Sleep ``seconds`` [s] or until the request is set; return whether it is."""
        if not self._requested:
            select.select([self._wake_read], [], [], max(0.0, seconds))
        return self._requested


def _ignore_signals():
    """At exit, ignore ``SIGNALS`` instead of handling them. The interpreter, finalizing
    after the exit handlers, puts the default action (ending the process) back on every
    signal with a Python handler, but leaves ignored ones ignored: a late repeat (launch
    forwarding Ctrl-C) cannot kill the process in its last moments. ``signal.signal`` runs
    the handlers of signals already pending before it changes one: none is lost."""
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def init(args=None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers; the returned request has ours. A
    command line rcl refuses (``-p name=value``, a missing ``--params-file``) ends the program
    with one line and exit status 2 (:mod:`ffm_dynamics.runtime.cli`)."""
    stop = StopRequest().install()
    # rcl logs its own "Failed to parse global arguments" before refusing: the one line below
    # says it all. An rcl level given by --log-level is set by the init, over this one.
    logging.set_logger_level('rcl', logging.LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:
        exit_usage(prog_name(), ros_arguments_error(str(exc)))
    if logging.get_logger_effective_level('rcl') == logging.LoggingSeverity.FATAL:
        logging.set_logger_level('rcl', logging.LoggingSeverity.UNSET)
    return stop


def stop_process_group(popen: subprocess.Popen, timeout: float) -> int:
    """Stop a child started with ``start_new_session=True`` and everything it started: SIGINT
    to its process group, as Ctrl-C would, then SIGKILL if it has not ended within
    ``timeout`` [s]. Returns its exit status (at once if it had already ended)."""
    if popen.poll() is None:
        os.killpg(popen.pid, signal.SIGINT)
        try:
            popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(popen.pid, signal.SIGKILL)
            popen.wait()
    return popen.returncode
