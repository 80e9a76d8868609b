# SPDX-License-Identifier: Apache-2.0
"""Opening, reading and writing rosbag2 bags with ``rosbags``, every failure one line.

Bags are the rosbag2 Jazzy layout (a directory with ``metadata.yaml``, metadata version 9)
with MCAP storage by default or sqlite3. Message data stays CDR bytes, exactly as rosbag2
stores them and rclpy publishes or takes them raw; log times are integer nanoseconds.
"""

import importlib
import sqlite3
import struct
import sys
from contextlib import contextmanager
from pathlib import Path

from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError

from ffm_dynamics.runtime.cli import USAGE_STATUS

from .typestore import typestore

__all__ = ['BagError', 'STORAGES', 'message_class', 'open_bag', 'messages', 'open_writer',
           'add_topic', 'run_cli']

#: ``--storage`` choices.
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}

# What rosbags and its storage back-ends raise on a damaged file (a truncated MCAP chunk, a
# cut sqlite3 database, garbled YAML metadata).
_DAMAGED = (ReaderError, OSError, EOFError, ValueError, KeyError, IndexError, struct.error,
            sqlite3.Error, AssertionError)


class BagError(Exception):
    """A bag, file or argument that cannot be used; the message is the one line the user
    reads, ``status`` the exit status: 2 as for any bad argument, 1 for a run that failed."""

    def __init__(self, message: str, status: int = USAGE_STATUS):
        super().__init__(message)
        self.status = status


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``; :class:`BagError` when not installed."""
    package, _, name = msgtype.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f'unknown message type {msgtype!r}: no such message installed '
                       '(source env.sh, or leave the topic out)') from None


@contextmanager
def open_bag(path):
    """A ``rosbags`` :class:`Reader` on the bag at ``path`` (a directory or storage file)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml)')
    try:
        reader = Reader(path)
        reader.open()
    except _DAMAGED as exc:
        raise BagError(f'{path}: damaged or truncated bag ({_first_line(exc)})') from None
    try:
        yield reader
    finally:
        try:
            reader.close()
        except _DAMAGED:
            pass


def messages(reader, connections):
    """Yield ``(connection, log time [ns], CDR bytes)`` in log-time order; damage → BagError."""
    try:
        yield from reader.messages(connections=connections)
    except _DAMAGED as exc:
        raise BagError(f'{reader.path}: damaged or truncated bag ({_first_line(exc)})') from None


def open_writer(path, storage='mcap'):
    """An open :class:`Writer` of a new bag (metadata version 9) at ``path``."""
    try:
        writer = Writer(path, version=9, storage_plugin=STORAGES[storage])
        writer.open()
    except (WriterError, OSError) as exc:
        raise BagError(f'{path}: cannot write the bag ({_first_line(exc)})') from None
    return writer


def add_topic(writer, topic: str, msgtype: str, offered_qos_profiles=()):
    """Add a connection whose definition comes from :func:`typestore`."""
    store = typestore()
    if msgtype not in store.fielddefs:
        raise BagError(f'unknown message type {msgtype!r} on {topic}: no definition known')
    return writer.add_connection(topic, msgtype, typestore=store,
                                 offered_qos_profiles=offered_qos_profiles)


def _first_line(exc) -> str:
    text = str(exc).strip().splitlines()
    return f'{type(exc).__name__}: {text[0]}' if text else type(exc).__name__


def run_cli(prog: str, main, argv=None) -> int:
    """Run ``main(argv)``; a :class:`BagError` becomes ``prog: error: ...`` and its status."""
    try:
        return main(argv) or 0
    except BagError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        return 130
