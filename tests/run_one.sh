#!/bin/sh
# run_one.sh LOGDIR TEST - run one test program; its output, exit status and
# time go to LOGDIR/NAME.log, .rc and .secs.  EMA_TEST_TIMEOUT (seconds,
# default 1500) bounds it; the sanitizer builds, several times slower, raise it.
logs=$1 t=$2
name=$(basename "$t")
start=$(date +%s)
timeout "${EMA_TEST_TIMEOUT:-1500}" "$t" >"$logs/$name.log" 2>&1
echo $? >"$logs/$name.rc"
echo $(( $(date +%s) - start )) >"$logs/$name.secs"
