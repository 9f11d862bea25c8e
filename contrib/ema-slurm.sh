#!/bin/bash
# ema-slurm.sh - run `ema run` on every session under ROOT as a Slurm job
# array (one task per session), then collect summary.csv/summary.html.
#
#   contrib/ema-slurm.sh submit ROOT OUT [sbatch options...]
#
# "submit" lists the sessions into OUT/sessions.txt, submits the array (at
# most 64 tasks at once) and a collector job that runs after every task has
# ended, whatever its outcome.  Tasks and the collector call this script
# again with "task" and "collect"; the collector is `ema batch
# --summary-only`, which runs nothing and lists every session's status.
set -euo pipefail
EMA=${EMA:-ema}
mode=${1:?usage: ema-slurm.sh submit ROOT OUT [sbatch options]}
root=${2:?ROOT missing}
out=${3:?OUT missing}
shift 3
case "$mode" in
submit)
    mkdir -p "$out"
    (cd "$root" && find . -name session.ini -printf '%h\n' | sed 's|^\./||; s|^\.$|.|' | sort) \
        >"$out/sessions.txt"
    n=$(wc -l <"$out/sessions.txt")
    [ "$n" -gt 0 ] || { echo "ema-slurm: no session.ini under $root" >&2; exit 1; }
    self=$(readlink -f "$0")
    array=$(sbatch --parsable --job-name=ema --array="0-$((n - 1))%64" \
        --cpus-per-task=1 --mem=1G --time=00:15:00 --output="$out/slurm-%A_%a.log" "$@" \
        --wrap="'$self' task '$root' '$out'")
    sbatch --parsable --job-name=ema-summary --dependency="afterany:$array" \
        --cpus-per-task=1 --mem=512M --time=00:15:00 --output="$out/slurm-summary.log" "$@" \
        --wrap="'$self' collect '$root' '$out'"
    echo "ema-slurm: $n sessions in array job $array; summary in $out/summary.csv when done"
    ;;
task)
    i=${SLURM_ARRAY_TASK_ID:?not inside a Slurm array task}
    rel=$(sed -n "$((i + 1))p" "$out/sessions.txt")
    [ -n "$rel" ] || { echo "ema-slurm: no session number $i" >&2; exit 1; }
    mkdir -p "$out/$rel"
    exec "$EMA" run "$root/$rel" -o "$out/$rel" >"$out/$rel/ema.log" 2>&1
    ;;
collect)
    # every task has ended: write the summary of what they left, run nothing
    "$EMA" batch "$root" -o "$out" --summary-only
    ;;
*)
    echo "usage: ema-slurm.sh submit|task|collect ROOT OUT" >&2
    exit 2
    ;;
esac
