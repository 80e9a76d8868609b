# SPDX-License-Identifier: Apache-2.0
"""Parameters declared once: one table per node drives declaration, validation and the docs.

A :class:`Param` row gives a parameter's name, type, default, range, read-only flag and
description (units in brackets). From the tables come:

- the declarations with ``ParameterDescriptor`` (:func:`declare`), rclpy then enforcing the
  type, the range and read-only on every later set;
- one validator, :func:`check`, applied at start-up (:func:`declare`), on every run-time
  change (:func:`check_changes`, the nodes' on-set-parameters callback) and to a parameter
  file read without a node (:func:`values_from_file`, through rclpy's own
  ``parameter_dict_from_yaml_file``, for ``ffm-analyze``);
- one WARN per name in the node's own section of a ``--params-file`` that the node does not
  declare (:func:`unknown_parameters`, from :func:`declare`, and for the ``qos_overrides.*``
  names from :func:`warn_unknown` with ``overrides``, which a node calls once its topics, and
  with them the overrides rclpy declares, are made), with the closest declared name;
- the parameter tables of docs/parameters.md (:func:`markdown`;
  :mod:`ffm_dynamics.nodes.param_tables` prints them), which a test compares with that file.

Every parameter has a value: rclpy can neither declare an empty array with a static type
nor read ``[]`` from a parameter file or ``-p`` (the parameter would be left unset, and
``ros2 param dump`` would then show none of the node's parameters), so where "unset" is
meant a row's default is a documented sentinel (:data:`ROBOT_DEFAULT`, :data:`UNSET_ARRAY`).

Adding a parameter is one row in the node's table; the node reads it from the dict that
:func:`declare` returns.
"""

import array
import difflib
import math
import sys
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from dataclasses import dataclass

import rclpy
import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file

from ffm_dynamics.core import (
    ROBOTS,
    SUGGESTED_THRESHOLDS,
    DynamicsCore,
    ParameterError,
    RobotConfigError,
    load_robot,
)
from ffm_dynamics.core.robot import TIP_RULE, example_urdf
from ffm_dynamics.runtime.cli import USAGE_STATUS
from ffm_dynamics.runtime.session import BACKLOGS, TICK_MODES

from .spin import EXECUTORS

__all__ = [
    'DYNAMICS_NODE_PARAMETERS', 'DYNAMICS_PARAMETERS', 'DynamicsParameters', 'LOCK_NONE',
    'Param', 'ParameterError', 'ROBOT_DEFAULT', 'ROBOT_PARAMETERS', 'THRESHOLD_NAMES', 'Type',
    'UNSET_ARRAY', 'Unknown', 'check', 'check_changes', 'declare', 'dynamics_core',
    'ee_frames_origin', 'example_robot_name', 'is_unset_array', 'markdown', 'name_defaults_apply',
    'node_or_exit', 'params_files', 'refused', 'robot_from_values', 'unknown_parameters',
    'values_from_file', 'warn_unknown',
]

Type = Parameter.Type

#: ``locked_joints`` sentinels: the robot's default locked joints; no joint locked.
ROBOT_DEFAULT = ('default',)
LOCK_NONE = ('none',)
#: The sentinel of a double array left unset (a one-element array holding NaN).
UNSET_ARRAY = (math.nan,)


def is_unset_array(value) -> bool:
    """Whether a double array is :data:`UNSET_ARRAY`."""
    return len(value) == 1 and math.isnan(value[0])


