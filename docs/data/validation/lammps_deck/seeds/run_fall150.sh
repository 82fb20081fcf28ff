#!/bin/bash
# Issue 24: the multipass comparison with reinsert = "fall" in both engines (the cause test), 150 tau instead of 40. the two tiny scenes of tests/data/lammps_deck, 40 tau, jamix (one
# thread) against the exported deck on mpirun -np 2, from the same fill. Binary: runs/bin/jamix-9dcd785.
cd /work/main
J=runs/bin/jamix-9dcd785
O=runs/lammps_validation
for seed in 5 6 7 8; do
  for sc in multipass; do
    S=tests/data/lammps_deck/$sc.toml
    T=$O/${sc}_fall150_s$seed
    [ -f $T/compare.json ] && continue
    mkdir -p $T
    nice -n 5 $J run $S --out $T/jamix --fill-cache runs/fills --set integration.duration=150 --set seed=$seed --set 'silo.reinsert="fall"' --quiet --overwrite > $T/jamix.log 2>&1 || { echo "$T jamix failed"; continue; }
    nice -n 5 $J export-lammps $S $T/deck --fill-cache runs/fills --set integration.duration=150 --set seed=$seed --set 'silo.reinsert="fall"' > $T/export.log 2>&1 || { echo "$T export failed"; continue; }
    start=$(date +%s)
    (cd $T/deck && nice -n 5 mpirun --allow-run-as-root -np 2 lmp -in in.silo -log log.lammps -screen none) > $T/lmp.log 2>&1 || { echo "$T lmp failed"; continue; }
    echo "lammps_wall_s $(( $(date +%s) - start ))" >> $T/lmp.log
    nice -n 5 $J ingest-lammps $T/deck --scene $S --set integration.duration=150 --set seed=$seed --set 'silo.reinsert="fall"' --out $T/lammps > $T/ingest.log 2>&1 || { echo "$T ingest failed"; continue; }
    $J compare-flow $T/jamix $T/lammps > $T/compare.json 2>&1
    echo "$(date +%T) done $T"
  done
done
