#!/usr/bin/env bash
# Validation campaign, issue 11 part 1: run every campaign of validation/campaigns/ in
# priority order (or the campaigns named as arguments, in their order), one after the other,
# each with $WORKERS workers (default one), on a frozen engine: $SHEARJAM, default /work/v07
# (a detached worktree of 51bfe41 with its own non-editable venv; README, "The frozen engines"). The points up to 2026-12-15 ran on v0.1 (/work/v01); each
# row records its version.
#
# Resumable, also on a new machine without the stores: each campaign is swept with
# `--done results/<name>.csv`, so a point of the committed table is never run again; a store
# of shearjam 0.1 (format 1) is migrated first; the sweep skips the store's finished points,
# retries failed ones and resumes interrupted ones from their checkpoints. A campaign whose
# store another sweep holds is skipped (the other chain runs it).
#
#   start / continue (background, survives the shell):
#     setsid nohup /work/main/validation/run_all.sh > /work/main/validation/logs/run_all.log 2>&1 &
#   a second chain on the other core (its own lock, logs/$CHAIN.lock): chain_core2.sh
#   status:   /work/main/validation/status.sh
#   stop:     /work/main/validation/stop.sh      (SIGTERM: the running point checkpoints)
#
# Only one instance per $CHAIN runs at a time (flock on logs/$CHAIN.lock); a second exits.
set -u
# The body is one compound command, read whole before it runs: bash reads a script as it
# goes, so an edit of this file while a chain runs would otherwise break the running chain.
{
HERE=/work/main/validation
SJ=${SHEARJAM:-/work/v07/.venv/bin/shearjam}
CHAIN=${CHAIN:-run_all}
WORKERS=${WORKERS:-1}   # points side by side (one core each)
ORDER=(
  p01-2d-lin-N1000-fast
  p02-2d-lin-N1000-mid
  p03-2d-lin-N1000-1e-6
  p16-2d-lin-N4000-phiJ-window  # added later; ahead of p04: 1 core-hour, the paper's N at phi_J
  p18-2d-lin-N1000-bagnold-branch  # added later; ahead of p04: 0.8 core-hours, Fig. 2's branch
  p19-2d-lin-N4000-off-phiJ  # added later; ahead of p04: 0.8 core-hours, N = 4000 off phi_J
  p12-2d-hertz-N1000-slow  # moved ahead of p04: 1.7 core-hours, Hertz at 2e-6 (a third rate of the paper's window)
  p25-2d-lin-N4000-phiJ-5e-7  # added later; ahead of p04's jammed points: the paper's N at phi_J, 5e-7
  p04-2d-lin-N1000-5e-7
  p17-2d-lin-N1000-seeds-bagnold  # added later (chain_core2 runs it first; its store lock keeps one)
  p05-2d-lin-N1000-seeds-fast
  p06-2d-lin-N4000-finite-size-fast
  p07-2d-hertz-N1000-fast
  p08-3d-lin-N2000-fast
  p09-4d-lin-N2000-fast
  p10-2d-lin-N1000-seeds-1e-6
  p11-2d-lin-N4000-finite-size-1e-6
  p13-4d-lin-N2000-slow
  p14-3d-lin-N2000-slow
  p24-3d-lin-N2000-2e-6  # split off p14 (before either ran)
  p15-3d-lin-N2000-1e-6
  p20-2d-hertz-N1000-1e-6  # split off p12
  p21-4d-lin-N2000-5e-6  # split off p13
  p26-3d4d-lin-N2000-bagnold-far  # added later (chain_core2 runs it first)
  p27-3d4d-lin-N2000-bagnold-near  # added later (chain_core2 runs it first)
  p22-2d-lin-N4000-collapse-grid  # added later (chain_core2 runs it first)
  p23-2d-lin-N4000-collapse-grid-near  # added later (chain_core2 runs it first)
)
[ $# -gt 0 ] && ORDER=("$@")
mkdir -p "$HERE/logs" "$HERE/stores" "$HERE/results"
cd "$HERE" || exit 1

exec 9>"$HERE/logs/$CHAIN.lock"
if ! flock -n 9; then
  echo "$(date -Is) run_all.sh: another instance holds $HERE/logs/$CHAIN.lock; exiting"
  exit 2
fi
echo $$ > "$HERE/logs/$CHAIN.pid"

# one core per point: numba and BLAS single-threaded
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
export PYTHONUNBUFFERED=1

child=""
stopping=0
on_term() {
  stopping=1
  echo "$(date -Is) run_all.sh: stop requested; passing SIGTERM to sweep pid ${child:-none}"
  [ -n "$child" ] && kill -TERM "$child" 2>/dev/null
}
trap on_term TERM INT HUP

echo "$(date -Is) run_all.sh $CHAIN (pid $$) starts; engine: $($SJ --version 2>&1)"
for stem in "${ORDER[@]}"; do
  toml="$HERE/campaigns/$stem.toml"
  name="v01-$stem"              # = the campaign's name
  store="$HERE/stores/$name.store"
  log="$HERE/logs/$name.log"
  table="$HERE/results/$name.csv"
  [ "$stopping" = 1 ] && break
  if [ -f "$store/lock" ] && ! flock -n "$store/lock" true; then
    echo "$(date -Is) skip $name: its store is in use by another sweep"
    continue
  fi
  if [ -f "$store/store.json" ] && grep -q '"format": 1' "$store/store.json"; then
    echo "$(date -Is) migrate $store (shearjam 0.1) to the current format"
    "$SJ" store migrate "$store" >> "$log" 2>&1 || { echo "  migration failed; see $log"; break; }
  fi
  done_arg=()
  [ -f "$table" ] && done_arg=(--done "$table")
  echo "$(date -Is) start $name (store $store, log $log)"
  echo "=== $(date -Is) run_all.sh: sweep $toml --workers $WORKERS --store $store ${done_arg[*]}" >> "$log"
  "$SJ" sweep "$toml" --workers "$WORKERS" --store "$store" "${done_arg[@]}" >> "$log" 2>&1 &
  child=$!
  echo "$child" > "$HERE/logs/$CHAIN.sweep.pid"
  # wait returns early when a trapped signal arrives: keep waiting for the sweep to finish
  # writing its checkpoint
  rc=0
  while :; do
    wait "$child"; rc=$?
    kill -0 "$child" 2>/dev/null || break
  done
  child=""
  rm -f "$HERE/logs/$CHAIN.sweep.pid"
  echo "$(date -Is) end $name: exit status $rc"
  "$HERE/export.sh" "$name" >> "$HERE/logs/export.log" 2>&1 || true
  case $rc in
    0) ;;                                            # every point done
    1) echo "  some points failed (see $store/failed/); going on, a rerun retries them" ;;
    *) echo "  stopping the chain (interrupted, bad input or store in use)"; break ;;
  esac
done
rm -f "$HERE/logs/$CHAIN.pid"
echo "$(date -Is) run_all.sh $CHAIN (pid $$) ends"
exit
}
