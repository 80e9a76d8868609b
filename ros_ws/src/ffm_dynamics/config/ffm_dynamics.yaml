# SPDX-License-Identifier: Apache-2.0
# Parameters of the ffm_dynamics reduced-dynamics node (ros2 run ffm_dynamics dynamics_node
# --ros-args --params-file config/ffm_dynamics.yaml). Defaults: the Franka panda on a 100 kg
# spacecraft bus. Units in brackets; `ros2 param describe` shows the ranges.
/**:
  ros__parameters:
    # The robot (read-only: it shapes the model). One source: robot_description (URDF XML),
    # else urdf_path, else robot (an example-robot-data name: panda, xarm7, ur5 with one end
    # effector; baxter, tiago_pro, talos with two).
    robot: panda
    urdf_path: ""
    robot_description: ""
    # End-effector frames in order; [default] = the robot's own (panda: [panda_hand_tcp];
    # baxter: [left_gripper, right_gripper]); for a URDF, the tips of its kinematic tree.
    ee_frames: [default]
    # Joints fixed at their neutral position; [default] = the robot's own (panda: the two
    # fingers; a URDF: none); [none] = none.
    locked_joints: [default]
    base_mass: 100.0          # [kg] bus replacing the base link; 0 = the URDF's own base
    base_com: [0.0, 0.0, 0.0] # [m] bus CoM in the base frame
    base_inertia: [10.0, 10.0, 10.0]  # [kg m^2] about the bus CoM, diagonal (3) or 3x3 (9)
    # Take the model from this topic's URDF (std_msgs/String, transient local, e.g.
    # /robot_description) instead of the source above; '' = off. sim_demo.launch.py sets it.
    robot_description_topic: ""

    # Three-tier damped inverse of J_oplus, compared against sigma_G = sigma_min(Gamma).
    # For the panda on this bus sigma_min(J_oplus) spans about [0, 0.21].
    sigma_c2: 0.04            # exact above, damped below
    sigma_c3: 0.01            # frozen below (must be < sigma_c2)
    lambda_j: 0.01            # Tikhonov damping (> 0); the damped gain peaks at s = lambda_j
    hysteresis: 0.0           # band above a threshold to leave a lower tier; 0 = none

    tick_mode: joint_state    # joint_state: tick per joint state; timer: at tick_rate
    tick_rate: 500.0          # [Hz] timer mode only
    executor: lean            # serving loop: lean, single_threaded or events (make bench compares)
    backlog: newest           # joint states queued during a tick: newest (others shed) or all
    stale_timeout: 0.1        # [s] largest base-state age relative to the joint state
    # [s] longest wait for the base state of a joint state's stamp when DDS delivers the joint
    # state first; 0 = pair at once with the base states there are (joint_state mode only)
    pair_wait: 0.0005
    reduced_dynamics_decimation: 1   # publish ~/reduced_dynamics every N-th tick
    diagnostics_period: 1.0   # [s]
    world_frame: world        # frame of v_c when the base state's frame_id is empty
    markers_rate: 30.0        # [Hz] ~/markers (RViz), built only while subscribed
    # SCHED_FIFO priority (1-99) of all the node's threads, for a low latency tail on a loaded
    # machine; needs CAP_SYS_NICE or an rtprio limit, else a warning. 0 = normal scheduling.
    thread_priority: 0
    # CPU wake-up latency [us] requested of the whole machine while the node runs (PM QoS,
    # /dev/cpu_dma_latency; needs root, else a warning): 0 keeps idle CPUs polling, which
    # halves the node's latency tail on a VM and draws more power. -1 = no request.
    cpu_dma_latency: -1

# The coordinated controller (ros2 run ffm_dynamics coordinated_controller): base attitude
# and EE pose relative to the system CoM, on the dynamics node's outputs; the robot above
# (only its effort limits are used). The targets, the circle and feed_forward are left to
# the command line or the launch file (control_demo.launch.py): feed_forward (true),
# base_attitude_target, ee_position_target, ee_orientation_target ([nan]: hold the first
# tick's), circle_radius [m] (0: none), circle_period [s] (4), circle_start [s] (0). This
# section comes after /** and so wins over it, and over `-p name:=value` (which rclpy puts
# under /**): override a value of it with `-p coordinated_controller:name:=value`.
coordinated_controller:
  ros__parameters:
    k_base: 100.0             # [N m/rad] base attitude stiffness
    d_base: 100.0             # [N m s/rad] base angular damping
    k_position: 400.0         # [N/m] EE position stiffness
    d_position: 60.0          # [N s/m] EE linear damping
    k_orientation: 10.0       # [N m/rad] EE orientation stiffness
    d_orientation: 2.0        # [N m s/rad] EE angular damping
    d_zeta: 1.0               # [mu_k units per s] self-motion damping
    base_torque_limit: 50.0   # [N m] per axis (reaction wheels); joints: the URDF's limits
    diagnostics_period: 1.0   # [s]
