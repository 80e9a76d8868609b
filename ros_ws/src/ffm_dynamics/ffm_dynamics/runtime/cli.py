# SPDX-License-Identifier: Apache-2.0
"""What every executable of the package answers to a bad argument: one line, exit status 2.

``prog: error: <what was wrong, and what is allowed>`` on stderr, as ``argparse`` words it, but
on one line (no usage block, no traceback): a user reads the one line, ``--help`` has the rest.
"""

import argparse
import os
import re
import sys
from typing import NoReturn

__all__ = ['USAGE_STATUS', 'OneLineParser', 'exit_usage', 'prog_name', 'ros_arguments_error']

USAGE_STATUS = 2  # as argparse, and as ROS tools answer a bad command line

# rcl's refusals of --ros-args, by the words that start them, with what is allowed instead.
_ROS_ARGUMENT_RULES = (
    ("Couldn't parse parameter override rule", '-p NAME:=VALUE (note the :=)'),
    ("Couldn't parse remap rule", '-r FROM:=TO'),
    ("Couldn't parse params file", '--params-file FILE, an existing YAML parameter file'),
    ("Couldn't parse log level", '--log-level LEVEL (debug, info, warn, error, fatal)'),
)


def prog_name() -> str:
    """The name the program was started by (``dynamics_node``, ``sim_node``, ...)."""
    return os.path.basename(sys.argv[0]).removesuffix('.py') or 'ffm_dynamics'


def exit_usage(prog: str, message: str) -> NoReturn:
    """Print ``prog: error: message`` as one line on stderr and exit with status 2."""
    print(f"{prog}: error: {' '.join(message.split())}", file=sys.stderr)
    raise SystemExit(USAGE_STATUS)


def ros_arguments_error(rcl_message: str) -> str:
    """Rcl's refusal of the command line (``failed to initialize rcl: Couldn't parse ...:
    '-p x=1'. Error: ..., at file.c:123``) as: the argument, then what is allowed."""
    text = rcl_message.split('failed to initialize rcl: ', 1)[-1]
    text = re.split(r'\. Error: |, at /', text, maxsplit=1)[0]
    for start, allowed in _ROS_ARGUMENT_RULES:
        if text.startswith(start):
            detail = re.search(r'Error: ([^,]*)', rcl_message)
            reason = f' ({detail.group(1).strip()})' if 'params file' in start and detail else ''
            return f'--ros-args: {text}{reason}; allowed: {allowed}'
    return f'--ros-args: {text}'


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line (and exit status 2)."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line and exit with status 2."""
        exit_usage(self.prog, f'{message} (see {self.prog} --help)')
