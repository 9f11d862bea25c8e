#!/bin/sh
# deps.sh - install the Debian packages the build and tests need, when missing.
# Needs root (or sudo) only when something is missing.
set -e
PKGS="gcc make pkg-config libfftw3-dev liblapacke-dev liblapack-dev libblas-dev \
libsndfile1-dev libinih-dev libjansson-dev libgsl-dev gnuplot-nox"
missing=""
for p in $PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
echo "deps: installing$missing" >&2
if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO=sudo; else
    echo "deps: missing packages:$missing; run as root: apt-get install$missing" >&2; exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
