#!/usr/bin/env bash
# Run a command with the machine's cores busy: `tools/stress.sh [-n N] CMD ARGS...`.
# Starts N CPU-bound processes (default: one per core), runs CMD, and stops the burners
# when CMD ends, fails or is interrupted (trap on EXIT/INT/TERM); exits with CMD's status.
set -u
burners=$(nproc)
if [[ "${1:-}" == "-n" ]]; then burners=$2; shift 2; fi
pids=()
stop_burners() {
    if ((${#pids[@]})); then kill "${pids[@]}" 2>/dev/null; wait "${pids[@]}" 2>/dev/null; fi
    pids=()
}
trap stop_burners EXIT
trap 'stop_burners; exit 130' INT
trap 'stop_burners; exit 143' TERM
for ((i = 0; i < burners; i++)); do
    python3 -c 'while True: pass' &
    pids+=($!)
done
echo "== stress: ${burners} CPU-bound processes (pids ${pids[*]}) while: $*"
start=$SECONDS
"$@"
status=$?
echo "== stress: '$*' exited ${status} after $((SECONDS - start)) s"
exit "${status}"
