# SPDX-License-Identifier: Apache-2.0
"""Run the core offline on a bag's joint and base states, as the dynamics node would.

The bag's messages are taken in log-time order (the order a recorder received them, the order
``ffm-replay`` sends them) and handed, as CDR bytes, to the node's own driver
(:class:`~ffm_dynamics.runtime.session.Session`), which pairs, validates, ticks and counts
exactly as the node does. Log times stand for arrival times: a joint state the session holds
for the base state of its stamp (``pair_wait``) is served by a base state logged before its
deadline or at the deadline, and the joint states logged meanwhile wait their turn, as they do
in the node's subscription while it waits on the base state alone. Each tick's three outputs
are written as CDR bytes by the node's own
:class:`~ffm_dynamics.runtime.cdr_out.OutputWriter`, stamped with the joint state's stamp and
logged when the node would serve it (the joint state's log time, or for one held, the log
time of the base state that served it or its deadline): the bag holds the bytes the node
publishes. Undecodable
bytes make the bag unusable (:class:`~ffm_dynamics.bag.bagio.BagError`).
"""

import csv
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from ffm_dynamics.runtime.cdr_out import OutputWriter
from ffm_dynamics.runtime.session import Pending, Rejected, Served, Session

from .bagio import BagError, add_topic, messages, open_bag, open_writer

__all__ = ['BASE_TOPIC', 'CSV_COLUMNS', 'GOLDEN_COLUMNS', 'JOINT_TOPIC', 'OUTPUT_TYPES',
           'Series', 'analyze', 'ee_columns', 'read_csv', 'write_csv']

JOINT_TOPIC = '/joint_states'
BASE_TOPIC = '/base_state'
JOINT_TYPE = 'sensor_msgs/msg/JointState'
BASE_TYPE = 'nav_msgs/msg/Odometry'
#: Output name (under the node's namespace) -> message type.
OUTPUT_TYPES = {'conditioning': 'ffm_dynamics_msgs/msg/Conditioning',
                'self_motion': 'ffm_dynamics_msgs/msg/SelfMotion',
                'reduced_dynamics': 'ffm_dynamics_msgs/msg/ReducedDynamics'}
#: The first columns of ``--csv``, whatever the robot; ``stamp_ns`` is the joint state's stamp
#: [ns], ``t`` seconds since the first tick's stamp, the others as in ``Conditioning`` and
#: ``SelfMotion``, with ``zeta`` and ``mu_k`` those of the first self-motion speed (0 for
#: r = 0), ``r`` the redundancy and ``limiting_ee`` the index of the EE limiting sigma_G. The
#: columns of each EE follow (:func:`ee_columns`).
CSV_COLUMNS = ('stamp_ns', 't', 'sigma_g', 'sigma_max', 'kappa', 'sigma_min_j', 'tier',
               'lambda_j', 'sigma_c2', 'sigma_c3', 'ticks_in_tier', 'zeta', 'mu_k', 'frozen',
               'r', 'limiting_ee')
#: Columns of the committed golden file.
GOLDEN_COLUMNS = ('stamp_ns', 'sigma_g', 'tier')


def ee_columns(ee_frames) -> tuple:
    """The CSV columns of each end effector, in the order of ``ee_frames``:
    ``sigma_block[FRAME]`` (sigma_min of its block of J_oplus) and ``sigma_held[FRAME]``
    (sigma_min with the other EEs held still about the CoM), as in ``Conditioning``."""
    return tuple(f'{kind}[{frame}]' for frame in ee_frames for kind in ('sigma_block',
                                                                         'sigma_held'))


