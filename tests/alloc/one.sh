#!/bin/sh
# one.sh WORK STAGE HASH CMD... - one allocation-failure run (tests/alloc/run.sh):
# a fresh copy of WORK/snap_STAGE, the stage run with the first allocation
# from stack HASH failing, the result checked; one line into
# WORK/res/STAGE.HASH ("ok refused", "ok recovered" or "FAIL: why").
work=$1 s=$2 h=$3
shift 3
t="$work/try.$s.$h"
rm -rf "$t" && cp -r "$work/snap_$s" "$t" || exit 1
# each file's checksum with the folder's own path written as @DIR@ (the
# report names its folder), so that runs in different folders compare
listing() {
    (cd "$1" && find . -type f | LC_ALL=C sort | while IFS= read -r f; do
        printf '%s  %s\n' "$(sed "s|$1|@DIR@|g" "$f" | md5sum | cut -d' ' -f1)" "$f"
    done)
}
# the command names the folder as @DIR@
cmd=$(echo "$*" | sed "s|@DIR@|$t|g")
# shellcheck disable=SC2086
EMA_FAIL_STACK=$h $cmd >"$t.out" 2>"$t.err"
rc=$?
why= res=
case $rc in
0)
    listing "$t" | cmp -s "$work/ref_$s.list" - ||
        why="exit 0 but the outputs differ from the unfailed run"
    res="ok recovered" ;;
1)
    # a failure after the stage committed its outputs (printing its table
    # from them) leaves them whole, byte-identical to the unfailed run's
    grep -q '^ema: ' "$t.err" || why="exit 1 without an 'ema: ' message"
    res="ok refused"
    if ! listing "$t" | cmp -s "$work/snap_$s.list" -; then
        if listing "$t" | cmp -s "$work/ref_$s.list" -; then
            res="ok refused after commit"
        else
            why="${why:+$why; }the folder changed (a partial or new output)"
        fi
    fi ;;
86) why="sanitizer report" ;;
*) why="exit $rc" ;;
esac
if [ -n "$why" ]; then
    { echo "FAIL: $s, first allocation from stack $h failing: $why"
      sed 's/^/      /' "$t.err" | head -40; } >"$work/res/$s.$h"
else
    echo "$res $(grep -m1 '^ema: ' "$t.err")" >"$work/res/$s.$h"
fi
rm -rf "$t" "$t.out" "$t.err"
