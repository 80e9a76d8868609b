#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Run a command with one busy process per core beside it, at normal priority, as a loaded
# machine would: `tools/busy_cores.sh make test`. The busy processes are stopped when the
# command ends, however it ends (also on Ctrl-C or SIGTERM); the exit status is the command's.
# BUSY_CORES=N sets how many (default: the cores this process may run on, nproc).
set -uo pipefail

if [ $# -eq 0 ]; then
  echo "usage: tools/busy_cores.sh COMMAND [ARG...]  (BUSY_CORES=N, default $(nproc))" >&2
  exit 2
fi
count="${BUSY_CORES:-$(nproc)}"
if ! [[ "$count" =~ ^[0-9]+$ ]]; then
  echo "busy_cores.sh: BUSY_CORES '$count': must be a whole number of processes" >&2
  exit 2
fi

busy=()
stop_busy() {
  if [ ${#busy[@]} -gt 0 ]; then
    kill "${busy[@]}" 2>/dev/null
    wait "${busy[@]}" 2>/dev/null
    busy=()
  fi
}
trap stop_busy EXIT
trap 'stop_busy; exit 130' INT
trap 'stop_busy; exit 143' TERM

for _ in $(seq 1 "$count"); do
  # A pure CPU loop: no I/O, no memory, at the priority the command runs at. Ctrl-C on the
  # terminal reaches them too; the EXIT trap ends any left.
  bash -c 'trap "exit 0" TERM INT; while :; do :; done' &
  busy+=("$!")
done
echo "busy_cores.sh: $count busy process(es) beside: $*" >&2

"$@"
status=$?
stop_busy
exit "$status"