@dataclass(frozen=True)
class Param:
    """One parameter: what it is, what it may be, what it does."""

    name: str
    type: Type
    default: object
    description: str
    """What it does, units in brackets, the meaning of any sentinel."""
    range: tuple | None = None
    """``(lo, hi)``, inclusive, for a double or an integer; rclpy enforces it too."""
    read_only: bool = True
    choices: tuple = ()
    """The allowed values of a string parameter (empty: any)."""
    rule: Callable | None = None
    """``rule(value)`` returns what is allowed when ``value`` is not, else None."""

    def descriptor(self) -> ParameterDescriptor:
        """The ``ParameterDescriptor`` to declare it with."""
        descriptor = ParameterDescriptor(
            name=self.name, type=self.type.value, description=self.description,
            read_only=self.read_only)
        if self.choices:
            descriptor.additional_constraints = f"one of {', '.join(self.choices)}"
        if self.range is not None and self.type == Type.DOUBLE:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and self.type == Type.INTEGER:
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.range[0]), to_value=int(self.range[1]), step=1)]
        return descriptor


def _not_set_reason(spec: Param) -> str:
    if spec.type == Type.STRING_ARRAY and spec.name == 'ee_frames':
        return ("a list of frame names (ROS 2 cannot pass an empty list: "
                f"[{ROBOT_DEFAULT[0]}] = the robot's own)")
    if spec.type == Type.STRING_ARRAY and spec.name == 'locked_joints':
        return ("a list of joint names (ROS 2 cannot pass an empty list: "
                f"[{LOCK_NONE[0]}] locks none, [{ROBOT_DEFAULT[0]}] the robot's default)")
    return (f'a value of type {spec.type.name.lower()} (ROS 2 cannot pass an empty list; '
            f'omit the parameter for its default {_shown(spec.default)})')


def check(spec: Param, value):
    """``value`` if ``spec`` allows it (integers taken as doubles are not), else raise
    :class:`ParameterError` with the parameter's name and what is allowed."""
    # rclpy leaves a parameter given as [] unset (None); a file read without a node gives ().
    if value is None or value == ():
        raise ParameterError(spec.name, [], _not_set_reason(spec))
    if not spec.type.check(value):
        raise ParameterError(spec.name, value, f'a value of type {spec.type.name.lower()}')
    if spec.type == Type.DOUBLE and not math.isfinite(value):
        raise ParameterError(spec.name, value, 'a finite number')
    if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
        raise ParameterError(spec.name, value,
                             f'within [{spec.range[0]}, {spec.range[1]}] (out of range)')
    if spec.choices and value not in spec.choices:
        raise ParameterError(spec.name, value, f"one of {', '.join(spec.choices)}")
    if spec.rule is not None:
        allowed = spec.rule(value)
        if allowed:
            raise ParameterError(spec.name, list(value) if isinstance(value, tuple) else value,
                                 allowed)
    return value


def declare(node, table) -> dict:
    """Declare the rows of ``table`` on ``node``; return their checked values by name.

    Raises :class:`ParameterError` for the first value that is not allowed. Then warns for the
    names the node does not declare (:func:`warn_unknown`), the QoS overrides apart.
    """
    values = {}
    for spec in table:
        try:
            declared = node.declare_parameter(spec.name, _ros_value(spec.default),
                                              spec.descriptor())
        except ParameterException as exc:
            # rclpy's refusal (out of the descriptor's range, wrong type) in its own words.
            raise refused(exc) from None
        values[spec.name] = check(spec, _python(declared.value))
    warn_unknown(node)
    return values


def warn_unknown(node, overrides: bool = False) -> None:
    """Warn once for each name in ``node``'s own section of a parameter file of the process's
    command line (``sys.argv``, where ``ros2 run`` and ``ros2 launch`` put
    ``--params-file``) that the node has not declared: ROS ignores it in silence, and it is
    most often a typo. ``overrides``: the ``qos_overrides.*`` names only, else all others.
    A node calls it with ``overrides`` once it has made its topics: rclpy has then declared
    the overrides they take (:mod:`ffm_dynamics.ros.qos_overrides`), and any other is
    ignored."""
    names = node.list_parameters([], 0).names  # the tables', rclpy's (and the QoS overrides)
    for unknown in unknown_parameters(params_files(sys.argv), node.get_fully_qualified_name(),
                                      names, overrides=overrides):
        node.get_logger().warning(str(unknown))


