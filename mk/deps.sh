#!/bin/sh
# deps.sh - install the Debian packages the build and tests need, when missing.
# Needs root (or sudo) only when something is missing.
set -e
PKGS="gcc make pkg-config libfftw3-dev liblapacke-dev liblapack-dev libblas-dev libopenblas0-pthread \
libsndfile1-dev libinih-dev libjansson-dev libgsl-dev gnuplot-nox"
missing=""
for p in $PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
# With --tests: the report test renders report.html in headless Chromium.
# Elsewhere it is optional (where the package cannot be had, that test
# prints "skipped" for its browser part); under CI=true it is required, and
# the report test fails without it.  With --long (make check-long) also
# Slurm, munge and GNU parallel, for the batch tests beyond one machine
# (tests/test_cluster.c; they print "skipped" without them).
OPTIONAL=""
[ "${1:-}" = "--tests" ] && OPTIONAL="chromium"
[ "${1:-}" = "--long" ] && OPTIONAL="chromium slurm-wlm munge parallel"
optional=""
for p in $OPTIONAL; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || optional="$optional $p"
done
[ -z "$missing" ] && [ -z "$optional" ] && exit 0
echo "deps: installing$missing$optional" >&2
if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO=sudo; else
    [ -z "$missing" ] && exit 0
    echo "deps: missing packages:$missing; run as root: apt-get install$missing" >&2; exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
[ -z "$missing" ] || $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
# shellcheck disable=SC2086
if [ -n "$optional" ] && ! $SUDO apt-get install -y -qq --no-install-recommends $optional >/dev/null 2>&1; then
    if [ "${CI:-}" = true ]; then
        echo "deps:$optional could not be installed; CI needs it for the report test" >&2; exit 1
    fi
    echo "deps: optional$optional not installed; the tests that need them will skip" >&2
fi
