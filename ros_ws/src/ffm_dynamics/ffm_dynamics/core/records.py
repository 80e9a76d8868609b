# SPDX-License-Identifier: Apache-2.0
"""A faster constructor for the frozen, slotted dataclasses made on every tick of the node.

A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (its own
``__setattr__`` refuses), some 0.15 us a field: for the three made per tick of the node's path
(``JointStateInput``, ``TickCdr``, ``Served``), about 3 us, near a tenth of the compiled floor
(``docs/benchmarks.md``, Pipeline). :func:`slot_constructor` sets each slot through its
descriptor instead, in straight-line code generated once per class (as :mod:`dataclasses`
generates ``__init__``): the same instance, equal to ``cls(*values)``, at about a third of the
cost.
"""

from dataclasses import fields, is_dataclass

__all__ = ['slot_constructor']


def slot_constructor(cls):
    """A function of all the fields of ``cls``, positional in their order, returning the
    instance ``cls(*values)`` would. ``cls``: a dataclass with ``slots=True`` and no
    ``__post_init__``; else ``TypeError``."""
    if not is_dataclass(cls) or '__slots__' not in cls.__dict__ or hasattr(
            cls, '__post_init__'):
        raise TypeError(f'{cls.__name__} is not a slotted dataclass without __post_init__')
    names = [field.name for field in fields(cls)]
    scope = {'_new': object.__new__, '_cls': cls,
             **{f'_set_{name}': cls.__dict__[name].__set__ for name in names}}
    body = ''.join(f'    _set_{name}(obj, {name})\n' for name in names)
    exec(f'def make({", ".join(names)}):\n    obj = _new(_cls)\n{body}    return obj\n', scope)
    make = scope['make']
    make.__name__ = make.__qualname__ = f'make_{cls.__name__}'
    make.__doc__ = f'``{cls.__name__}({", ".join(names)})``, all given.'
    return make