@dataclass(frozen=True)
class Unknown:
    """A parameter name given in a node's own section of a file that the node does not
    declare, with the declared name closest to it (None: none is close)."""

    name: str
    path: str
    section: str
    closest: str | None

    def __str__(self) -> str:
        hint = (f"did you mean '{self.closest}'?" if self.closest
                else 'no declared parameter is close to it')
        return (f"unknown parameter '{self.name}' in section {self.section} of {self.path}, "
                f'ignored: {hint}')


def params_files(argv) -> list:
    """The ``--params-file`` paths among the ROS arguments of ``argv``, in order (those
    between ``--ros-args`` and ``--`` or the end)."""
    paths, ros, tokens = [], False, iter(argv)
    for token in tokens:
        if token == '--ros-args':
            ros = True
        elif token == '--':
            ros = False
        elif ros and token == '--params-file':
            paths.append(next(tokens, None))
    return [path for path in paths if path is not None]


def _names(tree, prefix=''):
    """The parameter names of a ``ros__parameters`` mapping (nested keys joined by dots)."""
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _names(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


def unknown_parameters(paths, fully_qualified_name: str, declared, *,
                       overrides: bool = False) -> list:
    """The :class:`Unknown` names of the sections of the parameter files ``paths`` named
    for node ``fully_qualified_name`` (``name``, ``/name`` or ``/ns/name``; not ``/**``,
    which a file shared by several nodes fills with each one's parameters), each name once:
    with ``overrides`` the ``qos_overrides.*`` names only, else all others.

    ``declared``: every name the node declares. A file that cannot be read is left to rcl,
    which has refused it before the node exists.
    """
    declared = list(declared)
    found, seen = [], set(declared)
    for path in paths:
        try:
            with open(path) as stream:
                sections = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError):
            continue
        if not isinstance(sections, dict):
            continue
        for key, section in sections.items():
            if not isinstance(key, str) or '/' + key.lstrip('/') != fully_qualified_name:
                continue
            parameters = section.get('ros__parameters') if isinstance(section, dict) else None
            for name in _names(parameters if isinstance(parameters, dict) else {}):
                if name in seen or name.startswith('qos_overrides.') != overrides:
                    continue
                seen.add(name)
                closest = difflib.get_close_matches(name, declared, n=1)
                found.append(Unknown(name, str(path), key, closest[0] if closest else None))
    return found


def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


def _python(value):
    """An rclpy value with its arrays (lists, ``array.array``) as tuples."""
    return tuple(value) if isinstance(value, (list, array.array)) else value


def check_changes(table, parameters) -> SetParametersResult:
    """The on-set-parameters verdict on ``parameters`` (rclpy ``Parameter`` objects): each
    checked by :func:`check`, as at start-up; the first refusal names its parameter."""
    rows = {spec.name: spec for spec in table}
    for parameter in parameters:
        spec = rows.get(parameter.name)
        if spec is None:
            continue
        try:
            check(spec, _python(parameter.value))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


def values_from_file(path, node_name: str, table) -> dict:
    """The values of ``table`` for node ``node_name`` in the parameter file ``path``.

    Read by rclpy's ``parameter_dict_from_yaml_file`` from the sections ``/**`` then
    ``node_name`` or ``/node_name`` (the latter win), the defaults filling in, every value
    checked by :func:`check`; the file is parsed first only to find which of these
    sections it has. Raises :class:`ParameterError`, or ``OSError`` or
    ``ValueError`` for a file that is not a ROS 2 parameter file.
    """
    try:
        with open(path) as stream:
            sections = yaml.safe_load(stream)
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not YAML ({exc})') from None
    if not isinstance(sections, dict):
        raise ValueError(f'{path}: not a ROS 2 parameter file (no node sections)')
    targets = [key for key in ('/**', node_name, f'/{node_name}') if key in sections]
    if not targets:
        raise ValueError(f'{path}: no section /** or {node_name}')
    try:
        messages = parameter_dict_from_yaml_file(str(path), target_nodes=targets)
    except RuntimeError as exc:
        raise ValueError(f'{path}: {exc}') from None
    given = {name: Parameter.from_parameter_msg(msg).value for name, msg in messages.items()}
    values = {}
    for spec in table:
        values[spec.name] = check(spec, _python(given.get(spec.name, spec.default)))
    return values


