#!/bin/sh
# The whole suite (`make test`) with two CPU-bound processes running beside it, N times.
#
#   scripts/test-under-load.sh [N]        # default N = 1; logs in log/test-under-load/
#
# Prints one line per run (passed/failed, duration, load average) and "P/N passed"; exits 0
# only if every run passed. The busy loops are bench/cpu_hogs.py's children, killed by pid when
# a run ends (also on Ctrl-C). What else runs on the machine is printed first: the suite must
# pass whatever it is.
set -u
cd "$(dirname "$0")/.."
N=${1:-1}
case "$N" in ''|*[!0-9]*) echo "usage: $0 [N]  (N: number of runs)" >&2; exit 2 ;; esac
LOGS=log/test-under-load
mkdir -p "$LOGS"
trap 'exit 130' INT
trap 'exit 143' TERM
echo "test-under-load: $N run(s) of 'make test' beside 2 CPU hogs, $(nproc) CPUs"
echo "busiest other processes now:"
ps -eo pcpu,etime,args --sort=-pcpu | head -6 | cut -c1-110
passes=0
i=1
while [ "$i" -le "$N" ]; do
    start=$(date +%s)
    if python3 bench/cpu_hogs.py 2 make test > "$LOGS/run$i.log" 2>&1; then
        result=passed; passes=$((passes + 1))
    else
        result=FAILED
    fi
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    echo "run $i/$N: $result in $(( $(date +%s) - start )) s (load $load), log $LOGS/run$i.log:" \
         "$(grep -E '^(=+ )?[0-9]+ (passed|failed)' "$LOGS/run$i.log" | tail -1)"
    i=$((i + 1))
done
echo "test-under-load: $passes/$N passed"
[ "$passes" -eq "$N" ]
