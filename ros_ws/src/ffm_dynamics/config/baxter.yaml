# SPDX-License-Identifier: Apache-2.0
# baxter on a 100 kg bus (make demo ROBOT=baxter, make demo-control ROBOT=baxter): both
# grippers as end effectors (n 14, m 2, r 2); every parameter not set here takes its default
# (config/ffm_dynamics.yaml documents them all).
/**:
  ros__parameters:
    robot: baxter
    ee_frames: [default]      # [left_gripper, right_gripper]
    locked_joints: [default]  # the head pan and the four finger joints
    base_mass: 100.0
    base_com: [0.0, 0.0, 0.0]
    base_inertia: [10.0, 10.0, 10.0]
    # On this bus sigma_G spans about [0, 0.14]; the panda's thresholds fit.
    sigma_c2: 0.04
    sigma_c3: 0.01
    lambda_j: 0.01

sim_node:
  ros__parameters:
    # The arms take turns, 6 s each (make demo's 20 s shows both after the start-up): the
    # left, then the right stretches toward the zero configuration and back. Its elbow offset
    # keeps the line off an exact singularity: sigma_G bottoms out near 0.0066, so the pass
    # turns at 0.007, below sigma_c3.
    sigma_turn: 0.007
    period: 6.0
