#!/usr/bin/env bash
# Fails (exit 1) naming the processes that a test run left behind.
#   scripts/leftovers.sh snapshot FILE   — record the processes running now
#   scripts/leftovers.sh check FILE      — after the run: new processes of the kinds tests start
#                                          (tether, rerun, tmux, Python peers, zenoh, ArduSub
#                                          SITL, MAVProxy) that are still running
# Kernel threads and this script's own ancestry are ignored. New processes are given 2 s to
# finish exiting before they count.
set -euo pipefail

procs() { ps -eo pid=,ppid=,args= | awk '$2 != 2 && $1 != 2 {print}'; }

case "${1:-}" in
snapshot)
  procs | awk '{print $1}' | sort -n >"$2"
  ;;
check)
  pattern='tether|rerun|tmux|python|zenoh|ardusub|mavproxy'
  ancestors=" $$ "
  p=$$
  while [ "$p" -gt 1 ]; do
    p=$(ps -o ppid= -p "$p" | tr -d ' ')
    [ -n "$p" ] || break
    ancestors+="$p "
  done
  leftovers() {
    procs | while read -r pid ppid args; do
      case "$ancestors" in *" $pid "*) continue ;; esac
      grep -qx "$pid" "$1" && continue
      [ "$pid" = "$BASHPID" ] && continue
      echo "$args" | grep -Eiq "$pattern" || continue
      case "$args" in "ps -eo"* | "awk "* | "grep "*) continue ;; esac
      echo "  pid $pid (parent $ppid): $args"
    done
  }
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    [ -z "$(leftovers "$2")" ] && exit 0
    sleep 0.2
  done
  found=$(leftovers "$2")
  if [ -n "$found" ]; then
    echo "leftovers: processes started during the test run are still running:" >&2
    echo "$found" >&2
    exit 1
  fi
  ;;
*)
  echo "usage: $0 snapshot|check FILE" >&2
  exit 2
  ;;
esac
