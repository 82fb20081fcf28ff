#!/bin/sh
# The long science runs of issues 19 and 20, one task after another (one engine thread each; THREADS=2 gives a run both cores).
#   sh tools/queue.sh TASK [TASK...]     (from the repository root; runs in the foreground)
#   nohup sh tools/queue.sh cb_H160 > runs/queue/A.out 2>&1 &
#   THREADS=2 JAMIX=runs/bin/jamix-aa3f1dd sh tools/queue.sh st_H160_T0   (one run on both cores)
# Each task runs `jamix run` into its own folder under runs/ and resumes it from its
# checkpoint when the folder is already there, so stopping (SIGTERM) and starting again
# loses nothing. The binary is copied to runs/bin/jamix-<commit> on first use, so a
# rebuild in the middle of a run does not change the engine under it.
# Kept in the repository, not in runs/, because runs/ does not always come back. Edit it by writing a new
# file and renaming it over this one: sh reads a running script as it goes.
set -eu
cd "$(dirname "$0")/.."
mkdir -p runs/bin runs/fills runs/queue
commit=$(git rev-parse --short HEAD)
JAMIX=${JAMIX:-runs/bin/jamix-$commit}
THREADS=${THREADS:-1}  # engine threads per run: 2 for a run alone on the machine (the same bits on any count)
[ -x "$JAMIX" ] || cp build/bin/jamix "$JAMIX"

# run_or_resume OUT ARGS...: a fresh run, or --resume of the one already in OUT.
run_or_resume() {
  out=$1; shift
  if [ -f "$out/summary.json" ]; then  # written only when a run ends
    echo "queue: $out has finished; skipped"; return 0
  fi
  if [ -d "$out" ]; then
    "$JAMIX" run "$@" --out "$out" --resume --threads "$THREADS" --fill-cache runs/fills
  else
    "$JAMIX" run "$@" --out "$out" --threads "$THREADS" --fill-cache runs/fills
  fi
}

# extend OUT ARGS...: --resume of the run in OUT with the planned end ARGS give, which may be longer than the
# one it finished at (jamix run goes on from its last state; a shorter end is refused).
extend() {
  out=$1; shift
  "$JAMIX" run "$@" --out "$out" --resume --threads "$THREADS" --fill-cache runs/fills
}

# The standing reading of the paper (issue 19): centred bands, leaver feed, all open.
leaver() { out=$1; shift; run_or_resume "$out" scenes/study_single_pass_centered_leaver.toml --set 'protocol.kind="open"' "$@"; }

