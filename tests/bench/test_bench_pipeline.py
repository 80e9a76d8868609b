# SPDX-License-Identifier: Apache-2.0
"""``make bench``'s pipeline benchmark runs end to end: one short pass, checked for content only.

No time is asserted (these machines are noisy): the run must complete, report every part of the
node's path, the library's and the compiled floor, and its exit status must be the verdict on
the target it prints and writes.
"""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_pipeline.py"
PARTS = ("node", "decode_compiled", "step_cdr", "decode", "pair_step", "step", "write",
         "floor")


def test_pipeline_bench_reports_its_parts_and_its_verdict(tmp_path):
    results = tmp_path / "pipeline.json"
    done = subprocess.run([sys.executable, str(BENCH), "--rounds", "1", "--results",
                           str(results)], capture_output=True, text=True, timeout=300)
    figures = json.loads(results.read_text())
    assert done.returncode == (0 if figures["met"] else 1), done.stdout + done.stderr
    assert "ratio node's path / compiled floor" in done.stdout
    assert ("target: the node's path at most 2x the compiled floor: "
            + ("met" if figures["met"] else "NOT met")) in done.stdout
    assert figures["calls"] == 400
    med = figures["median_us"]
    assert all(med[part] > 0.0 for part in PARTS), med
    assert figures["total_us"]["node"] == med["node"] > med["step_cdr"] > 0.0
    assert figures["total_us"]["library"] > med["pair_step"] > med["step"]
    assert figures["ratio_to_floor"] == figures["total_us"]["node"] / med["floor"]
    assert figures["machine"]["cores"] >= 1


def test_pipeline_bench_refuses_a_bad_argument():
    done = subprocess.run([sys.executable, str(BENCH), "--rounds", "0"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].endswith("--rounds 0: at least 1")
