# SPDX-License-Identifier: Apache-2.0
"""tools/check_toolchain.sh: a missing compiler or Pinocchio C++ package is one line from make.

The check runs in the environment env.sh gives the tests (CMAKE_PREFIX_PATH with the wheel's
cmeel prefix, or the system ROS); the cases below take one thing away each.
"""

import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CHECK = REPO / 'tools' / 'check_toolchain.sh'


def _run(args, **env):
    return subprocess.run(args, cwd=REPO, env={**os.environ, **env}, capture_output=True,
                          text=True, timeout=120)


def _one_line(result, *words):
    assert result.returncode == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('build: '), result.stderr
    for word in words:
        assert word in lines[0]
    return lines[0]


def test_check_passes_silently_where_the_suite_was_built():
    result = _run(['bash', str(CHECK)])
    assert (result.returncode, result.stdout, result.stderr) == (0, '', '')


def test_missing_compiler_is_one_line_naming_it():
    _one_line(_run(['bash', str(CHECK)], CXX='/nonexistent/c++'), 'C++ compiler', 'g++')


def test_broken_compiler_is_one_line_naming_it():
    _one_line(_run(['bash', str(CHECK)], CXX='false'), "'false' cannot build")


def test_missing_pinocchio_package_is_one_line_naming_it(tmp_path):
    system = [Path(p) / 'pinocchioConfig.cmake' for p in (
        '/usr/lib/cmake/pinocchio', '/usr/share/pinocchio/cmake',
        '/usr/local/lib/cmake/pinocchio')]
    if any(p.exists() for p in system):
        pytest.skip('this system has a Pinocchio C++ package of its own')
    _one_line(_run(['bash', str(CHECK)], CMAKE_PREFIX_PATH=str(tmp_path)),
              'Pinocchio C++ package', 'ros-jazzy-pinocchio')


def test_make_build_stops_at_the_check_before_colcon():
    # -W: as if the check had changed, so that the build recipe runs; -o: the .venv counts as
    # up to date. The check fails first, so nothing is built and the stamp stays.
    result = _run(['make', '--no-print-directory', '-W', 'tools/check_toolchain.sh', '-o',
                   '.venv/.ffm-installed', 'build'], CXX='/nonexistent/c++')
    assert result.returncode != 0
    # make's own "Error 2" line reads "make[N]: ..." when this runs under make test.
    ours = [line for line in result.stderr.splitlines()
            if not re.match(r'make(\[\d+\])?: ', line)]
    assert len(ours) == 1 and 'C++ compiler' in ours[0], result.stderr
    assert 'colcon' not in result.stdout.split('check_toolchain.sh')[-1]
    assert 'CMake' not in result.stdout + result.stderr
