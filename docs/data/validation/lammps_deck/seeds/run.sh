#!/bin/bash
# Issue 24's several-seed check (docs/validation.md, section 4): the two tiny scenes of tests/data/lammps_deck,
# jamix (one thread) against the exported deck on mpirun -np 2, from the same fill, seeds 5-8.
#   run.sh                 both scenes, the scenes' own feed (multipass: reinsert = "surface"), 40 tau
#   run.sh fall [TAU]      the multipass scene with reinsert = "fall" in both engines, 40 tau or TAU
#   run.sh controlled3 [TAU]  controlled3.toml beside this file: three orifices, single pass, T scaled
#                          (0.24 H, as the paper's 38.4 d at 160 d), 150 tau unless TAU
#   run.sh rest [TAU]      the multipass scene, reinsert = "surface", the deck putting each leaver back at rest
#                          by jamix's rule (export-lammps --surface-reinsert rest, its default since 6083085)
#   run.sh controlled3_pile  controlled3 again with the deck's mean drop over the grains on the pile only
#                          (a pour in flight out of its count too); folders controlled3_pile_s<seed>. The
#                          jamix side is controlled3_s<seed>'s when it is there (the engine did not change)
#   run.sh controlled3_rest  controlled3 with the deck's single-pass replacements made at rest by jamix's rule
#                          (reinsert.py; export-lammps's default since the build that wrote it), jamix side reused
#   run.sh controlled3_lowest  controlled3_lowest.toml beside this file: centred bands with uncoloured strips and
#                          the lowest-column feed, which only the at-rest deck can run (150 tau)
# NP=... sets the LAMMPS ranks (default 2).
# Folders: runs/lammps_validation/<scene>[_fall[TAU]]_s<seed>; a folder with its compare.json is skipped.
# Binary: runs/bin/jamix-9dcd785, the build that made the committed files of the first two modes
# (JAMIX=... for another); rest: runs/bin/jamix-6083085 (the first build with the rule).
cd "$(git -C "$(dirname "$0")" rev-parse --show-toplevel)"
J=${JAMIX:-runs/bin/jamix-9dcd785}
O=runs/lammps_validation
MODE=${1:-surface}
TAU=${2:-40}
case $MODE in
  surface) SCENES="single_pass_controlled multipass"; SET=(); SUFFIX="" ;;
  fall) SCENES="multipass"; SET=(--set 'silo.reinsert="fall"'); SUFFIX="_fall$([ "$TAU" = 40 ] || echo "$TAU")" ;;
  rest) SCENES="multipass"; SET=(); SUFFIX="_rest$([ "$TAU" = 40 ] || echo "$TAU")"; J=${JAMIX:-runs/bin/jamix-6083085} ;;
  controlled3) SCENES="controlled3"; SET=(); TAU=${2:-150}; SUFFIX="$([ "$TAU" = 150 ] || echo "_$TAU")"; J=${JAMIX:-runs/bin/jamix-6083085} ;;
  controlled3_pile) SCENES="controlled3"; SET=(); TAU=150; SUFFIX="_pile"; REUSE=1; J=${JAMIX:?controlled3_pile: give JAMIX=runs/bin/jamix-<the build with the pile-only mean>} ;;
  controlled3_rest) SCENES="controlled3"; SET=(); TAU=150; SUFFIX="_rest"; REUSE=1; J=${JAMIX:?controlled3_rest: give JAMIX=runs/bin/jamix-<a build with single-pass reinsert.py>} ;;
  controlled3_lowest) SCENES="controlled3_lowest"; SET=(); TAU=150; SUFFIX=""; J=${JAMIX:?controlled3_lowest: give JAMIX=runs/bin/jamix-<a build with single-pass reinsert.py>} ;;
  *) echo "run.sh: mode '$MODE': must be surface, fall, rest, controlled3, controlled3_pile, controlled3_rest or controlled3_lowest"; exit 2 ;;
esac
for seed in 5 6 7 8; do
  for sc in $SCENES; do
    S=tests/data/lammps_deck/$sc.toml
    [ "$sc" = controlled3 ] || [ "$sc" = controlled3_lowest ] && S=docs/data/validation/lammps_deck/seeds/$sc.toml
    T=$O/${sc}${SUFFIX}_s$seed
    [ -f $T/compare.json ] && continue
    mkdir -p $T
    KEYS=(--set integration.duration=$TAU --set seed=$seed "${SET[@]}")
    if [ -n "$REUSE" ] && [ -f $O/${sc}_s$seed/jamix/summary.json ]; then
      cp -r $O/${sc}_s$seed/jamix $T/jamix && cp $O/${sc}_s$seed/jamix.log $T/jamix.log
    else
      nice -n 5 $J run $S --out $T/jamix --fill-cache runs/fills "${KEYS[@]}" --quiet --overwrite > $T/jamix.log 2>&1 || { echo "$T jamix failed"; continue; }
    fi
    nice -n 5 $J export-lammps $S $T/deck --fill-cache runs/fills "${KEYS[@]}" > $T/export.log 2>&1 || { echo "$T export failed"; continue; }
    start=$(date +%s)
    (cd $T/deck && nice -n 5 mpirun --allow-run-as-root -np ${NP:-2} lmp -in in.silo -log log.lammps -screen none) > $T/lmp.log 2>&1 || { echo "$T lmp failed"; continue; }
    echo "lammps_wall_s $(( $(date +%s) - start ))" >> $T/lmp.log
    nice -n 5 $J ingest-lammps $T/deck --scene $S "${KEYS[@]}" --out $T/lammps > $T/ingest.log 2>&1 || { echo "$T ingest failed"; continue; }
    $J compare-flow $T/jamix $T/lammps > $T/compare.json 2>&1
    echo "$(date +%T) done $T"
  done
done
