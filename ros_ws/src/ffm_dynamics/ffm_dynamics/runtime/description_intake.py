# SPDX-License-Identifier: Apache-2.0
"""Taking the robot model from descriptions that arrive at run time (no rclpy here).

A ``robot_description`` (URDF XML) is offered to a :class:`DescriptionIntake`, which builds
what the caller computes with (the node's: its core, for the URDF with the base overrides)
with the function it was given, and says what became of it: the first model, a new one (the
caller resets what it computed with the old one), the same text again (a transient-local
description delivered once more), or a refusal with a one-line reason, the model in use (or
none) staying as it was.
"""

from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

__all__ = ['DescriptionIntake', 'DescriptionOutcome', 'DescriptionStatus']


class DescriptionStatus(IntEnum):
    """What an offered description did."""

    BUILT = 0
    """The first model."""
    REBUILT = 1
    """A new model replaces the one in use."""
    UNCHANGED = 2
    """The text of the model in use: nothing to do."""
    REFUSED = 3
    """Unusable: the model in use (or none) stays."""


@dataclass(frozen=True)
class DescriptionOutcome:
    """The result of :meth:`DescriptionIntake.offer`."""

    status: DescriptionStatus
    model: Any
    """What ``build`` made of the description in use after the offer (None while none was
    usable)."""
    reason: str = ''
    """Why it was refused, one line; '' otherwise."""


def one_line(text: str) -> str:
    """The first non-empty line of ``text``, stripped (parsers' messages span several)."""
    return next((line.strip() for line in text.splitlines() if line.strip()), text.strip())


class DescriptionIntake:
    """Builds a model from each new description with ``build(urdf)``, which raises
    ``ValueError`` (the project's configuration errors) for an unusable one."""

    def __init__(self, build: Callable[[str], Any]):
        self._build = build
        self._text = None
        self.model: Any = None
        """What ``build`` made of the description in use, None until one was usable."""
        self.refused = 0
        """Descriptions refused so far [count]."""
        self.last_refusal = ''
        """The reason of the latest refusal, '' if none."""

    @property
    def waiting(self) -> bool:
        """No usable description yet."""
        return self.model is None

    def offer(self, urdf: str) -> DescriptionOutcome:
        """Build the model of ``urdf`` unless it is the text of the model in use."""
        if self._text is not None and urdf == self._text:
            return DescriptionOutcome(DescriptionStatus.UNCHANGED, self.model)
        try:
            if not urdf.strip():
                raise ValueError('empty robot_description')
            model = self._build(urdf)
        except ValueError as exc:
            self.refused += 1
            self.last_refusal = one_line(str(exc)) or type(exc).__name__
            return DescriptionOutcome(DescriptionStatus.REFUSED, self.model, self.last_refusal)
        status = DescriptionStatus.BUILT if self.model is None else DescriptionStatus.REBUILT
        self.model, self._text = model, urdf
        return DescriptionOutcome(status, model)