task() {
  case "$1" in
    # The column: 160 d under the standing reading (20, 40 and 80 d are in
    # docs/data/reproduction/centered_leaver/).
    cb_H160) leaver runs/sp_centered_leaver/H160_s1 --set silo.fill_height=160 --set integration.drop=100 \
        --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' \
        --set output.snapshot_every=100 ;;  # dumps for `jamix overlaps` before the run's end ([output] may change on --resume)
    # The study at the paper's column (issue 19, section 2): T = 38.4 d, 14 switchings (537.6 d of drop),
    # the same fill and heights as cb_H160, which is its T = 0.
    st_H160_T384) run_or_resume runs/sp_study160/T38.4 scenes/study_single_pass_centered_leaver.toml \
        --set silo.fill_height=160 --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' \
        --set output.snapshot_every=25 ;;  # 25 (100 before 2026-12-22 05:40): the contiguous reading (remeasure-mixing) needs the dumps
    # Its T = 0: cb_H160 (100 d of drop, binary 8d53679) extended to the same 537.6 d of drop.
    st_H160_T0) extend runs/sp_centered_leaver/H160_s1 scenes/study_single_pass_centered_leaver.toml \
        --set 'protocol.kind="open"' --set silo.fill_height=160 --set integration.drop=537.6 \
        --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' --set output.snapshot_every=25 ;;  # 25 (100 before 2026-12-22 05:40): the contiguous reading (remeasure-mixing) needs the dumps
    # The study's random mechanism at 160 d (issue 19, section 2): the calibrated random scene (2.3 d gap) at the
    # study's stiffness (k_n = 2e4, e = 0.96) but the step t_c/39 (dt = 3.1623e-4), not the controlled variants'
    # t_c/20: docs/jamming.md measured t_c/20 unsafe for jamming at 2e4 (jam rate 1.9 x, one seed of two jammed
    # out) and t_c/39 as at 2e5. Coloured and fed as the controlled variants (centred bands, leaver feed; read both
    # ways by remeasure-mixing), the same heights and drop. Its first tau say whether the regime holds at this
    # stiffness under 160 d (jamix regime; stop_when_all_jammed ends a jam-out).
    st_H160_random) run_or_resume runs/sp_study160/random scenes/random.toml --set contact.kn=2e4 --set contact.gamma_n=5 \
        --set integration.dt=3.1623e-4 --set integration.drop=537.6 \
        --set 'silo.band_layout="centered"' --set 'silo.feed_color="leaver"' \
        --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' --set output.snapshot_every=25 ;;
    # One cause at the 160 d column: friction mu = 0.2 (0.5 in cb_H160), 60 d of drop.
    cl_H160_mu02) leaver runs/sp_causes_leaver/H160_mu02 --set silo.fill_height=160 --set integration.drop=60 \
        --set contact.mu=0.2 --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' --set output.snapshot_every=100 ;;
    # One cause at the 160 d column: contiguous bands (the outer ones reach the walls; the first reading)
    # instead of centred bands with uncoloured wall strips, 60 d of drop.
    cl_H160_contig) leaver runs/sp_causes_leaver/H160_contiguous --set silo.fill_height=160 --set integration.drop=60 \
        --set 'silo.band_layout="contiguous"' --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0,120.0]' \
        --set output.snapshot_every=100 ;;
    # A second seed of the 80 d column.
    # Since 2026-12-22: 300 d of drop, the fed regime (after about 1.2 column heights of drop) at 80 d, dumps every
    # 25 tau for the contiguous reading (jamix remeasure-mixing).
    cb_H80s2) leaver runs/sp_centered_leaver/H80_s2 --set silo.fill_height=80 --set integration.drop=300 --set seed=2 \
        --set 'mixing.heights=[4.0,6.0,8.0,14.0,30.0,60.0]' --set output.snapshot_every=25 ;;
    # Issue 20: the multipass study at the calibrated stiffness (k_n = 2e5, dt = 1e-4 = t_c/39, as the scenes are
    # committed; k_n = 2e4 did not hold the random regime at 80 d, docs/mapping.md), ten cycles (800 d of drop),
    # resumed session after session. About 50 core-hours for the random one at 1.46e7 grain-steps/s.
    mp_random_kn2e5) run_or_resume runs/mp_random_kn2e5 scenes/multipass_random.toml ;;
    mp_controlled_kn2e5) run_or_resume runs/mp_controlled_kn2e5 scenes/multipass_controlled.toml ;;
    # One cause at a time under the standing reading, 40 d column, 60 d of drop.
    cl_mu02) leaver runs/sp_causes_leaver/mu02 --set integration.drop=60 --set contact.mu=0.2 ;;
    cl_mu08) leaver runs/sp_causes_leaver/mu08 --set integration.drop=60 --set contact.mu=0.8 ;;
    # k_n = 2e5 with e = 0.96 kept: gamma_n = 50 sqrt(2e5/2e6).
    cl_kn2e5) leaver runs/sp_causes_leaver/kn2e5 --set integration.drop=60 --set contact.kn=2e5 --set contact.gamma_n=15.811 ;;
    # Restitution e = 0.5 instead of 0.96 at k_n = 2e4: e = exp(-gamma_n t_c / 2) (dem/time_step.hpp), so
    # gamma_n = 2 omega ln 2 / pi with omega^2 = (k/m_eff) / (1 + (ln 2 / pi)^2): 83.0 where 5.0 gives 0.96.
    cl_e05) leaver runs/sp_causes_leaver/e05 --set integration.drop=60 --set contact.gamma_n=83.0 ;;
    # A third seed of the 40 d column, the baseline of the causes and of the column's convergence.
    cb_H40s3) leaver runs/sp_centered_leaver/H40_s3 --set integration.drop=60 --set seed=3 ;;
    *) echo "queue: no task '$1'; known: cb_H160 st_H160_T0 st_H160_T384 st_H160_random mp_random_kn2e5 mp_controlled_kn2e5 cl_H160_mu02 cl_H160_contig cb_H80s2 cb_H40s3 cl_mu02 cl_e05 cl_mu08 cl_kn2e5" >&2; return 2 ;;
  esac
}

for t in "$@"; do
  echo "queue: $(date -u +%FT%TZ) start $t ($JAMIX)"
  rc=0; task "$t" || rc=$?
  echo "queue: $(date -u +%FT%TZ) end $t rc=$rc"
  if [ "$rc" -eq 4 ]; then echo "queue: stopped by a signal; the rest not started"; exit 4; fi
done