@dataclass
class Series:
    """What an analysis computed, one entry per tick (the time series the plots take)."""

    joint_names: tuple
    ee_frames: tuple = ()
    rows: list = field(default_factory=list)
    """Dicts keyed by :attr:`columns` (``t`` filled by :meth:`column`)."""
    n_hat: list = field(default_factory=list)
    """(n,) arrays: the first self-motion direction [rad/s per unit zeta]."""
    ee_sigma_held: list = field(default_factory=list)
    """(m,) arrays: each EE's held sigma_min."""

    @property
    def columns(self) -> tuple:
        """The CSV's columns: :data:`CSV_COLUMNS`, then :func:`ee_columns`."""
        return CSV_COLUMNS + ee_columns(self.ee_frames)
    rejected: Counter = field(default_factory=Counter)
    """Refused inputs by reason, as the node counts them (its session's counter)."""
    pairs: Counter = field(default_factory=Counter)
    """Ticks by the base state they were paired with (``exact``, ``late``, ``other``), as the
    node counts them (:attr:`~ffm_dynamics.runtime.health.Health.pairs`)."""

    def add(self, stamp_ns, tick):
        """Record ``tick``, computed for the joint state stamped ``stamp_ns`` [ns]."""
        self.rows.append({'stamp_ns': stamp_ns, 'sigma_g': tick.sigma_g,
                          'sigma_max': tick.sigma_max, 'kappa': tick.kappa,
                          'sigma_min_j': tick.sigma_min_j, 'tier': int(tick.tier),
                          'lambda_j': tick.lambda_j, 'sigma_c2': tick.sigma_c2,
                          'sigma_c3': tick.sigma_c3, 'ticks_in_tier': tick.ticks_in_tier,
                          'zeta': tick.zeta, 'mu_k': tick.mu_k, 'frozen': int(tick.frozen),
                          'r': tick.r, 'limiting_ee': int(tick.limiting_ee),
                          **dict(zip(ee_columns(self.ee_frames),
                                     np.column_stack((tick.ee_sigma_block,
                                                      tick.ee_sigma_held)).ravel().tolist()))})
        self.n_hat.append(np.array(tick.n_hat, dtype=float))
        self.ee_sigma_held.append(np.array(tick.ee_sigma_held, dtype=float))

    def column(self, name) -> np.ndarray:
        """One column over ticks; ``t`` is [s] since the first stamp."""
        if name == 't':
            stamps = np.array([r['stamp_ns'] for r in self.rows], dtype=np.int64)
            return (stamps - stamps[:1].sum()) * 1e-9 if stamps.size else stamps * 1.0
        return np.array([r[name] for r in self.rows])

    def plot(self, directory, title=''):
        """Write the demo's plots (:func:`ffm_dynamics.figures.plots.save_plots`); return the
        paths."""
        from ffm_dynamics.figures.plots import save_plots
        n = len(self.joint_names) if self.n_hat and self.n_hat[0].size else 0
        n_hat = np.array(self.n_hat).reshape(len(self.rows), n)
        held = np.array(self.ee_sigma_held).reshape(len(self.rows), len(self.ee_frames))
        return save_plots(directory, self.column('t'), self.column('sigma_g'),
                          self.column('sigma_min_j'), self.column('tier'),
                          self.column('sigma_c2'), self.column('sigma_c3'), n_hat,
                          self.column('zeta'), self.joint_names, title=title,
                          ee_sigma_held=held, ee_frames=self.ee_frames)


def _connection(reader, topic, msgtype):
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        present = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
        raise BagError(f'{reader.path}: no topic {topic} ({msgtype}) in the bag; its topics: '
                       f'{present}')
    for conn in found:
        if conn.msgtype != msgtype:
            raise BagError(f'{reader.path}: topic {topic} has type {conn.msgtype!r}, expected '
                           f'{msgtype!r}')
    return found


def _refuse_undecodable(rejected: Rejected, topic, reader):
    """Undecodable bytes make the bag unusable; any other refusal is counted and passed."""
    if rejected.reason.endswith('_malformed'):
        raise BagError(f'{reader.path}: a {topic} message does not decode ({rejected.detail})')


