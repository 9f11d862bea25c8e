#!/bin/sh
# demo.sh EMA SESSION OUT - run the whole pipeline on the shipped sample.
set -e
ema=$1 session=$2 out=$3
"$ema" run "$session" -o "$out"
echo "demo: results for $session are in $out/: report.html (open it in a browser), acquire.json,"
echo "demo: modes.json, fit.json, diagnosis.json, frf.uff, modes.uff (docs/outputs.md)"
