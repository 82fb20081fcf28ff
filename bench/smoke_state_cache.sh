#!/bin/sh
# CTest's smoke run of bench_silo (benchmarks themselves never run in CI):
# the tiny scene warmed up and timed twice, the second time from the
# --state-cache checkpoint the first one wrote. The second run must say it
# used the cache and print the same state checksum: the cached state steps
# exactly like the one warmed up in memory.
#   smoke_state_cache.sh BENCH_SILO SCENE WORK_DIR
set -eu
bench=$1 scene=$2 dir=$3
rm -rf "$dir"
mkdir -p "$dir"
run() {
  "$bench" --scene "$scene" --no-lammps --steps 500 --repeats 1 --warmup 1 --threads 1,2 \
    --fill-cache "$dir/fills" --out "$dir/out" --state-cache "$dir/state.jck" > "$dir/run$1.txt" 2>&1 ||
    { cat "$dir/run$1.txt"; echo "bench_silo run $1 failed"; exit 1; }
}
run 1
run 2
grep -q "flowing state from" "$dir/run2.txt" || { cat "$dir/run2.txt"; echo "run 2 did not reuse the cached state"; exit 1; }
first=$(grep "state checksum" "$dir/run1.txt" || true)
second=$(grep "state checksum" "$dir/run2.txt" || true)
[ -n "$first" ] || { cat "$dir/run1.txt"; echo "run 1 printed no state checksum"; exit 1; }
[ "$first" = "$second" ] || { echo "checksums differ: '$first' against '$second'"; exit 1; }
grep -q "jamix, 2 threads" "$dir/run2.txt" || { echo "no 2-thread figure"; exit 1; }
echo "ok: $first (both runs)"