def analyze(bag, robot, params, core, *, out=None, storage='mcap', namespace='/ffm_dynamics',
            joint_topic=JOINT_TOPIC, base_topic=BASE_TOPIC) -> Series:
    """Tick ``core`` on the bag's inputs; write the outputs to a new bag ``out`` if given.

    ``robot``, ``params`` and ``core`` as from :func:`ffm_dynamics.bag.params_file.
    load_dynamics`. Output topics are ``{namespace}/conditioning`` etc.
    """
    if params.tick_mode != 'joint_state':
        raise BagError(f"tick_mode {params.tick_mode!r}: offline analysis reproduces the node's "
                       "tick_mode 'joint_state' only (timer mode depends on the wall clock)")
    session = Session(core, robot.joint_names, world_frame=params.world_frame,
                      stale_timeout=params.stale_timeout,
                      decimation=params.reduced_dynamics_decimation,
                      pair_wait=params.pair_wait)
    outputs = OutputWriter(robot.joint_names, robot.base_frame)
    series = Series(tuple(robot.joint_names), tuple(robot.ee_frames),
                    rejected=session.health.rejected, pairs=session.health.pairs)
    with open_bag(bag) as reader:
        joint = _connection(reader, joint_topic, JOINT_TYPE)
        base = _connection(reader, base_topic, BASE_TYPE)
        joint_ids = {c.id for c in joint}
        writer = open_writer(out, storage) if out is not None else None
        try:
            conns = ({name: add_topic(writer, f'{namespace}/{name}', msgtype)
                      for name, msgtype in OUTPUT_TYPES.items()} if writer else {})

            def serve(outcome, log_ns):
                if isinstance(outcome, Rejected):
                    _refuse_undecodable(outcome, joint_topic, reader)
                if not isinstance(outcome, Served):
                    return
                tick, stamp_ns = outcome.tick, outcome.stamp_ns
                series.add(stamp_ns, tick)
                if writer is None:
                    return
                writer.write(conns['conditioning'], log_ns, outputs.conditioning(tick, stamp_ns))
                writer.write(conns['self_motion'], log_ns, outputs.self_motion(tick, stamp_ns))
                if outcome.reduced_dynamics:
                    writer.write(conns['reduced_dynamics'], log_ns, outputs.reduced_dynamics(
                        tick, stamp_ns, outcome.world_frame, outcome.q_base, outcome.v_base))

            arrivals = _Arrivals(session, serve)
            for conn, log_ns, raw in messages(reader, joint + base):
                arrivals.settle_until(log_ns)
                if conn.id in joint_ids:
                    arrivals.joint_state(bytes(raw), log_ns)
                    continue
                outcome = session.base_state(bytes(raw))
                if isinstance(outcome, Rejected):
                    _refuse_undecodable(outcome, base_topic, reader)
                else:
                    serve(outcome, log_ns)
                    arrivals.take_queued(log_ns)
            arrivals.settle_until(None)
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
        if writer is not None:
            writer.close()
    return series


class _Arrivals:
    """Joint states handed to ``session`` at their arrival times [ns, log times], outcomes to
    ``serve(outcome, log_ns)``; those that arrive while one is pending queue, as in the node's
    joint subscription while it waits on the base state alone."""

    def __init__(self, session, serve):
        self.session, self.serve = session, serve
        self.queued = deque()

    def joint_state(self, raw, log_ns):
        if self.session.pending is not None:
            self.queued.append((raw, log_ns))
            return
        outcome = self.session.joint_state(raw, log_ns)
        if not isinstance(outcome, Pending):
            self.serve(outcome, log_ns)

    def take_queued(self, now_ns):
        """After a pending joint state was served at ``now_ns``: the queued ones, in order,
        taken then, until one is pending again."""
        while self.queued and self.session.pending is None:
            raw, log_ns = self.queued.popleft()
            self.joint_state(raw, max(log_ns, now_ns))

    def settle_until(self, now_ns):
        """Serve the pending joint states whose deadlines come by ``now_ns`` (None: all)."""
        while (pending := self.session.pending) is not None and (
                now_ns is None or pending.deadline_ns <= now_ns):
            self.serve(self.session.settle(pending.deadline_ns), pending.deadline_ns)
            self.take_queued(pending.deadline_ns)


def _format(value):
    return repr(value) if isinstance(value, float) else str(value)


def write_csv(path, series: Series, columns=None, every: int = 1):
    """Write ``columns`` (all of :attr:`Series.columns` when None) of every ``every``-th tick;
    floats in full precision (``repr``)."""
    columns = series.columns if columns is None else columns
    t = series.column('t')
    with open(path, 'w', newline='') as stream:
        out = csv.writer(stream, lineterminator='\n')
        out.writerow(columns)
        for i in range(0, len(series.rows), every):
            row = {**series.rows[i], 't': float(t[i])}
            out.writerow([_format(row[c]) for c in columns])


def read_csv(path) -> list:
    """Rows of a CSV written by :func:`write_csv`, as dicts of strings."""
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))