def _shown(value) -> str:
    if isinstance(value, tuple):
        return '[' + ', '.join(_shown(v) for v in value) + ']'
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value)


def markdown(table) -> str:
    """The documented table of ``table``: name, type, default, range, read-only, description."""
    lines = ['| name | type | default | allowed | read-only | description |',
             '| --- | --- | --- | --- | --- | --- |']
    for spec in table:
        allowed = (f'[{spec.range[0]}, {spec.range[1]}]' if spec.range is not None
                   else ', '.join(spec.choices))
        description = spec.description.replace('|', '\\|')
        lines.append(f'| `{spec.name}` | {spec.type.name.lower()} | `{_shown(spec.default)}` '
                     f"| {allowed} | {'yes' if spec.read_only else 'no'} | {description} |")
    return '\n'.join(lines) + '\n'


# Rules of array values that a type and a range cannot say.
def _vector3(value):
    return None if len(value) == 3 else '3 numbers [m]'


def _inertia(value):
    return None if len(value) in (3, 9) else '3 (diagonal) or 9 (3x3) numbers'


def _ee_frames(value):
    if len(value) > 1 and ROBOT_DEFAULT[0] in value:
        return f'frame names, or [{ROBOT_DEFAULT[0]}] alone'
    if '' in value:
        return f"frame names, not '' ([{ROBOT_DEFAULT[0]}] = the robot's own)"
    return None


def _locked(value):
    if len(value) > 1 and (ROBOT_DEFAULT[0] in value or LOCK_NONE[0] in value):
        return (f'joint names, or [{ROBOT_DEFAULT[0]}] or [{LOCK_NONE[0]}] alone')
    if '' in value:
        return f"joint names, not '' ([{LOCK_NONE[0]}] locks none)"
    return None


ROBOT_PARAMETERS = (
    Param('robot', Type.STRING, 'panda',
          f"example-robot-data robot by name ({', '.join(sorted(ROBOTS))}); used when "
          "urdf_path and robot_description are empty; with robot_description_topic, its "
          "default ee_frames and locked_joints apply to a description of that robot (its URDF "
          "robot name), and none to another"),
    Param('urdf_path', Type.STRING, '', "URDF file of the robot (overrides robot); '' = none"),
    Param('robot_description', Type.STRING, '',
          "URDF XML of the robot (overrides robot and urdf_path); '' = none"),
    Param('ee_frames', Type.STRING_ARRAY, ROBOT_DEFAULT,
          f"end-effector frames, in order (the row blocks of Gamma); [{ROBOT_DEFAULT[0]}] = "
          "the robot's own (panda: panda_hand_tcp; baxter: left_gripper, right_gripper), and "
          f"for a URDF {TIP_RULE} (one tip for one arm; where that does not decide, the "
          "refusal lists the candidate frames)", rule=_ee_frames),
    Param('locked_joints', Type.STRING_ARRAY, ROBOT_DEFAULT,
          f"arm joints fixed at their neutral position; [{ROBOT_DEFAULT[0]}] = the robot's "
          f"default (panda: the two fingers; for a URDF none), [{LOCK_NONE[0]}] = none",
          rule=_locked),
    Param('base_mass', Type.DOUBLE, 100.0, 'mass of the spacecraft bus replacing the base '
          "link [kg]; 0 = keep the URDF's base inertia", range=(0.0, 1.0e6)),
    Param('base_com', Type.DOUBLE_ARRAY, (0.0, 0.0, 0.0), 'CoM of the bus in the base frame [m]',
          rule=_vector3),
    Param('base_inertia', Type.DOUBLE_ARRAY, (10.0, 10.0, 10.0),
          'inertia of the bus about its CoM, diagonal (3) or row-major 3x3 (9) [kg m^2]',
          rule=_inertia),
)
"""The robot's parameters, shared by every node that loads it; all read-only (they shape
the model)."""

