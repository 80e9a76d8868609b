"""``make bench``'s node benchmark runs end to end: a short, slow run, checked for content only.

No time is asserted (these machines are noisy): the run must complete, every input of the
measured window must be answered at 200 Hz, and the figures must be written.
"""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_node.py"


def test_node_bench_measures_relay_and_node_and_writes_its_figures(tmp_path):
    results = tmp_path / "node.json"
    done = subprocess.run([sys.executable, str(BENCH), "--rate", "200", "--seconds", "1",
                           "--priority", "0", "--cpu-latency", "0", "--results", str(results)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ratio dynamics / relay" in done.stdout and "target:" in done.stdout
    figures = json.loads(results.read_text())
    # The tuned run holds the CPU latency request where the machine allows it (root).
    runs = ["normal", "tuned"] if "tuned" in figures else ["normal"]
    assert figures["tuning"] == ("cpu_dma_latency 0 us" if "tuned" in figures else "none")
    if "tuned" not in figures:
        assert "not tuned: /dev/cpu_dma_latency refused" in done.stdout
    for run, server in ((run, server) for run in runs for server in ("relay", "dynamics")):
        row = figures[run][server]
        # A stalled load drops slots (load_dropped) rather than bursting them; every input it
        # did send must be answered.
        assert row["sent"] + row["load_dropped"] == 200, (run, server, row, done.stdout)
        assert row["skipped"] == 0, (run, server, row, done.stdout)
        assert 0.0 < row["p50_ms"] <= row["p99_ms"]
