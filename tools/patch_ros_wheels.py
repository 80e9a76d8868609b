# SPDX-License-Identifier: Apache-2.0
"""Make the ROS 2 Jazzy wheels in a virtual environment usable by CMake.

The wheels' exported CMake targets name include directories of the machine they were built
on (``/opt/python/cp3XX-cp3XX/...``). CMake rejects an imported target whose include
directory does not exist, so every package that depends on a message package fails to
configure. This rewrites those paths, inside the given prefix only, to the running
interpreter's include directory and NumPy's include directory. Idempotent.

It also gives the prefix a ``local_setup.sh`` so colcon recognises it as an underlay.
"""

import re
import sys
import sysconfig
from pathlib import Path

import numpy

PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
NP_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include")


def patch(prefix: Path) -> int:
    """Rewrite the build machine's paths in ``prefix/share/*/cmake/*.cmake``; return a count."""
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    changed = 0
    for path in prefix.glob("share/*/cmake/*.cmake"):
        text = path.read_text()
        new = NP_INCLUDE.sub(np_include, text)
        new = PY_INCLUDE.sub(py_include, new)
        if new != text:
            path.write_text(new)
            changed += 1
    local_setup = prefix / "local_setup.sh"
    if not local_setup.exists():
        local_setup.write_text(
            "# The ROS 2 Jazzy wheels in this virtual environment form an underlay;\n"
            "# env.sh at the repository root sets its paths.\n")
        changed += 1
    return changed


if __name__ == "__main__":
    count = patch(Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
    print(f"patch_ros_wheels: {count} file(s) updated")
