#!/bin/sh
# run.sh BUILD EMA SESSION - print every benchmark's figures.
build=$1 ema=$2 session=$3
cores=$(nproc)
echo "# machine: $cores cores, $(uname -m); load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# (wall times on a shared machine include the neighbours: compare CPU times and counts)"
echo "## stages of ema on $session (child processes: wall time, peak RSS; default threads)"
"$build/bench/bench_stages" "$ema" "$session" "${BENCH_RUNS:-3}"
echo "## the same on one thread (EMA_THREADS=1)"
EMA_THREADS=1 "$build/bench/bench_stages" "$ema" "$session" "${BENCH_RUNS:-3}"
for b in "$build"/bench/bench_*; do
    case "$b" in *.o|*.d|*/bench_stages) continue ;; esac
    [ -x "$b" ] || continue
    echo "## $(basename "$b")"
    "$b" "$session"
done

# A batch of 8 copies of the session: sessions per minute with -j 1 (each
# session may use every core for its fits) and -j 2 (sessions side by side,
# cores / 2 threads each: ema batch sets EMA_THREADS for its children).
echo "## batch of 8 sessions"
tmp=$(mktemp -d /tmp/ema_bench_batch.XXXXXX) || exit 1
mkdir -p "$tmp/root"
for i in 1 2 3 4 5 6 7 8; do
    cp -r "$session" "$tmp/root/s$i"
done
for j in 1 2; do
    per=$((cores / j)); [ "$per" -ge 1 ] || per=1
    rm -f "$tmp/time"
    t0=$(date +%s.%N)
    # CPU time through GNU time when it is installed (not a dependency)
    if [ -x /usr/bin/time ]; then
        /usr/bin/time -f "%U %S" -o "$tmp/time" "$ema" batch "$tmp/root" -o "$tmp/out$j" -j $j \
            >/dev/null 2>&1
    else
        "$ema" batch "$tmp/root" -o "$tmp/out$j" -j $j >/dev/null 2>&1
    fi
    st=$?
    t1=$(date +%s.%N)
    awk -v a="$t0" -v b="$t1" -v j=$j -v per=$per -v st=$st -v cpu="$(cat "$tmp/time" 2>/dev/null)" 'BEGIN {
        n = split(cpu, c, " "); w = b - a;
        cs = n == 2 ? sprintf("%.1f s cpu", c[1] + c[2]) : "cpu not measured";
        printf "batch -j %d: 8 sessions in %.1f s wall, %s, %.1f sessions/minute (%d session%s at once x %d thread%s each)%s\n",
               j, w, cs, 8 * 60 / w, j, (j > 1 ? "s" : ""), per, (per > 1 ? "s" : ""), (st ? " FAILED" : "") }'
done
rm -rf "$tmp"
