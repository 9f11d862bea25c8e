#!/bin/sh
# run.sh EMA_FAILALLOC SESSION WORK [STAGE...] - allocation-failure injection
# (docs/reliability.md).  EMA_FAILALLOC is ema built with AddressSanitizer
# and tests/alloc/failalloc.c.  Each stage (acquire, identify, fit,
# diagnose, report; all by default) runs once unfailed, which lists the
# distinct call stacks its allocating calls come from, then once per stack
# with the first allocation from that stack failing, on a fresh copy of
# the folder the stage reads (EMA_ALLOC_JOBS at a time, default the
# number of cores; tests/alloc/one.sh).  Each run must
#   - exit 0 or 1: no signal, no sanitizer report (ASan exits 86 here, and
#     LeakSanitizer reports every leak),
#   - when it fails, print an "ema: " line and leave the folder as it found
#     it (no new file, no temporary, nothing rewritten) or, when it failed
#     after committing its outputs (printing its table from them), as the
#     unfailed run left it,
#   - when it succeeds (the failed call had a fallback), leave what the
#     unfailed run left, byte for byte.
# Fit and diagnose run on a small problem (fit: one start, 24 lines, 10
# iterations; diagnose: 8 lines, 2 iterations, one thread, about 1 s a run
# under ASan on an idle core): the allocation stacks are the same (858
# with 24 lines and 10 iterations, 861 so), the runs shorter.
# Prints one line per stage and "N passed, N failed" last.
fa=$1 sess=$2 work=$3
shift 3
stages=${*:-acquire identify fit diagnose report}
jobs=${EMA_ALLOC_JOBS:-$(nproc 2>/dev/null || echo 1)}
export ASAN_OPTIONS="detect_leaks=1:exitcode=86:abort_on_error=0"
rm -rf "$work" && mkdir -p "$work/res" || exit 1

# the command of a stage on the folder @DIR@
stage_cmd() {
    case $1 in
    acquire) echo "$fa acquire $sess -o @DIR@ --quiet" ;;
    identify) echo "$fa identify @DIR@ --quiet" ;;
    fit) echo "$fa fit @DIR@ --starts 1 --max-lines 24 --max-iter 10 --quiet" ;;
    diagnose) echo "$fa diagnose @DIR@ --max-lines 8 --max-iter 2 -j 1 --quiet" ;;
    report) echo "$fa report @DIR@ --quiet" ;;
    esac
}
# each file's checksum with the folder's own path written as @DIR@ (the
# report names its folder), so that runs in different folders compare
listing() {
    (cd "$1" && find . -type f | LC_ALL=C sort | while IFS= read -r f; do
        printf '%s  %s\n' "$(sed "s|$1|@DIR@|g" "$f" | md5sum | cut -d' ' -f1)" "$f"
    done)
}

# snap_S: what stage S reads (the outputs of the stages before it, unfailed);
# ref_S: the same after S ran unfailed; count_S: its calls, then its stacks
mkdir -p "$work/snap_acquire"
prev=
for s in acquire identify fit diagnose report; do
    [ -n "$prev" ] && cp -r "$work/ref_$prev" "$work/snap_$s"
    cp -r "$work/snap_$s" "$work/ref_$s"
    cmd=$(stage_cmd $s | sed "s|@DIR@|$work/ref_$s|g")
    # shellcheck disable=SC2086
    EMA_ALLOC_COUNT="$work/count_$s" $cmd >/dev/null 2>"$work/ref_$s.err" ||
        { echo "alloc: unfailed $s failed:"; cat "$work/ref_$s.err"; exit 1; }
    listing "$work/ref_$s" >"$work/ref_$s.list"
    listing "$work/snap_$s" >"$work/snap_$s.list"
    prev=$s
done

total_pass=0 total_fail=0
for s in $stages; do
    start=$(date +%s)
    calls=$(head -n 1 "$work/count_$s")
    tail -n +2 "$work/count_$s" >"$work/stacks_$s"
    nstack=$(wc -l <"$work/stacks_$s")
    # shellcheck disable=SC2046
    xargs -P "$jobs" -I HASH sh tests/alloc/one.sh "$work" "$s" HASH $(stage_cmd $s) \
        <"$work/stacks_$s"
    fail=$(cat "$work/res/$s".* | grep -c '^FAIL')
    refused=$(cat "$work/res/$s".* | grep -c '^ok refused')
    late=$(cat "$work/res/$s".* | grep -c '^ok refused after commit')
    recovered=$(cat "$work/res/$s".* | grep -c '^ok recovered')
    pass=$((refused + recovered))
    missing=$((nstack - pass - fail))
    [ "$missing" -gt 0 ] && fail=$((fail + missing))
    cat "$work/res/$s".* | grep -A40 '^FAIL' | head -200
    echo "alloc: $s: $calls allocating calls from $nstack stacks; $pass passed ($refused refused with a message, $late of them after committing whole outputs; $recovered recovered with identical outputs), $fail failed, $(( $(date +%s) - start )) s"
    total_pass=$((total_pass + pass)) total_fail=$((total_fail + fail))
done
echo "$total_pass passed, $total_fail failed"
[ "$total_fail" -eq 0 ]
