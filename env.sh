# SPDX-License-Identifier: Apache-2.0
# Environment of the ffm_dynamics workspace. Source it from bash: `source env.sh`.
#
# With a system ROS 2 Jazzy (/opt/ros/jazzy) it sources that, then the .venv made on top of it
# (system site packages visible; Pinocchio and friends from pip). Without one, the ROS 2 Jazzy
# wheels in .venv are the underlay. Either way the colcon workspace ros_ws/install comes last.
# Set FFM_ROS=embedded to use the wheels even where a system ROS exists.

_ffm_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"

if [ -z "${FFM_ROS:-}" ]; then
  if [ -f /opt/ros/jazzy/setup.bash ]; then FFM_ROS=system; else FFM_ROS=embedded; fi
fi
export FFM_ROS

if [ "$FFM_ROS" = system ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
fi

if [ -f "$_ffm_root/.venv/bin/activate" ]; then
  VIRTUAL_ENV_DISABLE_PROMPT=1
  # shellcheck disable=SC1091
  source "$_ffm_root/.venv/bin/activate"
  if [ "$FFM_ROS" = embedded ]; then
    case ":${AMENT_PREFIX_PATH:-}:" in
      *":$_ffm_root/.venv:"*) ;;
      *) export AMENT_PREFIX_PATH="$_ffm_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
    case ":${CMAKE_PREFIX_PATH:-}:" in
      *":$_ffm_root/.venv:"*) ;;
      *) export CMAKE_PREFIX_PATH="$_ffm_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;;
    esac
  fi
  # The pin wheel (when pip installed it) ships Pinocchio's, Boost's and Eigen's CMake packages
  # in a cmeel prefix: the compiled tick (ffm_dynamics_core_cpp) builds against those.
  for _ffm_cmeel in "$_ffm_root"/.venv/lib/python3*/site-packages/cmeel.prefix; do
    if [ -d "$_ffm_cmeel" ]; then
      case ":${CMAKE_PREFIX_PATH:-}:" in
        *":$_ffm_cmeel:"*) ;;
        *) export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$_ffm_cmeel" ;;
      esac
    fi
  done
  unset _ffm_cmeel
fi

if [ -f "$_ffm_root/ros_ws/install/local_setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$_ffm_root/ros_ws/install/local_setup.bash"
fi

# The console scripts (dynamics_node, sim_node, ffm-replay, ffm-record, ffm-analyze) by name,
# as `ros2 run ffm_dynamics NAME` finds them.
if [ -d "$_ffm_root/ros_ws/install/ffm_dynamics/lib/ffm_dynamics" ]; then
  case ":$PATH:" in
    *":$_ffm_root/ros_ws/install/ffm_dynamics/lib/ffm_dynamics:"*) ;;
    *) export PATH="$_ffm_root/ros_ws/install/ffm_dynamics/lib/ffm_dynamics:$PATH" ;;
  esac
fi

# Fast DDS, the middleware both paths ship. Discovery stays on this host unless the user says
# otherwise (export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to reach other machines).
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset _ffm_root
