# SPDX-License-Identifier: Apache-2.0
"""Regenerate the replay fixture: tests/data/sim_pass (a rosbag2 bag) and its golden file.

    source env.sh && python tools/make_fixture_bag.py

The bag holds 5 s of ``/joint_states`` (``sensor_msgs/JointState``) and ``/base_state``
(``nav_msgs/Odometry``) at 250 Hz from the MuJoCo simulator of ``sim_node`` (the robot of
config/ffm_dynamics.yaml, the panda on a 100 kg bus), its arm making one pass of 5 s from home
to near the singularity and back, so sigma_G goes through the exact, damped and frozen tiers
and back. Messages are built as ``sim_node`` builds them; the simulator runs here, not behind
DDS, so the bag is the same on every run. For each sample the base state is logged at its
stamp and the joint state half a period (2 ms) later; stamps start at T0 (a date in the past,
as any recording's). MCAP storage, rosbag2 metadata version 9; about 1.3 MB.

The golden file tests/data/sim_pass.golden.csv (stamp_ns, sigma_g, tier every 10th tick) is
``ffm-analyze``'s result on that bag with config/ffm_dynamics.yaml: a change in the numbers
shows as a diff of that file. Regenerate both after an intended change of the simulator or
the core, and review the diff.
"""

import argparse
import shutil
import sys
from pathlib import Path

from rclpy.serialization import serialize_message

from ffm_dynamics.bag.analysis import BASE_TYPE, GOLDEN_COLUMNS, JOINT_TYPE, analyze, write_csv
from ffm_dynamics.bag.bagio import add_topic, open_writer
from ffm_dynamics.bag.params_file import load_dynamics
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.ros.state_messages import joint_state_msg, odometry_msg
from ffm_dynamics.sim import ComputedTorqueTracker, Simulator, plan_pass

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / 'tests' / 'data'
BAG = DATA / 'sim_pass'
GOLDEN = DATA / 'sim_pass.golden.csv'
CONFIG = ROOT / 'config' / 'ffm_dynamics.yaml'

T0 = 1_700_000_000_000_000_000  # first stamp [ns]: 2023-11-14, in the past
DURATION = 5.0                  # [s]
RATE = 250.0                    # [Hz]; 500 Hz would make the bag larger than 2 MB
PERIOD = 5.0                    # [s] one pass home -> near singular -> home
GOLDEN_EVERY = 10               # [ticks]
# The joint state of a sample is logged half a period after its base state: replayed, each
# reaches the node well apart from the other (DDS keeps no order across topics), so the node
# pairs it with the base state of the same stamp on every run, as ffm-analyze does.
JOINT_LAG = round(0.5e9 / RATE)  # [ns]


def record(path, robot):
    """Simulate and write the bag at ``path``; return the number of samples."""
    motion = plan_pass(robot, name='panda', period=PERIOD)
    sim = Simulator(robot, tracker=ComputedTorqueTracker(motion))
    sim.reset(motion.home)
    steps = max(1, round(1.0 / (RATE * sim.timestep)))
    samples = round(DURATION * RATE) + 1
    n = sim.n
    writer = open_writer(path, 'mcap')
    joint = add_topic(writer, '/joint_states', JOINT_TYPE)
    base = add_topic(writer, '/base_state', BASE_TYPE)
    for i in range(samples):
        if i:
            sim.step(steps)
        q, v = sim.state()
        ns = T0 + round(sim.time * 1e9)
        stamp = stamp_from_ns(ns)
        writer.write(base, ns, serialize_message(odometry_msg(
            q[0:3], q[3:7], v[0:3], v[3:6], stamp, 'world', sim.base_frame)))
        writer.write(joint, ns + JOINT_LAG, serialize_message(joint_state_msg(
            sim.joint_names, q[7:7 + n], v[6:6 + n], sim.effort, stamp)))
    writer.close()
    return samples


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bag', type=Path, default=BAG)
    parser.add_argument('--golden', type=Path, default=GOLDEN)
    args = parser.parse_args(argv)
    robot, params, core = load_dynamics(CONFIG)
    if args.bag.exists():
        shutil.rmtree(args.bag)
    samples = record(args.bag, robot)
    series = analyze(args.bag, robot, params, core)
    write_csv(args.golden, series, columns=GOLDEN_COLUMNS, every=GOLDEN_EVERY)
    tiers = sorted({row['tier'] for row in series.rows})
    size = sum(p.stat().st_size for p in args.bag.iterdir())
    print(f'{args.bag}: {samples} samples, {size / 1e6:.2f} MB, tiers {tiers}; '
          f'{args.golden}: every {GOLDEN_EVERY}th of {len(series.rows)} ticks')
    return 0 if tiers == [0, 1, 2] else 1


if __name__ == '__main__':
    sys.exit(main())
