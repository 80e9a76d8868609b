# SPDX-License-Identifier: Apache-2.0
# The simulator and the dynamics node as two containers on one ROS domain, plus a one-shot
# monitor that prints one /ffm_dynamics/conditioning message and exits.
#
#   docker compose -f docker/compose.yaml up --build      (from the repository root)
#   docker compose -f docker/compose.yaml run --rm monitor
#   ROS_DOMAIN_ID=7 docker compose -f docker/compose.yaml up
#
# Networking: the project's default bridge network. env.sh keeps DDS discovery on localhost
# unless told otherwise, and each container is its own localhost, so every service sets
# ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. Fast DDS is limited to UDP: containers do not share
# /dev/shm, and its shared-memory transport would otherwise be tried between them.
name: ffm_dynamics

x-ffm: &ffm
  image: ffm_dynamics:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    RMW_IMPLEMENTATION: rmw_fastrtps_cpp
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4
  # tini as PID 1 forwards the stop signal; SIGINT is what rclpy and `ros2 run` shut down on.
  init: true
  stop_signal: SIGINT

services:
  sim:
    <<: *ffm
    # Same parameter file as the dynamics node: both load the same robot.
    command: [ros2, run, ffm_dynamics, sim_node,
              --ros-args, --params-file, config/ffm_dynamics.yaml]

  dynamics:
    <<: *ffm
    command: [ros2, run, ffm_dynamics, dynamics_node,
              --ros-args, --params-file, config/ffm_dynamics.yaml]
    depends_on: [sim]

  monitor:
    <<: *ffm
    # The type is given so that echo waits for the publisher instead of failing when it has
    # not been discovered yet; the QoS is the node's output QoS (reliable, volatile).
    command: [timeout, "120", ros2, topic, echo, --once,
              --qos-reliability, reliable, --qos-durability, volatile,
              /ffm_dynamics/conditioning, ffm_dynamics_msgs/msg/Conditioning]
    depends_on: [dynamics]
    restart: "no"
