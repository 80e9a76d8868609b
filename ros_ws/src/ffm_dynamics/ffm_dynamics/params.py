"""Parameters shared by the nodes: declarations with descriptors, and reading them validated.

Every parameter is declared with a description (units in brackets), a type, a range where
rclpy can enforce one, and ``read_only`` where it shapes the model. Values come from the
``config/*.yaml`` files passed as ``--params-file``. A value the core refuses is reported as
a :class:`ParameterError` naming the parameter, the value and what is allowed.
"""

import math
from dataclasses import dataclass

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.exceptions import ParameterException as RclpyParameterException
from rclpy.parameter import Parameter

from .core import (ROBOTS, SUGGESTED_THRESHOLDS, RobotConfigError, UnknownFrameError,
                   UnknownJointError, load_robot)
from .core import ParameterError as CoreParameterError
from .spin import EXECUTORS

__all__ = ['ParameterError', 'declare_robot_parameters', 'declare_dynamics_parameters',
           'declare_table', 'example_robot_name', 'parameter_value',
           'load_robot_from_parameters', 'read_dynamics_parameters', 'DynamicsParameters']

TICK_MODES = ('joint_state', 'timer')


class ParameterError(ValueError):
    """A parameter value that is not allowed; the message is the one line a user reads."""

    def __init__(self, name, value, allowed, *, message=None):
        super().__init__(message or
                         f"parameter '{name}': value {value!r} is not allowed: {allowed}")
        self.name = name

    @classmethod
    def from_rclpy(cls, name, exc: RclpyParameterException):
        """rclpy's refusal (out of a descriptor's range, wrong type) as the one-line error."""
        text = str(exc).removesuffix(f': {name}')
        return cls(name, None, None, message=f"parameter '{name}': {text}")


def _descriptor(kind, description, *, read_only=False, lo=None, hi=None):
    descriptor = ParameterDescriptor(type=kind, description=description, read_only=read_only)
    if kind == ParameterType.PARAMETER_DOUBLE and lo is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    if kind == ParameterType.PARAMETER_INTEGER and lo is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return descriptor


S = ParameterType.PARAMETER_STRING
D = ParameterType.PARAMETER_DOUBLE
I = ParameterType.PARAMETER_INTEGER  # noqa: E741 (the ROS type letter)
SA = ParameterType.PARAMETER_STRING_ARRAY
DA = ParameterType.PARAMETER_DOUBLE_ARRAY
B = ParameterType.PARAMETER_BOOL

ROBOT_PARAMETERS = (
    ('robot', 'panda', S,
     f"example-robot-data robot by name ({', '.join(sorted(ROBOTS))}); used when urdf_path "
     "and robot_description are empty", {}),
    ('urdf_path', '', S, 'URDF file of the robot (overrides robot)', {}),
    ('robot_description', '', S, 'URDF XML of the robot (overrides robot and urdf_path)', {}),
    ('ee_frame', '', S, "end-effector frame; '' = the robot's default", {}),
    ('locked_joints', Parameter.Type.STRING_ARRAY, SA,
     "arm joints fixed at their neutral position; unset = the robot's default, [''] = none",
     {}),
    ('base_mass', 100.0, D, 'mass of the spacecraft bus replacing the base link [kg]; '
     "0 = keep the URDF's base inertia", {'lo': 0.0, 'hi': 1.0e6}),
    ('base_com', [0.0, 0.0, 0.0], DA, 'CoM of the bus in the base frame [m]', {}),
    ('base_inertia', [10.0, 10.0, 10.0], DA,
     'inertia of the bus about its CoM, diagonal (3) or row-major 3x3 (9) [kg m^2]', {}),
)

# Defaults: the panda on a 100 kg bus, as config/ffm_dynamics.yaml.
PANDA = SUGGESTED_THRESHOLDS['panda']

