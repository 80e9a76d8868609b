# SPDX-License-Identifier: Apache-2.0
"""``ffm-analyze`` on a two-arm robot (baxter: m = 2, r = 2): a CSV column pair per EE, the
output bag's per-EE conditioning, and the plots, against the core run here on the same
states."""

import numpy as np
import yaml
from bagtools import CONFIG, NODE_NS, read_bag, run_tool
from rclpy.serialization import serialize_message

from ffm_dynamics.bag.analysis import BASE_TYPE, JOINT_TYPE, read_csv
from ffm_dynamics.bag.bagio import add_topic, open_writer
from ffm_dynamics.core import DynamicsCore, load_robot
from helpers.robot_io import joint_state, odometry, random_states

T0 = 1_700_000_000_000_000_000
DT = 4_000_000  # 250 Hz, as the fixture
TICKS = 20


def _bag(path, robot, states):
    writer = open_writer(path, 'mcap')
    joint = add_topic(writer, '/joint_states', JOINT_TYPE)
    base = add_topic(writer, '/base_state', BASE_TYPE)
    for k, (q, v) in enumerate(states):
        ns = T0 + k * DT
        writer.write(base, ns, serialize_message(odometry(q, v, ns, child=robot.base_frame)))
        writer.write(joint, ns + DT // 2, serialize_message(
            joint_state(robot.joint_names, q, v, ns)))
    writer.close()


def test_the_csv_has_block_and_held_sigma_per_end_effector(tmp_path):
    params = yaml.safe_load(CONFIG.read_text())
    node = params["/**"]["ros__parameters"]
    node["robot"] = "baxter"
    params_path = tmp_path / "params.yaml"
    params_path.write_text(yaml.safe_dump(params))
    robot = load_robot("baxter", base_mass=node["base_mass"], base_com=node["base_com"],
                       base_inertia=node["base_inertia"])
    states = random_states(robot.model, TICKS, seed=21)
    _bag(tmp_path / "in", robot, states)
    done = run_tool("ffm-analyze", tmp_path / "in", "-o", tmp_path / "out.mcap", "--csv",
                    tmp_path / "ticks.csv", "--plot", tmp_path / "plots", "--params-file",
                    params_path, timeout=120.0)
    assert done.returncode == 0, done.stderr
    core = DynamicsCore(robot, sigma_c2=node["sigma_c2"], sigma_c3=node["sigma_c3"],
                        lambda_j=node["lambda_j"], hysteresis=node["hysteresis"])
    ticks = [core.step(q, v) for q, v in states]
    rows = read_csv(tmp_path / "ticks.csv")
    assert len(rows) == TICKS
    frames = ("left_gripper", "right_gripper")
    for row, tick in zip(rows, ticks):
        # CSV floats are written with repr: they read back exactly; the same computation in
        # two processes agrees to round-off (1e-12 of O(0.1) values).
        for i, frame in enumerate(frames):
            assert np.isclose(float(row[f"sigma_block[{frame}]"]), tick.ee_sigma_block[i],
                              rtol=1e-12, atol=0)
            assert np.isclose(float(row[f"sigma_held[{frame}]"]), tick.ee_sigma_held[i],
                              rtol=1e-12, atol=0)
        assert int(row["limiting_ee"]) == tick.limiting_ee and int(row["r"]) == 2
        # The stacked J_oplus is no better conditioned than either arm held, nor that than
        # the arm's block alone (Conditioning.msg).
        for frame in frames:
            assert (float(row["sigma_min_j"]) <= float(row[f"sigma_held[{frame}]"]) * (1 + 1e-12)
                    <= float(row[f"sigma_block[{frame}]"]) * (1 + 2e-12))
    out = read_bag(tmp_path / "out")
    conditioning = [m for _, m in out[f"{NODE_NS}/conditioning"]]
    assert all(list(m.ee_frames) == list(frames) for m in conditioning)
    motion = [m for _, m in out[f"{NODE_NS}/self_motion"]]
    assert all((m.n_hat.rows, m.n_hat.cols) == (14, 2) for m in motion)
    for name in ("conditioning.png", "self_motion.png"):
        assert (tmp_path / "plots" / name).read_bytes().startswith(b"\x89PNG"), name
