# SPDX-License-Identifier: Apache-2.0
"""The actions each launch file of the package puts before its nodes (ROS 2's ``launch``).

The rules are :mod:`ffm_dynamics.runtime.launch_arguments`': arguments checked before any
node starts, and a node that ends ends the launch, with status 1 when it failed. Only the
launch files import this module (``launch`` is not among the wheels ``make test`` uses: the
rules are tested there, these actions by hand with ``ros2 launch``).
"""

from collections.abc import Mapping

from launch.actions import EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration

from ffm_dynamics.runtime.launch_arguments import exit_failure, problems

__all__ = ['guards']


def _node_ended(event, context):
    """A node that ends ends the launch, raising (status 1) when it failed; nothing while
    the launch is ending anyway (Ctrl-C)."""
    if context.is_shutdown:
        return None
    failure = exit_failure(event.action.name, event.returncode)
    if failure:
        raise RuntimeError(failure)
    return [EmitEvent(event=Shutdown(reason=f'{event.action.name} ended'))]


def guards(checked: Mapping[str, str]) -> list:
    """The actions to put before the nodes: one that raises, before any node starts, for an
    argument of ``checked`` (name to a kind of ``launch_arguments.KINDS``) that its kind
    does not take, and the handler of :func:`_node_ended` for every process of the launch."""
    def check(context):
        found = problems({name: LaunchConfiguration(name).perform(context)
                          for name in checked}, checked)
        if found:
            raise RuntimeError('; '.join(found))
        return []
    return [OpaqueFunction(function=check),
            RegisterEventHandler(OnProcessExit(on_exit=_node_ended))]
