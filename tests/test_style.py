# SPDX-License-Identifier: Apache-2.0
"""The habits of the field's model projects: a linter that passes and a license line in
every source file (as ament_flake8, ament_pep257 and ament_copyright do for ROS packages)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPDX = "SPDX-License-Identifier: Apache-2.0"
# Files whose format has no comment (JSON results, data) or that state the license in their
# own syntax (package.xml's <license>).
NO_COMMENT = {".json", ".csv", ".mcap", ".png", ".xml", ".md", ".txt", ".cfg", ".ini"}


def _tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    return [ROOT / name for name in out]


def test_ruff_finds_nothing():
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_source_file_carries_an_spdx_line():
    missing = []
    for path in _tracked():
        if path.suffix in NO_COMMENT or path.name.startswith(".") or not path.is_file() \
                or path.is_symlink() or "data" in path.relative_to(ROOT).parts:
            continue
        head = path.read_text(errors="replace").splitlines()[:3]
        if not head:  # an ament resource marker: empty by design
            continue
        if not any(SPDX in line for line in head):
            missing.append(str(path.relative_to(ROOT)))
    assert not missing, f"no '{SPDX}' in the first lines of: {missing}"
