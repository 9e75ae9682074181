#!/usr/bin/env bash
# The README's two numbers as a new user sees them: a fresh clone of this
# repository (at REV, default HEAD) and a fresh venv, an empty compile cache;
# times the main job's first run and second run, then the test command.
#
#   bash tools/fresh_clone_times.sh [REV] [WORKDIR]
#
# WORKDIR (default /tmp/chainode-fresh) is removed and recreated.  Needs the
# package index (pip installs the project and its test extras).  One CPU job
# at a time on a shared host: the times move with its load.
set -euo pipefail
REV=${1:-HEAD}
D=${2:-/tmp/chainode-fresh}
SRC=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$D"
git clone -q "$SRC" "$D/repo"
cd "$D/repo"
git checkout -q "$REV"
python -m venv "$D/venv"
"$D/venv/bin/pip" install -q -e ".[test]" > "$D/pip.log" 2>&1
unset NUMBA_CACHE_DIR PYTHONPATH
T="/usr/bin/time -f"
$T "first run of the main job: %e s wall, %U s user" \
    "$D/venv/bin/python" -m chainode.study energy_balance > "$D/main1.log" 2> "$D/main1.err" || true
tail -1 "$D/main1.err"
$T "second run of the main job: %e s wall, %U s user" \
    "$D/venv/bin/python" -m chainode.study energy_balance > /dev/null 2> "$D/main2.err" || true
tail -1 "$D/main2.err"
S=$(date +%s.%N)
"$D/venv/bin/python" -m pytest -q > "$D/tests.log" 2>&1 || true
E=$(date +%s.%N)
tail -1 "$D/tests.log"
echo "the test command: $(echo "$E - $S" | bc) s wall"
