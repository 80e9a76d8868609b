# SPDX-License-Identifier: Apache-2.0
"""The three tiers of the damped inverse of J_oplus, their thresholds and the tier choice.

Thresholds compare against ``sigma_G = sigma_min(Gamma)`` (dimension of Gamma's singular
values: metres and radians mixed, so robot- and base-dependent). ``lambda_j`` is the
Tikhonov damping of the damped tier, in the units of J_oplus's singular values.
"""

import enum
import math
import numbers
from dataclasses import dataclass

from .errors import ParameterError

__all__ = ['SUGGESTED_THRESHOLDS', 'Thresholds', 'ThresholdsInForce', 'Tier', 'select_tier']


class Tier(enum.IntEnum):
    """Which inverse of J_oplus a tick used."""

    EXACT = 0
    """``sigma_G >= sigma_c2``: ``V diag(1/s) U^T``."""
    DAMPED = 1
    """``sigma_c3 <= sigma_G < sigma_c2``: ``V diag(s / (s^2 + lambda_j^2)) U^T``."""
    FROZEN = 2
    """``sigma_G < sigma_c3``: the last inverse and self-motion basis of a higher tier."""


SUGGESTED_THRESHOLDS = {
    'panda': {'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.01},
    'xarm7': {'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.01},
    'ur5': {'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.01},
}
"""Per-robot defaults for a 100 kg bus with inertia diag(10, 10, 10) kg m^2.

On that bus sigma_G spans about [0, 0.20] (panda), [0, 0.19] (xarm7), [0, 0.24] (ur5); about
20 % of uniformly sampled configurations fall below 0.04 and 5 % below 0.01. ``lambda_j =
sigma_c3`` puts the damped gain's peak 1 / (2 lambda_j) = 50 at the freeze floor, and at
``sigma_c2`` the damped gain is within 6 % of the exact one, so the switch is mild. On a robot's
own light base the sigma range is about half as wide: halve the three values.
"""


def _number(name, value, allowed):
    """``value`` as a float, or :class:`ParameterError` if not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(name, value, allowed)
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(name, value, allowed)
    return value


@dataclass(frozen=True)
class Thresholds:
    """Validated tier parameters; build with :meth:`Thresholds.validated`."""

    sigma_c2: float
    sigma_c3: float
    lambda_j: float
    hysteresis: float

    @classmethod
    def validated(cls, sigma_c2: float, sigma_c3: float, lambda_j: float,
                  hysteresis: float) -> 'Thresholds':
        """Check ranges; raise :class:`ParameterError` naming the parameter and the rule."""
        c3 = _number('sigma_c3', sigma_c3, 'a finite number >= 0')
        if c3 < 0.0:
            raise ParameterError('sigma_c3', c3, 'a finite number >= 0')
        # The pair's rule names both: either may be the one just set.
        rule = f'a finite number > sigma_c3 = {c3!r} (raise sigma_c2 or lower sigma_c3)'
        c2 = _number('sigma_c2', sigma_c2, rule)
        if c2 <= c3:
            raise ParameterError('sigma_c2', c2, rule)
        lam = _number('lambda_j', lambda_j, 'a finite number > 0')
        if lam <= 0.0:
            raise ParameterError('lambda_j', lam, 'a finite number > 0')
        hyst = _number('hysteresis', hysteresis, 'a finite number >= 0')
        if hyst < 0.0:
            raise ParameterError('hysteresis', hyst, 'a finite number >= 0')
        return cls(c2, c3, lam, hyst)

    def replaced(self, *, sigma_c2: float | None = None, sigma_c3: float | None = None,
                 lambda_j: float | None = None, hysteresis: float | None = None) -> 'Thresholds':
        """These thresholds with some changed (``None`` keeps one), validated as a whole."""
        return Thresholds.validated(
            self.sigma_c2 if sigma_c2 is None else sigma_c2,
            self.sigma_c3 if sigma_c3 is None else sigma_c3,
            self.lambda_j if lambda_j is None else lambda_j,
            self.hysteresis if hysteresis is None else hysteresis)


class ThresholdsInForce:
    """The :class:`Thresholds` a core ticks with (``self._th``), read and changed as one: the
    part of the API the compiled core and the reference share. A core that keeps a copy of
    them elsewhere overrides :meth:`_thresholds_changed`."""

    _th: Thresholds

    @property
    def thresholds(self) -> Thresholds:
        """The :class:`~ffm_dynamics.core.tiers.Thresholds` in force."""
        return self._th

    def set_thresholds(self, *, sigma_c2: float | None = None, sigma_c3: float | None = None,
                       lambda_j: float | None = None, hysteresis: float | None = None) -> None:
        """Change some parameters (``None`` keeps one) from the next tick; all or nothing."""
        self._th = self._th.replaced(sigma_c2=sigma_c2, sigma_c3=sigma_c3, lambda_j=lambda_j,
                                     hysteresis=hysteresis)
        self._thresholds_changed()

    def _thresholds_changed(self) -> None:
        """Called after :meth:`set_thresholds` changed ``self._th``."""


def _raw_tier(sigma, th):
    if sigma >= th.sigma_c2:
        return Tier.EXACT
    if sigma >= th.sigma_c3:
        return Tier.DAMPED
    return Tier.FROZEN


def select_tier(sigma_g: float, previous: 'Tier | None', th: Thresholds) -> Tier:
    """The tier for ``sigma_g`` given the previous tick's tier (``None`` on the first tick).

    Moving to a worse tier happens as soon as ``sigma_g`` crosses a threshold; moving back to
    a better one needs ``sigma_g`` to clear it by ``th.hysteresis`` (0: no band).
    """
    tier = _raw_tier(sigma_g, th)
    if previous is None or tier >= previous:
        return tier
    return min(previous, _raw_tier(sigma_g - th.hysteresis, th))
