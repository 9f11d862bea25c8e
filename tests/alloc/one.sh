#!/bin/sh
# one.sh WORK STAGE HASH CMD... - one allocation-failure run (tests/alloc/run.sh):
# a fresh copy of WORK/snap_STAGE, the stage run with the first allocation
# from stack HASH failing, the result checked; one line into
# WORK/res/STAGE.HASH ("ok refused", "ok recovered" or "FAIL: why").
work=$1 s=$2 h=$3
shift 3
t="$work/try.$s.$h"
rm -rf "$t" && cp -r "$work/snap_$s" "$t" || exit 1
listing() { (cd "$1" && find . -type f | LC_ALL=C sort | xargs -r md5sum); }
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
    grep -q '^ema: ' "$t.err" || why="exit 1 without an 'ema: ' message"
    listing "$t" | cmp -s "$work/snap_$s.list" - ||
        why="${why:+$why; }the folder changed (a partial or new output)"
    res="ok refused" ;;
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
