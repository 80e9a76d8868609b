# SPDX-License-Identifier: Apache-2.0
"""The rules the package's launch files apply before and while their nodes run.

``ros2 launch`` hands every argument on as a string. One that a node's parameter cannot take
(a number or a bool launch_ros converts) fails only when that node is started, after the
others, and ``launch`` then leaves those running; a missing parameter file is only a warning
of launch_ros, the nodes then running on their defaults. So each launch file checks its
arguments first (:func:`problems`), and raises before any node starts. While they run, a
node that ends ends the launch, with status 1 when it failed (:func:`exit_failure`): a
node that refused its parameters would otherwise leave the others waiting for it, and the
launch would end with status 0.

No ROS import: the launch files call these with the strings they have, the tests too.
"""

from collections.abc import Mapping
from pathlib import Path

from ffm_dynamics.core.robot import ROBOTS

__all__ = ['KINDS', 'ROBOT_CHOICES', 'exit_failure', 'problems']

#: What each kind of launch argument takes, as its refusal says.
KINDS = {
    'number': 'a number',
    'bool': 'true or false',
    'file': 'an existing file',
}
#: The robots a ``robot`` argument takes by name, as the launch files describe it.
ROBOT_CHOICES = ', '.join(ROBOTS)


def _allowed(kind: str, value: str) -> bool:
    if kind == 'number':
        try:
            float(value)
        except ValueError:
            return False
        return True
    if kind == 'bool':
        return value.lower() in ('true', 'false')
    if kind == 'file':
        return Path(value).is_file()
    raise ValueError(f'kind {kind!r} is not one of {", ".join(KINDS)}')


def problems(values: Mapping[str, str], kinds: Mapping[str, str]) -> list[str]:
    """One line per argument of ``values`` (name to the string given) that its kind
    (``kinds``, name to a key of :data:`KINDS`) does not take: ``name:=value: allowed``."""
    return [f'{name}:={values[name]}: {KINDS[kind]}' for name, kind in kinds.items()
            if not _allowed(kind, values[name])]


def exit_failure(name: str, returncode: int) -> str | None:
    """What a node process ``name`` that ended with ``returncode`` tells the launch: None
    when it ended cleanly (status 0: the launch then ends with the others), else the one
    line the launch ends with, status 1."""
    if returncode == 0:
        return None
    return (f'{name} ended with status {returncode}, see its last line above; the other '
            'nodes are stopped')
