# SPDX-License-Identifier: Apache-2.0
"""Start project programs as processes of their own and stop them cleanly."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ffm_dynamics.ros.stopping import stop_process_group


class Process:
    """A child process whose output goes to a temporary file, read back on demand."""

    def __init__(self, args, env=None, cwd=None):
        self._log = tempfile.NamedTemporaryFile(prefix="ffm-proc-", suffix=".log", delete=False)
        self.args = [str(a) for a in args]
        self.popen = subprocess.Popen(
            self.args, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env={**os.environ, **(env or {})}, cwd=cwd, start_new_session=True)

    @property
    def output(self) -> str:
        """Everything the process printed so far."""
        return Path(self._log.name).read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        """Wait for the process to end by itself; return its exit code."""
        return self.popen.wait(timeout=timeout)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (as Ctrl-C would), then SIGKILL if it does not end in time."""
        code = stop_process_group(self.popen, timeout)
        self._log.close()
        return code


def python_module(module: str, *args) -> list:
    """Command line running ``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *args]


def may_use_sched_fifo() -> bool:
    """Whether a process started from here may use SCHED_FIFO (root, CAP_SYS_NICE, rtprio)."""
    probe = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler("
                            "0, os.SCHED_FIFO, os.sched_param(1))"], capture_output=True)
    return probe.returncode == 0
