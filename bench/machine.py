# SPDX-License-Identifier: Apache-2.0
"""The machine a benchmark ran on, as the benches print it and write it beside their figures."""

import os
from pathlib import Path


def machine() -> dict:
    """The machine of the run: CPU model (/proc/cpuinfo), cores, the 1-minute load."""
    try:
        model = next((line.split(':', 1)[1].strip() for line in
                      Path('/proc/cpuinfo').read_text().splitlines()
                      if line.startswith('model name')), 'unknown CPU')
    except OSError:
        model = 'unknown CPU'
    return {'cpu': model, 'cores': os.cpu_count(), 'load_1min': os.getloadavg()[0]}
