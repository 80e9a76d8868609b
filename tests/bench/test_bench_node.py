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

pytestmark = pytest.mark.long(240)

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_node.py"
SERVERS = {"normal": ["relay", "dynamics", "dynamics_single_threaded", "dynamics_events"],
           "tuned": ["relay", "dynamics"]}


def _check_row(row, what):
    # A stalled load drops slots (load_dropped) rather than bursting them; every input it
    # did send must be answered.
    assert row["sent"] + row["load_dropped"] == 200, what
    assert row["skipped"] == 0, what
    assert 0.0 < row["p50_ms"] <= row["p99_ms"], what
    # Each output is received by DDS before its callback runs, and after it was stamped.
    assert 0.0 < row["delivered_p50_ms"] <= row["p50_ms"], what
    assert row["delivered_p50_ms"] <= row["delivered_p99_ms"] <= row["p99_ms"], what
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
                          capture_output=True, text=True, timeout=1800)
    figures = json.loads(results.read_text())
    memory = figures["memory"]
    # The status is that of the memory check and the ratio targets (met: 0, else 1), whatever
    # the figures of this short run turned out to be.
    io = figures["io"]["verdicts"]
    assert figures["passed"] == (memory["passed"] and figures["overload"]["met"]
                                 and all(v["met"] for v in io.values()))
    assert done.returncode == (0 if figures["passed"] else 1), done.stdout + done.stderr
    for line in ("ratio dynamics lean / relay", "ratio dyn. single_thr / relay",
                 "ratio dynamics events / relay", "target:", "memory: ",
                 "ratio dynamics lean / its I/O relay", "ratio dynamics events / its I/O relay",
                 "ratio dyn. single_thr / its I/O relay", "overload: joint states at 5000 Hz",
                 "target: backlog newest, p99 of the served ticks at delivery",
                 "first 1 s after the load starts", "answered; largest gap"):
        assert line in done.stdout, (line, done.stdout)
    assert list(io) == ["dynamics", "dynamics_single_threaded", "dynamics_events"]
    assert figures["machine"]["cores"] >= 1 and figures["machine"]["cpu"]
    for server in ("io_relay_lean", "dynamics", "io_relay_single_threaded",
                   "dynamics_single_threaded", "io_relay_events", "dynamics_events"):
        _check_row(figures["io"][server], ("io", server, figures["io"][server], done.stdout))
    # The first second of a new match: its first samples may be lost, so only its profile.
    for server in ("relay", "io_relay_lean", "dynamics"):
        assert len(figures["first_seconds"][server]["max_ms_by_step"]) == 4
    # The overload run's instruments under SCHED_FIFO where the machine allows it (root), and
    # then once more at normal priority; else at normal priority only, and the bench says so.
    overload = figures["overload"]
    assert overload["instrument_priority"] in (0, 20)
    plain = ["dynamics_plain"] if overload["instrument_priority"] else []
    if not plain:
        assert "not tuned: the overload run's instruments at normal priority" in done.stdout
    for server in ["dynamics", "dynamics_all", *plain]:
        assert overload[server]["received"] > 0, (server, done.stdout)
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


def test_an_unknown_robot_is_refused_in_one_line_with_exit_2():
    done = subprocess.run([sys.executable, str(BENCH), "--robot", "no_such_robot"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "--robot" in done.stderr and "'baxter'" in done.stderr, done.stderr
    assert not done.stdout
