# SPDX-License-Identifier: Apache-2.0
"""The dynamics node's parameters read from a ROS 2 parameter file, without a node.

``ffm-analyze`` must compute what the node computes: it reads the same YAML file the node is
given (``--params-file``; default ``config/ffm_dynamics.yaml``) with rclpy's own reader, the
node's table (:data:`~ffm_dynamics.ros.params.DYNAMICS_NODE_PARAMETERS`) filling in defaults and
checking every value as the node does, and builds the robot and the core with the node's own
:func:`~ffm_dynamics.ros.params.dynamics_core`.
"""

from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from ffm_dynamics.ros.params import (
    DYNAMICS_NODE_PARAMETERS,
    ParameterError,
    dynamics_core,
    values_from_file,
)

from .bagio import BagError

__all__ = ['NODE_NAME', 'default_params_file', 'load_dynamics']

#: The dynamics node's name, whose section of a parameter file applies (besides ``/**``).
NODE_NAME = 'ffm_dynamics'


def default_params_file() -> Path:
    """``config/ffm_dynamics.yaml`` as installed, else from the source tree."""
    try:
        installed = Path(get_package_share_directory('ffm_dynamics'), 'config',
                         'ffm_dynamics.yaml')
        if installed.is_file():
            return installed
    except PackageNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / 'config' / 'ffm_dynamics.yaml'


def load_dynamics(path):
    """``(robot, DynamicsParameters, DynamicsCore)`` as the node would build them from ``path``.

    Raises :class:`~ffm_dynamics.ros.params.ParameterError` for a bad value and
    :class:`~ffm_dynamics.bag.bagio.BagError` for a file that cannot be read as a ROS 2
    parameter file.
    """
    try:
        values = values_from_file(path, NODE_NAME, DYNAMICS_NODE_PARAMETERS)
    except ParameterError:
        raise
    except (OSError, ValueError) as exc:
        raise BagError(f'{path}: cannot read the parameter file ({exc})') from None
    return dynamics_core(values)
