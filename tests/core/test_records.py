# SPDX-License-Identifier: Apache-2.0
"""``slot_constructor`` makes the instance the dataclass's own constructor makes: equal, of
the class, every field in its place, still frozen; and refuses a class it cannot build."""

from dataclasses import FrozenInstanceError, dataclass, fields

import numpy as np
import pytest

from ffm_dynamics.core import Tier
from ffm_dynamics.core.records import slot_constructor
from ffm_dynamics.core.tick import TickCdr


@dataclass(frozen=True, slots=True)
class _Eight:
    a: int
    b: str
    c: float
    d: tuple
    e: object
    f: bool
    g: bytes
    h: object = None


@pytest.mark.parametrize('cls, values', [
    (TickCdr, (b'\x00\x01', b'\x00\x01\x02', None, Tier.DAMPED, 0.25)),
    (_Eight, (1, 'x', 2.5, (3,), np.arange(3), True, b'', 'last')),
])
def test_it_makes_what_the_constructor_makes(cls, values):
    made = slot_constructor(cls)(*values)
    assert type(made) is cls
    for field, value in zip(fields(cls), values):
        assert getattr(made, field.name) is value
    if cls is TickCdr:
        assert made == cls(*values) and repr(made) == repr(cls(*values))
    with pytest.raises(FrozenInstanceError):
        setattr(made, fields(cls)[0].name, values[0])
    with pytest.raises(TypeError):
        slot_constructor(cls)(*values[:-1])  # every field is given, defaults or not


def test_it_refuses_what_it_cannot_build():
    @dataclass(frozen=True)
    class Plain:
        a: int

    @dataclass(frozen=True, slots=True)
    class Checked:
        a: int

        def __post_init__(self):
            pass

    for cls in (Plain, Checked, int):
        with pytest.raises(TypeError):
            slot_constructor(cls)