# Defaults: the panda on a 100 kg bus, as config/ffm_dynamics.yaml.
PANDA = SUGGESTED_THRESHOLDS['panda']
THRESHOLD_NAMES = ('sigma_c2', 'sigma_c3', 'lambda_j', 'hysteresis')

DYNAMICS_PARAMETERS = (
    Param('sigma_c2', Type.DOUBLE, PANDA['sigma_c2'], 'sigma_G threshold between the exact '
          'and the damped tier [units of sigma(Gamma)]; must exceed sigma_c3',
          range=(0.0, 1.0e3), read_only=False),
    Param('sigma_c3', Type.DOUBLE, PANDA['sigma_c3'], 'sigma_G threshold below which the '
          'inverse is frozen [units of sigma(Gamma)]', range=(0.0, 1.0e3), read_only=False),
    Param('lambda_j', Type.DOUBLE, PANDA['lambda_j'],
          'Tikhonov damping of the damped tier [units of sigma(J_oplus)]; > 0',
          range=(0.0, 1.0e3), read_only=False),
    Param('hysteresis', Type.DOUBLE, 0.0, 'band above each threshold that sigma_G must clear '
          'to leave a lower tier [units of sigma(Gamma)]; 0 = tiers exactly as specified',
          range=(0.0, 1.0e3), read_only=False),
    Param('tick_mode', Type.STRING, 'joint_state', "'joint_state': tick on every joint state "
          "once a base state has arrived; 'timer': tick at tick_rate with the latest of each",
          choices=TICK_MODES),
    Param('tick_rate', Type.DOUBLE, 500.0, 'tick rate in timer mode [Hz]',
          range=(0.1, 1.0e4)),
    Param('stale_timeout', Type.DOUBLE, 0.1, 'largest age of the base state relative to the '
          'joint state (and, in timer mode, of the joint state relative to now) [s]',
          range=(1e-6, 1e3)),
    Param('pair_wait', Type.DOUBLE, 0.0005, 'longest wait for the base state of a joint '
          "state's stamp when the newest base state is older than it (DDS may deliver the "
          'joint state first), after which it pairs with the base states there are '
          '[s]; 0 = no wait; joint_state tick mode only', range=(0.0, 0.1)),
    Param('reduced_dynamics_decimation', Type.INTEGER, 1,
          'publish ~/reduced_dynamics every N-th tick [ticks]', range=(1, 100000)),
    Param('diagnostics_period', Type.DOUBLE, 1.0, 'period of /diagnostics [s]',
          range=(0.01, 3600.0)),
    Param('world_frame', Type.STRING, 'world',
          "frame of v_c, used when the base state's frame_id is empty"),
    Param('thread_priority', Type.INTEGER, 0, "SCHED_FIFO priority of all the node's threads, "
          '1 to 99 (needs CAP_SYS_NICE or an rtprio limit; refused: a warning, normal '
          'scheduling); 0 = normal scheduling', range=(0, 99)),
    Param('cpu_dma_latency', Type.INTEGER, -1, 'CPU wake-up latency [us] requested of the '
          'whole machine (PM QoS, /dev/cpu_dma_latency) while the node runs; 0 = idle CPUs '
          'poll: the lowest latency, more power (needs root; refused: a warning); -1 = no '
          'request', range=(-1, 1_000_000_000)),
    Param('robot_description_topic', Type.STRING, '', 'topic (std_msgs/String, transient '
          'local) whose URDF the model is built from, with the base overrides, instead of '
          'robot / urdf_path / robot_description; no input is served until one arrives, a new '
          "one rebuilds the model; '' = off"),
    Param('executor', Type.STRING, 'lean', "serving loop in joint_state mode: 'lean' (the "
          "project's, see ffm_dynamics.ros.spin), 'single_threaded' or 'events' (rclpy's stock "
          "and events executors); timer mode serves with 'single_threaded' unless 'events'",
          choices=EXECUTORS),
    Param('backlog', Type.STRING, 'newest', "joint states queued while a tick ran (the node "
          "overloaded): 'newest' ticks only the newest, the others counted as shed in "
          "/diagnostics; 'all' ticks each in turn (a bag replayed into the node)",
          choices=BACKLOGS),
    Param('markers_rate', Type.DOUBLE, 30.0, 'rate of ~/markers (RViz MarkerArray), built '
          'only while subscribed [Hz]', range=(0.1, 1000.0)),
)
"""The dynamics node's own parameters; only the thresholds may change at run time."""