DYNAMICS_PARAMETERS = (
    ('sigma_c2', PANDA['sigma_c2'], D, 'sigma_G threshold between the exact and the damped tier '
     '[units of sigma(Gamma)]; must exceed sigma_c3', {'lo': 0.0, 'hi': 1.0e3}),
    ('sigma_c3', PANDA['sigma_c3'], D, 'sigma_G threshold below which the inverse is frozen '
     '[units of sigma(Gamma)]', {'lo': 0.0, 'hi': 1.0e3}),
    ('lambda_j', PANDA['lambda_j'], D,
     'Tikhonov damping of the damped tier [units of sigma(J_oplus)]; > 0',
     {'lo': 0.0, 'hi': 1.0e3}),
    ('hysteresis', 0.0, D, 'band above each threshold that sigma_G must clear to leave a '
     'lower tier [units of sigma(Gamma)]; 0 = tiers exactly as specified',
     {'lo': 0.0, 'hi': 1.0e3}),
    ('tick_mode', 'joint_state', S, "'joint_state': tick on every joint state once a base "
     "state has arrived; 'timer': tick at tick_rate with the latest of each", {}),
    ('executor', 'lean', S, "serving loop in joint_state mode: 'lean' (the project's, see "
     "ffm_dynamics.spin), 'single_threaded' or 'events' (rclpy's stock and events executors); "
     "timer mode serves with 'single_threaded' unless 'events'", {}),
    ('tick_rate', 500.0, D, 'tick rate in timer mode [Hz]', {'lo': 0.1, 'hi': 1.0e4}),
    ('stale_timeout', 0.1, D, 'largest age of the base state relative to the joint state '
     '(and, in timer mode, of the joint state relative to now) [s]', {'lo': 1e-6, 'hi': 1e3}),
    ('reduced_dynamics_decimation', 1, I, 'publish ~/reduced_dynamics every N-th tick [ticks]',
     {'lo': 1, 'hi': 100000}),
    ('diagnostics_period', 1.0, D, 'period of /diagnostics [s]', {'lo': 0.01, 'hi': 3600.0}),
    ('world_frame', 'world', S, "frame of v_c, used when the base state's frame_id is empty",
     {}),
    ('thread_priority', 0, I, "SCHED_FIFO priority of all the node's threads, 1 to 99 (needs "
     'CAP_SYS_NICE or an rtprio limit; refused: a warning, normal scheduling); 0 = normal '
     'scheduling', {'lo': 0, 'hi': 99}),
    ('cpu_dma_latency', -1, I, 'CPU wake-up latency [us] requested of the whole machine '
     '(PM QoS, /dev/cpu_dma_latency) while the node runs; 0 = idle CPUs poll: the lowest '
     'latency, more power (needs root; refused: a warning); -1 = no request',
     {'lo': -1, 'hi': 1_000_000_000}),
)

THRESHOLD_NAMES = ('sigma_c2', 'sigma_c3', 'lambda_j', 'hysteresis')


def declare_table(node, table, read_only):
    """Declare ``(name, default, type, description, limits)`` rows; ``read_only(name)``."""
    for name, default, kind, description, limits in table:
        try:
            node.declare_parameter(name, default, _descriptor(
                kind, description, read_only=read_only(name), **limits))
        except RclpyParameterException as exc:
            raise ParameterError.from_rclpy(name, exc) from exc


def declare_robot_parameters(node):
    """Declare the robot's parameters (all read-only: they shape the model)."""
    declare_table(node, ROBOT_PARAMETERS, lambda name: True)


def declare_dynamics_parameters(node):
    """Declare the dynamics node's own parameters; the thresholds may change at run time."""
    declare_table(node, DYNAMICS_PARAMETERS, lambda name: name not in THRESHOLD_NAMES)


def parameter_value(node, name):
    """The value of parameter ``name`` of ``node``, None when declared without a value."""
    try:
        return node.get_parameter(name).value
    except Exception:  # noqa: BLE001 - rclpy's ParameterUninitializedException
        return None


def example_robot_name(node):
    """The example-robot-data name the robot comes from, or None for a URDF source."""
    if parameter_value(node, 'robot_description') or parameter_value(node, 'urdf_path'):
        return None
    return parameter_value(node, 'robot')


