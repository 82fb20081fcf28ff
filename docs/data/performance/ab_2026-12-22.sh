#!/bin/bash
# A/B of two bench_silo builds on cached states, the study runs paused (SIGSTOP) meanwhile.
# usage: ab.sh A B REPEATS OUT
A=$1; B=$2; R=$3; OUT=$4
cd /work/main/runs/prof
PIDS=$(pgrep -f "runs/bin/jamix-" | tr '\n' ' ')
trap 'kill -CONT $PIDS 2>/dev/null' EXIT
[ -n "$PIDS" ] && kill -STOP $PIDS
sleep 1
: > "$OUT"
for r in $(seq 1 "$R"); do
  for b in "$A" "$B"; do
    echo "== $b repeat $r sci160" >> "$OUT"
    ../bin/bench_silo-$b --scene sci160.toml --fill-cache ../fills --state-cache state_sci160.jck --steps 1000 --repeats 1 --threads 1,2 --no-lammps --patch on 2>&1 | grep -E "jamix,|memory after|checksum" >> "$OUT"
    echo "== $b repeat $r bench160" >> "$OUT"
    ../bin/bench_silo-$b --scene ../../scenes/bench_paper_column.toml --fill-cache ../fills --state-cache ../bench/state_160.jck --steps 1000 --repeats 1 --threads 1,2 --no-lammps --patch on 2>&1 | grep -E "jamix,|memory after|checksum" >> "$OUT"
    echo "== $b repeat $r std" >> "$OUT"
    ../bin/bench_silo-$b --fill-cache ../fills --state-cache ../bench/state_std.jck --steps 5000 --repeats 1 --threads 1,2 --no-lammps --patch on 2>&1 | grep -E "jamix,|memory after|checksum" >> "$OUT"
  done
done
