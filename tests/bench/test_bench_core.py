# SPDX-License-Identifier: Apache-2.0
"""``make bench``'s core benchmark runs end to end: one short pass, checked for content only.

No time is asserted (these machines are noisy): the run must complete, report every robot with
its sizes and a ratio to the floor for each tier it reached, and its exit status must be the
verdict on the target it prints and writes.
"""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_core.py"
SIZES = {"panda": (7, 1, 1), "baxter": (14, 2, 2), "tiago_pro": (15, 2, 3), "talos": (28, 2, 16)}


def test_core_bench_reports_every_robot_and_its_verdict(tmp_path):
    results = tmp_path / "core.json"
    done = subprocess.run([sys.executable, str(BENCH), "--rounds", "1", "--calls", "3",
                           "--results", str(results)], capture_output=True, text=True,
                          timeout=300)
    figures = json.loads(results.read_text())
    both = figures["met"] and figures["compiled_met"]
    assert done.returncode == (0 if both else 1), done.stdout + done.stderr
    assert ("target: step() at most 1.5x the floor for every robot and tier: "
            + ("met" if figures["met"] else "NOT met")) in done.stdout
    assert ("target: step() at most 1.25x the compiled floor for every robot and tier: "
            + ("met" if figures["compiled_met"] else "NOT met")) in done.stdout
    assert set(figures["robots"]) == set(SIZES)
    for name, (n, m, r) in SIZES.items():
        robot = figures["robots"][name]
        assert (robot["n"], robot["m"], robot["r"]) == (n, m, r)
        assert f"{name} (n {n}, m {m}, r {r})" in done.stdout
        assert robot["tiers"] and set(robot["ratio_to_floor"]) == set(robot["tiers"])
        assert set(robot["ratio_to_compiled_floor"]) == set(robot["tiers"])
        assert all(value > 0.0 for value in robot["best_us"].values()), robot["best_us"]
        for key in ("step_cdr", "floor_compiled"):
            wait = robot["after_wait_us"][key]
            assert wait["back_to_back"] > 0.0 and wait["after_wait"] > 0.0, wait
            assert wait["ratio"] > 0.0, wait
    assert "after a 0.9 ms sleep (a 1 kHz node's wait between ticks)" in done.stdout
    assert "Gamma_ext_dot FD" in done.stdout
    assert figures["machine"]["cores"] >= 1


def test_core_bench_refuses_a_bad_argument():
    done = subprocess.run([sys.executable, str(BENCH), "--robots", "atlas"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].endswith(
        "--robots atlas: one of panda, baxter, tiago_pro, talos")
