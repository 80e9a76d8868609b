# SPDX-License-Identifier: Apache-2.0
"""`make demo-control`: the three processes twice, the loop delay printed, plots, a clean end."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_make_demo_control_tracks_prints_the_loop_delay_and_writes_its_plots(tmp_path):
    out = tmp_path / "plots"
    # 3 s of simulated time per run: the circle's first three quarters, enough for the
    # feed-forward's advantage to show in the RMS error past the first half period.
    done = subprocess.run(
        ["make", "--no-print-directory", "demo-control", f"DEMO_OUTPUT={out}",
         "DEMO_CONTROL_ARGS=--seconds 3"], cwd=ROOT, capture_output=True, text=True,
        timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    rms = {name: float(value) for name, value in re.findall(
        r"^(PD alone|PD \+ feed-forward): \d+ ticks, RMS EE error ([0-9.e+-]+) mm",
        done.stdout, re.MULTILINE)}
    assert set(rms) == {"PD alone", "PD + feed-forward"}, done.stdout
    assert rms["PD + feed-forward"] <= rms["PD alone"] / 3.0, done.stdout
    assert re.search(r"loop delay .* p50 [0-9.]+ ms", done.stdout), done.stdout
    for name in ("control_tracking.png", "control_errors.png", "control_momentum.png"):
        assert (out / name).stat().st_size > 10_000
