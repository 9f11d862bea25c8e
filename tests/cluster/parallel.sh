#!/bin/sh
# parallel.sh [--print] EMA ROOT OUT - run the GNU parallel recipe of docs/batch.md,
# taken from the document itself (so the test fails when the document
# does), with its example folders replaced by ROOT and OUT, `-j 8` by
# `-j 2`, and `ema` by EMA.  Exit 77 when GNU parallel is not installed.
# --print only prints the recipe.
set -u
print=""
[ "$1" = --print ] && { print=1; shift; }
ema=$1 root=$2 out=$3
here=$(cd "$(dirname "$0")/../.." && pwd)
# the first fenced block after the "## GNU parallel" heading
recipe=$(awk '/^## GNU parallel/ {s = 1; next} s && /^```/ {if (b) exit; b = 1; next} b' \
    "$here/docs/batch.md" |
    sed -e "s|/data/season-2026|$root|g" -e "s|/results/season-2026|$out|g" -e 's|-j 8|-j 2|')
[ -n "$recipe" ] || { echo "parallel.sh: no recipe in docs/batch.md"; exit 1; }
[ -n "$print" ] && { printf '%s\n' "$recipe"; exit 0; }
command -v parallel >/dev/null 2>&1 || { echo "parallel.sh: GNU parallel not installed"; exit 77; }
bindir=$(mktemp -d)
ln -s "$ema" "$bindir/ema"
printf '%s\n' "$recipe" >"$bindir/recipe.sh"
echo "parallel.sh: running"; cat "$bindir/recipe.sh"
t0=$(date +%s)
# as typed at a prompt, line by line: parallel's own status counts the
# failed sessions; the recipe's is the summary's (3 when one failed)
PATH="$bindir:$PATH" sh "$bindir/recipe.sh" </dev/null
rc=$?
echo "parallel.sh: done in $(($(date +%s) - t0)) s, exit $rc"
rm -rf "$bindir"
exit $rc
