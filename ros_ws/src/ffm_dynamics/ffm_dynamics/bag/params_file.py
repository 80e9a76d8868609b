"""The dynamics node's parameters read from a ROS 2 parameter file, without a node.

``ffm-analyze`` must compute what the node computes: it reads the same YAML file the node is
given (``--params-file``; default ``config/ffm_dynamics.yaml``), takes the node's defaults
for what the file leaves out, checks types and ranges as the node's descriptors do, and then
loads the robot and the thresholds with the node's own functions of
:mod:`ffm_dynamics.params`.
"""

from pathlib import Path
from types import SimpleNamespace

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.parameter import Parameter

from ..core import DynamicsCore
from ..core import ParameterError as CoreParameterError
from ..params import (DYNAMICS_PARAMETERS, ROBOT_PARAMETERS, D, DA, I, S, SA, ParameterError,
                      load_robot_from_parameters, read_dynamics_parameters, threshold_error)
from .bagio import BagError

__all__ = ['FileParameters', 'default_params_file', 'load_dynamics']

TABLE = {name: (default, kind, limits)
         for name, default, kind, _, limits in ROBOT_PARAMETERS + DYNAMICS_PARAMETERS}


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


def _checked(name, value):
    """``value`` as the node's descriptor of ``name`` would accept it."""
    _, kind, limits = TABLE[name]
    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == D and is_number:
        value = float(value)
        if 'lo' in limits and not limits['lo'] <= value <= limits['hi']:
            raise ParameterError(name, value, f"within [{limits['lo']}, {limits['hi']}]")
        return value
    if kind == I and isinstance(value, int) and not isinstance(value, bool):
        if 'lo' in limits and not limits['lo'] <= value <= limits['hi']:
            raise ParameterError(name, value, f"within [{limits['lo']}, {limits['hi']}]")
        return value
    if kind == S and isinstance(value, str):
        return value
    if kind == SA and isinstance(value, list) and all(isinstance(v, str) for v in value):
        return value
    if kind == DA and isinstance(value, list) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    raise ParameterError(name, value, f'a value of type {Parameter.Type(kind).name.lower()}')


class FileParameters:
    """The parameters of node ``node_name`` in a parameter file, the node's defaults else.

    Sections apply as ROS applies them: ``/**`` first, then ``node_name`` or ``/node_name``.
    Offers ``get_parameter(name).value`` like an rclpy node, which is all the functions of
    :mod:`ffm_dynamics.params` need; an unset parameter without default raises ``KeyError``.
    """

    def __init__(self, path, node_name: str = 'ffm_dynamics'):
        try:
            data = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise BagError(f'{path}: cannot read the parameter file ({exc})') from None
        given = {}
        for key in ('/**', node_name, f'/{node_name}'):
            section = data.get(key) if isinstance(data, dict) else None
            if isinstance(section, dict):
                given.update(section.get('ros__parameters') or {})
        self.values = {name: default for name, (default, _, _) in TABLE.items()
                       if not isinstance(default, Parameter.Type)}
        self.values.update({name: _checked(name, value) for name, value in given.items()
                            if name in TABLE})

    def get_parameter(self, name):
        return SimpleNamespace(value=self.values[name])


def load_dynamics(path):
    """``(robot, DynamicsParameters, DynamicsCore)`` as the node would build them from ``path``.

    Raises :class:`~ffm_dynamics.params.ParameterError` for a bad value.
    """
    source = FileParameters(path)
    robot = load_robot_from_parameters(source)
    params = read_dynamics_parameters(source)
    try:
        core = DynamicsCore(robot, **params.thresholds)
    except CoreParameterError as exc:
        raise threshold_error(exc) from exc
    return robot, params, core
