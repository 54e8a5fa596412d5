#!/usr/bin/env bash
# Where the validation campaigns stand: for each campaign the dry-run header (points done /
# to run, remaining cost at the speeds measured in its store) and whether the chain runs.
HERE=/work/main/validation
SJ=${SHEARJAM:-/work/v01/.venv/bin/shearjam}
if [ -f "$HERE/logs/run_all.pid" ] && kill -0 "$(cat "$HERE/logs/run_all.pid")" 2>/dev/null; then
  echo "run_all.sh running: pid $(cat "$HERE/logs/run_all.pid"), sweep pid $(cat "$HERE/logs/current_sweep.pid" 2>/dev/null)"
else
  echo "run_all.sh not running"
fi
for toml in "$HERE"/campaigns/p*.toml; do
  name="v01-$(basename "$toml" .toml)"
  store="$HERE/stores/$name.store"
  (cd /tmp && "$SJ" sweep "$toml" --dry-run --workers 1 --store "$store" | sed -n '1,2p')
  # how far each unfinished point is (its checkpoint; the current package reads 0.1's too)
  [ -d "$store/checkpoints" ] && "${SHEARJAM_NEW:-/work/main/.venv/bin/shearjam}" store info "$store" | sed -n '3,$p'
  nfail=$(ls "$store/failed" 2>/dev/null | wc -l)
  [ "$nfail" -gt 0 ] && echo "  failed points: $nfail (see $store/failed/)"
done
# the campaigns beyond the paper's model (Olsson-Teitel, friction) run on a newer engine and
# store under their own names (stores/<file stem>.store)
SJ_NEW=${SHEARJAM_NEW:-/work/main/.venv/bin/shearjam}
for toml in "$HERE"/campaigns/ot-*.toml "$HERE"/campaigns/friction-*.toml; do
  store="$HERE/stores/$(basename "$toml" .toml).store"
  (cd /tmp && "$SJ_NEW" sweep "$toml" --dry-run --workers 1 --store "$store" | sed -n '1,2p')
done
