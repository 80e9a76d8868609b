"""Start project programs as processes of their own and stop them cleanly."""

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path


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
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self._log.close()
        return self.popen.returncode


def python_module(module: str, *args) -> list:
    """Command line running ``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *args]
