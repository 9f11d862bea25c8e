#!/bin/sh
# run.sh BUILD EMA SESSION - print every benchmark's figures.
build=$1 ema=$2 session=$3
echo "# machine: $(nproc) cores, $(uname -m); one process per stage, single-threaded"
echo "## stages of ema on $session (child processes: wall time, peak RSS)"
"$build/bench/bench_stages" "$ema" "$session" "${BENCH_RUNS:-3}"
for b in "$build"/bench/bench_*; do
    case "$b" in *.o|*.d|*/bench_stages) continue ;; esac
    [ -x "$b" ] || continue
    echo "## $(basename "$b")"
    "$b" "$session"
done
