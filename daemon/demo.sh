#!/usr/bin/env bash
# make demo: the simulated bench (calbench-sim) and calbenchd on free loopback ports, the
# paper's sequence through the calbench CLI, then both stopped by their process ids.
set -euo pipefail
build=${1:-build}
bin=$build/bin
work=$build/demo
rm -rf "$work"
mkdir -p "$work"

sim_pid=""
daemon_pid=""
stop_all() {
  for pid in $daemon_pid $sim_pid; do kill "$pid" 2>/dev/null || true; done
  for pid in $daemon_pid $sim_pid; do wait "$pid" 2>/dev/null || true; done
}
trap stop_all EXIT

# Waits for a ready file (bounded: 20 s), failing early when its writer died.
wait_ready() {
  local file=$1 pid=$2 log=$3
  for _ in $(seq 200); do
    [ -s "$file" ] && return 0
    kill -0 "$pid" 2>/dev/null || { echo "demo: the process writing $file died:" >&2; cat "$log" >&2; exit 1; }
    sleep 0.1
  done
  echo "demo: $file did not appear; see $log" >&2
  exit 1
}

"$bin/calbench-sim" --config config/sim-bench.json --time-scale 0.01 --ready-file "$work/sim-ready.json" \
  2>"$work/sim.log" &
sim_pid=$!
wait_ready "$work/sim-ready.json" "$sim_pid" "$work/sim.log"

"$bin/calbenchd" --config "$work/sim-ready.json" --data-dir "$work/data" --listen 127.0.0.1:0 \
  --ready-file "$work/daemon-ready.json" 2>"$work/daemon.log" &
daemon_pid=$!
wait_ready "$work/daemon-ready.json" "$daemon_pid" "$work/daemon.log"

url=$(sed -n 's/.*"url": *"\([^"]*\)".*/\1/p' "$work/daemon-ready.json")
echo "calbench-sim pid $sim_pid, calbenchd pid $daemon_pid at $url"
status=0
"$bin/calbench" run sequences/paper-3axis.json --server "$url" --token-file "$work/data/token" || status=$?
run_dir=$(ls -d "$work"/data/runs/* | tail -n 1)
echo
echo "report:      $run_dir/report.html"
echo "calibration: $run_dir/calibration.json"
echo "journal:     $run_dir/journal.jsonl"
exit $status
