# SPDX-License-Identifier: Apache-2.0
"""Every executable answers a bad argument, parameter or file with one line and exit status 2:
the line names what was wrong and what is allowed; no traceback."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("ffm_dynamics_msgs", reason="needs the built workspace (make build)")

from ament_index_python.packages import get_package_prefix  # noqa: E402

from helpers.node_driver import CONFIG  # noqa: E402

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "sim_pass"
MALFORMED = ["--ros-args", "-p", "sigma_c2=-1"]  # ':=' written '='
MISSING_FILE = "/nonexistent/ffm_params.yaml"


def _command(name):
    if name == "demo":
        return [sys.executable, "-m", "ffm_dynamics.demos.demo", "--seconds", "5"]
    if name == "control_demo":
        return [sys.executable, "-m", "ffm_dynamics.demos.control_demo", "--seconds", "1"]
    return [str(Path(get_package_prefix("ffm_dynamics")) / "lib" / "ffm_dynamics" / name)]


@pytest.fixture(scope="module")
def unknown_robot_params(tmp_path_factory):
    """The default parameter file with a robot no one knows."""
    params = yaml.safe_load(CONFIG.read_text())
    params["/**"]["ros__parameters"]["robot"] = "r2d2"
    path = tmp_path_factory.mktemp("params") / "unknown_robot.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


@pytest.fixture(scope="module")
def bad_qos_params(tmp_path_factory):
    """A reliability no DDS has, for a topic of each node: the dynamics node's and the
    simulator's joint states, the controller's joint commands."""
    def bad():
        return {"reliability": "sometimes"}  # one dict each: YAML aliases are refused by rcl
    overrides = {"/joint_states": {"subscription": bad(), "publisher": bad()},
                 "/joint_commands": {"publisher": bad()}}
    path = tmp_path_factory.mktemp("params") / "bad_qos.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"qos_overrides": overrides}}}))
    return path


def _cases(unknown, bad_qos):
    nodes = {
        "malformed --ros-args": (MALFORMED, ["sigma_c2=-1", "NAME:=VALUE"]),
        "missing --params-file": (["--ros-args", "--params-file", MISSING_FILE],
                                  [MISSING_FILE, "existing YAML"]),
        "unknown robot": (["--ros-args", "--params-file", unknown], ["'r2d2'", "panda"]),
        "use_sim_time not a bool": (["--ros-args", "-p", "use_sim_time:=maybe"],
                                    ["parameter 'use_sim_time'", "'maybe'", "'BOOL'"]),
        "bad QoS override": (["--ros-args", "--params-file", bad_qos],
                             ["parameter 'qos_overrides./joint_", "`sometimes`",
                              "reliable or best_effort"]),
    }
    tools = {
        "ffm-replay": {"malformed --ros-args": ([FIXTURE, *MALFORMED], ["--ros-args", "--help"]),
                       "missing bag": (["/nonexistent/bag"], ["/nonexistent/bag", "no such bag"])},
        "ffm-record": {"malformed --ros-args": (["out", "--topics", "/x", *MALFORMED],
                                                ["--ros-args", "--help"]),
                       "unknown storage": (["out", "--topics", "/x", "--storage", "tape"],
                                           ["'tape'", "mcap"]),
                       "negative duration": (["out", "--topics", "/x", "--duration", "-1"],
                                             ["--duration -1.0", ">= 0"])},
        "ffm-analyze": {
            "malformed --ros-args": ([FIXTURE, "-o", "out", *MALFORMED],
                                     ["--ros-args", "--help"]),
            "missing --params-file": ([FIXTURE, "-o", "out", "--params-file", MISSING_FILE],
                                      [MISSING_FILE]),
            "unknown robot": ([FIXTURE, "-o", "out", "--params-file", unknown],
                              ["'r2d2'", "panda"])},
        "demo": {"malformed --ros-args": (MALFORMED, ["--ros-args", "--help"]),
                 "missing --params-file": (["--params-file", MISSING_FILE],
                                           [MISSING_FILE, "no such file"]),
                 "unknown robot": (["--params-file", unknown], ["'r2d2'", "panda"])},
        "control_demo": {"malformed --ros-args": (MALFORMED, ["--ros-args", "--help"]),
                         "missing --params-file": (["--params-file", MISSING_FILE],
                                                   [MISSING_FILE, "no such file"]),
                         "unknown robot": (["--params-file", unknown], ["'r2d2'", "panda"])},
    }
    cases = [(name, what, *case)
             for name in ("dynamics_node", "sim_node", "coordinated_controller")
             for what, case in nodes.items()]
    cases += [(name, what, *case) for name, table in tools.items()
              for what, case in table.items()]
    return cases


CASE_IDS = [f"{name}-{what}" for name, what, *_ in _cases("unknown", "bad_qos")]


@pytest.mark.parametrize("case", range(len(CASE_IDS)), ids=CASE_IDS)
def test_a_bad_argument_gets_one_line_and_status_2(case, unknown_robot_params, bad_qos_params,
                                                   tmp_path):
    name, what, args, expected = _cases(unknown_robot_params, bad_qos_params)[case]
    done = subprocess.run([*_command(name), *map(str, args)], cwd=tmp_path,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=240)  # only a hang: a demo's children fail after their start-up
    # The error on stderr; the demo's live view may have started on stdout.
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, done.stdout + done.stderr
    assert len(lines) == 1, lines
    assert "Traceback" not in done.stdout + done.stderr
    for part in expected:
        assert part in lines[0], (part, lines[0])
