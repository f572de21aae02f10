#!/usr/bin/env bash
# Run a command with the machine's cores busy: `tools/stress.sh [-n N] CMD ARGS...`.
# Starts N CPU-bound processes (default: one per core), runs CMD, and stops the burners when
# CMD ends or fails; SIGINT/SIGTERM to this script stop CMD and the burners too. Exits with
# CMD's status.
set -u
burners=$(nproc)
if [[ "${1:-}" == "-n" ]]; then burners=$2; shift 2; fi
pids=()
command_pid=
stop_burners() {
    if ((${#pids[@]})); then kill "${pids[@]}" 2>/dev/null; wait "${pids[@]}" 2>/dev/null; fi
    pids=()
}
on_signal() {  # $1: the signal, $2: the exit status
    [[ -n "$command_pid" ]] && kill "-$1" "$command_pid" 2>/dev/null && wait "$command_pid"
    stop_burners
    exit "$2"
}
trap stop_burners EXIT
trap 'on_signal INT 130' INT
trap 'on_signal TERM 143' TERM
for ((i = 0; i < burners; i++)); do
    python3 -c 'while True: pass' &
    pids+=($!)
done
echo "== stress: ${burners} CPU-bound processes (pids ${pids[*]}) while: $*"
start=$SECONDS
# in the background, so that a signal's trap runs at once; CMD and its children inherit
# SIGINT ignored (POSIX, no job control): a ptos process that stops on SIGINT sets its handler
"$@" &
command_pid=$!
wait "$command_pid"
status=$?
command_pid=
echo "== stress: '$*' exited ${status} after $((SECONDS - start)) s"
exit "${status}"
