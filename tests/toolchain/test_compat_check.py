# SPDX-License-Identifier: Apache-2.0
"""tools/check_compat.sh (`make test-compat`), what can be checked without making its
environment: it pins the oldest supported stack, the README states the range it checks, and
the tests it runs are ROS-free.
"""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / 'tools' / 'check_compat.sh'
# The Python packages of ROS besides the message packages (*_msgs): none is in the compat
# environment.
ROS_MODULES = ('rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'rpyutils', 'ament_index_python',
               'launch', 'launch_ros', 'builtin_interfaces', 'rcl_interfaces')


def _script_value(name):
    match = re.search(rf'^{name}=(\S+)$', SCRIPT.read_text(), re.MULTILINE)
    assert match, f'{name}= not found in {SCRIPT}'
    return match.group(1)


def _ros_free_tests():
    match = re.search(r'^ros_free_tests=\((.*?)^\)', SCRIPT.read_text(), re.MULTILINE | re.DOTALL)
    assert match, f'ros_free_tests=( ... ) not found in {SCRIPT}'
    return match.group(1).split()


def _required(package):
    match = re.search(rf'^{package}==(\S+)$', (REPO / 'requirements.txt').read_text(),
                      re.MULTILINE)
    assert match, f'{package} is not pinned in requirements.txt'
    return match.group(1)


def test_script_is_valid_bash():
    result = subprocess.run(['bash', '-n', str(SCRIPT)], capture_output=True, text=True,
                            timeout=30)
    assert (result.returncode, result.stderr) == (0, '')


def test_script_pins_ubuntu_24_04_and_the_oldest_pinocchio_3_release_that_installs():
    # Ubuntu 24.04's python3, python3-numpy and python3-scipy, which ROS 2 Jazzy runs on; pin
    # 3.4.0 is the oldest Pinocchio 3 wheel for that Python, of the series ros-jazzy-pinocchio
    # ships (3.x).
    assert (_script_value('python_version'), _script_value('pin_version'),
            _script_value('numpy_version'), _script_value('scipy_version')) == (
        '3.12', '3.4.0', '1.26.4', '1.11.4')


def test_readme_states_the_range_from_the_compat_pins_to_requirements():
    readme = ' '.join((REPO / 'README.md').read_text().split())  # as read, across line ends
    for name, floor, ceiling in (
            ('Pinocchio', _script_value('pin_version'), _required('pin')),
            ('NumPy', _script_value('numpy_version'), _required('numpy')),
            ('SciPy', _script_value('scipy_version'), _required('scipy'))):
        assert f'{name} {floor} to {ceiling}' in readme, name


def test_the_tests_it_runs_exist_and_collect_without_ros():
    paths = _ros_free_tests()
    assert 'tests/core' in paths
    for path in paths:
        assert (REPO / path).exists(), path
    # Collected in this environment with every ROS Python package made unimportable: an
    # import of rclpy, a message or launch package anywhere below these tests fails here
    # already, before the compat environment (which has none of them) would.
    blocker = textwrap.dedent(f"""
        import importlib.abc, sys
        class NoRos(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                top = name.partition('.')[0]
                if top in {ROS_MODULES!r} or top.endswith('_msgs'):
                    raise ModuleNotFoundError(f'{{top}} is ROS', name=name)
        sys.meta_path.insert(0, NoRos())
        import pytest
        sys.exit(pytest.main(sys.argv[1:]))
        """)
    result = subprocess.run([sys.executable, '-c', blocker, '--collect-only', '-q', *paths],
                            cwd=REPO, env=os.environ, capture_output=True, text=True,
                            timeout=240)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
