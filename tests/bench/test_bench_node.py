# SPDX-License-Identifier: Apache-2.0
"""``make bench``'s node benchmark runs end to end: a short, slow run, checked for content only.

No time is asserted (these machines are noisy): the run must complete, every input of the
measured window must be answered at 200 Hz by the relay and by the node with each serving
loop, the CPU and memory figures must be there, and the figures must be written.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_node.py"
SERVERS = {"normal": ["relay", "dynamics", "dynamics_single_threaded", "dynamics_events"],
           "tuned": ["relay", "dynamics"]}


def _check_row(row, what):
    # A stalled load drops slots (load_dropped) rather than bursting them; every input it
    # did send must be answered.
    assert row["sent"] + row["load_dropped"] == 200, what
    assert row["skipped"] == 0, what
    assert 0.0 < row["p50_ms"] <= row["p99_ms"], what
    # A server that answered 200 inputs used CPU and holds memory (at least its interpreter).
    assert row["cpu_ms_per_tick"] > 0.0 and row["cpu_percent"] > 0.0, what
    assert row["rss_start_mb"] > 10.0 and row["rss_end_mb"] > 10.0, what


# Six servers started and measured one after another: three minutes beside builds and busy
# processes. The timeout, as the bench's own below, only catches a hang.
@pytest.mark.timeout(600)
def test_node_bench_compares_the_serving_loops_and_writes_its_figures(tmp_path):
    results = tmp_path / "node.json"
    done = subprocess.run([sys.executable, str(BENCH), "--rate", "200", "--seconds", "1",
                           "--memory-seconds", "1", "--priority", "0", "--cpu-latency", "0",
                           "--results", str(results)],
                          capture_output=True, text=True, timeout=600)
    figures = json.loads(results.read_text())
    memory = figures["memory"]
    # The status is the memory check's (PASS: 0, FAIL: 1), whatever the growth of this short
    # run turned out to be.
    assert done.returncode == (0 if memory["passed"] else 1), done.stdout + done.stderr
    for line in ("ratio dynamics lean / relay", "ratio dyn. single_thr / relay",
                 "ratio dynamics events / relay", "target:", "memory: "):
        assert line in done.stdout, (line, done.stdout)
    verdict = "PASS" if memory["growth_mb"] < memory["limit_mb"] else "FAIL"
    assert f"(limit 5 MB): {verdict}" in done.stdout
    assert memory["passed"] == (verdict == "PASS")
    assert memory["growth_mb"] == memory["dynamics"]["rss_end_mb"] - memory["dynamics"][
        "rss_start_mb"]
    # The tuned run holds the CPU latency request where the machine allows it (root).
    runs = ["normal", "tuned"] if "tuned" in figures else ["normal"]
    assert figures["tuning"] == ("cpu_dma_latency 0 us" if "tuned" in figures else "none")
    if "tuned" not in figures:
        assert "not tuned: /dev/cpu_dma_latency refused" in done.stdout
    for run in runs:
        assert list(figures[run]) == SERVERS[run]
        for server in SERVERS[run]:
            _check_row(figures[run][server], (run, server, figures[run][server], done.stdout))
    _check_row(memory["dynamics"], ("memory", memory, done.stdout))
