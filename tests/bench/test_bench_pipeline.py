# SPDX-License-Identifier: Apache-2.0
"""``make bench``'s pipeline benchmark runs end to end: one short pass, checked for content only.

No time is asserted (these machines are noisy): the run must complete, report every part and
both output paths, and its exit status must be the verdict on the target it prints and writes.
"""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_pipeline.py"
PARTS = ("decode", "pair_step", "step", "write", "fill", "serialize")


def test_pipeline_bench_reports_its_parts_and_its_verdict(tmp_path):
    results = tmp_path / "pipeline.json"
    done = subprocess.run([sys.executable, str(BENCH), "--rounds", "1", "--results",
                           str(results)], capture_output=True, text=True, timeout=300)
    figures = json.loads(results.read_text())
    assert done.returncode == (0 if figures["met"] else 1), done.stdout + done.stderr
    assert "ratio write / (fill + serialize)" in done.stdout
    assert ("target: at most 80 us per joint state: " + ("met" if figures["met"] else
                                                         "NOT met")) in done.stdout
    assert figures["calls"] == 400
    med = figures["median_us"]
    assert all(med[part] > 0.0 for part in PARTS), med
    assert figures["total_us"]["bytes"] > med["pair_step"] > med["step"]


def test_pipeline_bench_refuses_a_bad_argument():
    done = subprocess.run([sys.executable, str(BENCH), "--rounds", "0"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].endswith("--rounds 0: at least 1")