#: Everything the dynamics node declares, in order.
DYNAMICS_NODE_PARAMETERS = ROBOT_PARAMETERS + DYNAMICS_PARAMETERS


def example_robot_name(values: dict) -> str | None:
    """The example-robot-data name the robot comes from, or None for a URDF source."""
    if values['robot_description'] or values['urdf_path']:
        return None
    return values['robot']


def _urdf_robot_name(urdf: str) -> str | None:
    """The ``name`` of a URDF's ``<robot>`` element, or None when it does not parse."""
    try:
        return ElementTree.fromstring(urdf).get('name')
    except ElementTree.ParseError:
        return None


def name_defaults_apply(values: dict, urdf: str = '') -> bool:
    """Whether the ``robot`` parameter's default EE frames and locked joints apply: for the
    robot by name, and for a description ``urdf`` received on ``robot_description_topic``
    that is of that robot (the same URDF robot name as its example-robot-data file, as the
    simulator publishes it); never for ``urdf_path`` or ``robot_description``."""
    if values['robot'] not in ROBOTS:
        return False
    if urdf:
        own = _urdf_robot_name(example_urdf(values['robot']).read_text())
        return own is not None and _urdf_robot_name(urdf) == own
    return example_robot_name(values) is not None


def ee_frames_origin(values: dict, urdf: str = '') -> str:
    """Where the EE frames come from, for the start-up log: the parameter, the robot's own,
    or :data:`TIP_RULE`."""
    if tuple(values['ee_frames']) != ROBOT_DEFAULT:
        return 'ee_frames'
    if name_defaults_apply(values, urdf):
        return f"the defaults of robot {values['robot']!r}"
    return TIP_RULE


