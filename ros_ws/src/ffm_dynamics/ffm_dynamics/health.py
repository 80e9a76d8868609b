"""The dynamics node's health: counts, rates and the ``/diagnostics`` status built from them.

Levels: OK; WARN while the node waits for its model (``waiting``), when the damped tier is
in force or an input was stale or rejected since the last report; ERROR when the frozen
tier is in force or no input arrived since the last report. Rates are messages per second
over the period since the last report.
"""

from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .core import Tier

__all__ = ['Health']


class Health:
    """Counters the node updates on every message, turned into a ``DiagnosticArray``."""

    def __init__(self, name: str, hardware_id: str, start_ns: int):
        self.name = name
        self.hardware_id = hardware_id
        self.rejected = Counter()
        self.ticks = 0
        self.last_tier = None
        self.last_sigma_g = float('nan')
        self.last_reject = ''
        #: The real-time tuning in force, set by the node's main: how the process is
        #: scheduled (``thread_priority``) and the CPU latency request (``cpu_dma_latency``).
        self.tuning = {'scheduling': 'normal', 'cpu_dma_latency': 'no request'}
        #: What the node waits for before it serves any input ('' = nothing): a WARN.
        self.waiting = ''
        #: Further key-values reported as they are (the robot_description's state).
        self.notes = {}
        self._window = Counter()
        self._window_start_ns = start_ns

    def received(self, what: str):
        """Count an input message (``'joint_states'`` or ``'base_state'``)."""
        self._window[what] += 1

    def ticked(self, tick):
        self.ticks += 1
        self._window['ticks'] += 1
        self.last_tier = tick.tier
        self.last_sigma_g = tick.sigma_g

    def published(self):
        self._window['outputs'] += 1

    def reject(self, reason: str, detail: str):
        self.rejected[reason] += 1
        self._window['rejected'] += 1
        self.last_reject = f'{reason}: {detail}'

    def report(self, now_ns: int, stamp) -> DiagnosticArray:
        """The ``/diagnostics`` message for the period since the last report; restart it."""
        elapsed = (now_ns - self._window_start_ns) * 1e-9
        window, self._window, self._window_start_ns = self._window, Counter(), now_ns

        def rate(key):
            return window[key] / elapsed if elapsed > 0.0 else 0.0

        level, message = self._level(window, elapsed)
        values = [
            ('tier', self.last_tier.name if self.last_tier is not None else 'none'),
            ('sigma_g', f'{self.last_sigma_g:.6g}'),
            ('ticks', str(self.ticks)),
            ('joint_states_rate_hz', f'{rate("joint_states"):.1f}'),
            ('base_state_rate_hz', f'{rate("base_state"):.1f}'),
            ('tick_rate_hz', f'{rate("ticks"):.1f}'),
            ('output_rate_hz', f'{rate("outputs"):.1f}'),
            ('rejected_total', str(sum(self.rejected.values()))),
            *self.tuning.items(),
            *self.notes.items(),
        ]
        values += [(f'rejected.{reason}', str(count))
                   for reason, count in sorted(self.rejected.items())]
        if self.last_reject:
            values.append(('last_rejected', self.last_reject))
        status = DiagnosticStatus(
            level=level, name=self.name, message=message, hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values])
        array = DiagnosticArray(status=[status])
        array.header.stamp = stamp
        return array

    def _level(self, window, elapsed):
        if self.waiting:
            return DiagnosticStatus.WARN, self.waiting
        if elapsed > 0.0 and window['joint_states'] == 0:
            return DiagnosticStatus.ERROR, 'no joint_states input'
        if elapsed > 0.0 and window['base_state'] == 0:
            return DiagnosticStatus.ERROR, 'no base_state input'
        if self.last_tier == Tier.FROZEN:
            return DiagnosticStatus.ERROR, 'frozen tier: J_oplus near singular'
        if window['rejected']:
            return DiagnosticStatus.WARN, f"{window['rejected']} input(s) rejected"
        if self.last_tier == Tier.DAMPED:
            return DiagnosticStatus.WARN, 'damped tier'
        if self.last_tier is None:
            return DiagnosticStatus.WARN, 'no tick yet'
        return DiagnosticStatus.OK, 'exact tier'
