#!/bin/sh
# run.sh BUILD - run every test program, keep each one's log, add up the
# closing "N passed, N failed" lines.  A program that crashes or prints no
# closing line counts as one failure.  Last line: "N passed, N failed".
build=${1:-build}
logs="$build/test-logs"
mkdir -p "$logs"
total_pass=0
total_fail=0
for t in "$build"/tests/test_*; do
    case "$t" in *.o|*.d) continue ;; esac
    [ -x "$t" ] || continue
    name=$(basename "$t")
    start=$(date +%s)
    timeout 1200 "$t" >"$logs/$name.log" 2>&1
    rc=$?
    secs=$(( $(date +%s) - start ))
    last=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$logs/$name.log" | tail -n 1)
    if [ -n "$last" ]; then
        p=$(echo "$last" | sed 's/ passed.*//')
        f=$(echo "$last" | sed 's/.*passed, //; s/ failed.*//')
    else
        p=0; f=0
    fi
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; echo "CRASH: $name exited $rc without a failed check"; fi
    grep -E '^(FAIL|      expected|#)' "$logs/$name.log" | grep -v '^# .*seed' | head -40
    echo "$name: $p passed, $f failed (${secs}s, log $logs/$name.log)"
    total_pass=$((total_pass + p))
    total_fail=$((total_fail + f))
done
echo "$total_pass passed, $total_fail failed"
[ "$total_fail" -eq 0 ]