def robot_from_values(values: dict, urdf: str = ''):
    """Load the robot the robot parameters describe, from the URDF XML ``urdf`` (a
    description received on ``robot_description_topic``) instead of their source when
    given; raise :class:`ParameterError`. The ``robot``'s defaults apply only to that robot
    (:func:`name_defaults_apply`): a URDF of another robot locks no joint by default and
    takes :data:`~ffm_dynamics.core.robot.TIP_RULE` for its EE frames."""
    if urdf:
        source = {'urdf_string': urdf}
    elif values['robot_description']:
        source = {'urdf_string': values['robot_description']}
    elif values['urdf_path']:
        source = {'urdf_path': values['urdf_path']}
    elif values['robot'] not in ROBOTS:
        raise ParameterError('robot', values['robot'], f"one of {', '.join(sorted(ROBOTS))}, "
                             'or set urdf_path or robot_description')
    else:
        source = {'name': values['robot']}
    locked = tuple(values['locked_joints'])
    locked = None if locked == ROBOT_DEFAULT else () if locked == LOCK_NONE else locked
    ee_frames = tuple(values['ee_frames'])
    ee_frames = None if ee_frames == ROBOT_DEFAULT else ee_frames
    if urdf and name_defaults_apply(values, urdf):
        spec = ROBOTS[values['robot']]
        ee_frames = spec.ee_frames if ee_frames is None else ee_frames
        locked = spec.locked_joints if locked is None else locked
    base = {}
    if values['base_mass']:
        inertia = list(values['base_inertia'])
        if len(inertia) == 9:
            inertia = [inertia[0:3], inertia[3:6], inertia[6:9]]
        base = {'base_mass': values['base_mass'], 'base_com': list(values['base_com']),
                'base_inertia': inertia}
    try:
        return load_robot(**source, ee_frames=ee_frames, locked_joints=locked, **base)
    except RobotConfigError as exc:
        # The argument at fault, else the robot's source (a joint the core cannot use).
        argument = exc.argument or next(iter(source))
        name = _PARAMETER_OF_ARGUMENT.get(argument, argument)
        value = values[name]
        if name == 'robot_description':
            value = f"<{len(source['urdf_string'])} characters of URDF>"
        elif isinstance(value, tuple):
            value = list(value)
        raise ParameterError(name, value, str(exc)) from exc


#: The robot parameter of each ``load_robot`` argument whose name differs.
_PARAMETER_OF_ARGUMENT = {'name': 'robot', 'urdf_string': 'robot_description'}


@dataclass(frozen=True)
class DynamicsParameters:
    """The dynamics node's own parameters, checked (SI units)."""

    sigma_c2: float
    sigma_c3: float
    lambda_j: float
    hysteresis: float
    tick_mode: str
    executor: str
    tick_rate: float
    stale_timeout: float
    pair_wait: float
    reduced_dynamics_decimation: int
    diagnostics_period: float
    world_frame: str
    thread_priority: int
    cpu_dma_latency: int
    robot_description_topic: str
    executor: str
    backlog: str
    markers_rate: float

    @classmethod
    def from_values(cls, values: dict) -> 'DynamicsParameters':
        """From the checked values of :func:`declare` or :func:`values_from_file`."""
        return cls(**{spec.name: values[spec.name] for spec in DYNAMICS_PARAMETERS})

    @property
    def thresholds(self) -> dict:
        """Keyword arguments of ``DynamicsCore`` and ``DynamicsCore.set_thresholds``."""
        return {name: getattr(self, name) for name in THRESHOLD_NAMES}


def dynamics_core(values: dict, urdf: str = '', thresholds: dict | None = None):
    """``(robot, DynamicsParameters, DynamicsCore)`` from the dynamics node's checked
    values, the robot from ``urdf`` when given (see :func:`robot_from_values`), the core with
    ``thresholds`` when given (those in force at run time), else the values'; raise
    :class:`ParameterError` (the core checks the thresholds together)."""
    robot = robot_from_values(values, urdf)
    params = DynamicsParameters.from_values(values)
    return robot, params, DynamicsCore(robot, **(thresholds or params.thresholds))


def refused(exc: ParameterError | ParameterException) -> ParameterError:
    """A parameter refused at start-up as a ParameterError: ``exc`` itself, or rclpy's
    refusal of a parameter it declares itself (``use_sim_time``, as the node is made), in
    its words."""
    if isinstance(exc, ParameterError):
        return exc
    # rclpy's words end with ': <the parameter's name>'.
    detail, _, name = str(exc).rpartition(': ')
    return ParameterError(name, None, detail)


def node_or_exit(program: str, make_node: Callable[[], object]):
    """``make_node()``, the node a console script serves; for a bad parameter (see
    :func:`refused`), one line on stderr (``program: name ... allowed``) and exit status 2,
    rclpy shut down first."""
    try:
        return make_node()
    except (ParameterError, ParameterException) as exc:
        print(f'{program}: {refused(exc)}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(USAGE_STATUS)