def load_robot_from_parameters(node):
    """Load the robot the parameters describe; raise :class:`ParameterError`."""
    description = parameter_value(node, 'robot_description')
    urdf_path = parameter_value(node, 'urdf_path')
    name = parameter_value(node, 'robot')
    source = {}
    if description:
        source = {'urdf_string': description}
    elif urdf_path:
        source = {'urdf_path': urdf_path}
    elif name not in ROBOTS:
        raise ParameterError('robot', name, f"one of {', '.join(sorted(ROBOTS))}, or set "
                             "urdf_path or robot_description")
    else:
        source = {'name': name}
    locked = parameter_value(node, 'locked_joints')
    if locked is not None:
        locked = tuple(j for j in locked if j)
    base_mass = parameter_value(node, 'base_mass')
    base = {}
    if base_mass:
        inertia = list(parameter_value(node, 'base_inertia'))
        if len(inertia) == 9:
            inertia = [inertia[0:3], inertia[3:6], inertia[6:9]]
        elif len(inertia) != 3:
            raise ParameterError('base_inertia', inertia, '3 (diagonal) or 9 (3x3) numbers')
        com = list(parameter_value(node, 'base_com'))
        if len(com) != 3:
            raise ParameterError('base_com', com, '3 numbers [m]')
        base = {'base_mass': base_mass, 'base_com': com, 'base_inertia': inertia}
    try:
        return load_robot(**source, ee_frame=parameter_value(node, 'ee_frame') or None,
                          locked_joints=locked, **base)
    except RobotConfigError as exc:
        name = _parameter_of(exc, source)
        value = parameter_value(node, name)
        if name == 'robot_description':
            value = f'<{len(value)} characters of URDF>'
        elif isinstance(value, (list, tuple)):
            value = list(value)
        raise ParameterError(name, value, str(exc)) from exc


def _parameter_of(exc, source):
    """The parameter a robot-loading error is about."""
    if isinstance(exc, UnknownFrameError) or str(exc).startswith('ee_frame'):
        return 'ee_frame'
    if isinstance(exc, UnknownJointError):
        return 'locked_joints'
    for name in ('base_mass', 'base_com', 'base_inertia'):
        if str(exc).startswith(name):
            return name
    return {'name': 'robot', 'urdf_path': 'urdf_path'}.get(next(iter(source)),
                                                          'robot_description')


@dataclass(frozen=True)
class DynamicsParameters:
    """The dynamics node's validated parameters (SI units)."""

    sigma_c2: float
    sigma_c3: float
    lambda_j: float
    hysteresis: float
    tick_mode: str
    executor: str
    tick_rate: float
    stale_timeout: float
    reduced_dynamics_decimation: int
    diagnostics_period: float
    world_frame: str
    thread_priority: int
    cpu_dma_latency: int

    @property
    def thresholds(self):
        """Keyword arguments of ``DynamicsCore`` and ``DynamicsCore.set_thresholds``."""
        return {name: getattr(self, name) for name in THRESHOLD_NAMES}


def read_dynamics_parameters(node):
    """Read the node's own parameters; raise :class:`ParameterError` for a bad value."""
    values = {name: parameter_value(node, name) for name, *_ in DYNAMICS_PARAMETERS}
    if values['tick_mode'] not in TICK_MODES:
        raise ParameterError('tick_mode', values['tick_mode'], f'one of {TICK_MODES}')
    if values['executor'] not in EXECUTORS:
        raise ParameterError('executor', values['executor'], f'one of {EXECUTORS}')
    for name in THRESHOLD_NAMES + ('tick_rate', 'stale_timeout', 'diagnostics_period'):
        if not math.isfinite(values[name]):
            raise ParameterError(name, values[name], 'a finite number')
    return DynamicsParameters(**values)


def threshold_error(exc: CoreParameterError) -> ParameterError:
    """The core's refusal of a threshold, as the one-line parameter error."""
    allowed = str(exc).split('is not allowed: ', 1)[-1]
    return ParameterError(exc.name, exc.value, allowed)
