#!/usr/bin/env bash
# Where the validation campaigns stand: for each campaign the dry-run header (points done /
# to run, remaining cost at the speeds measured in its store) and whether the chain runs.
HERE=/work/main/validation
SJ=${SHEARJAM:-/work/main/.venv/bin/shearjam}
for pidfile in "$HERE"/logs/*.pid; do
  case $pidfile in *.sweep.pid) continue ;; esac
  [ -f "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2>/dev/null || continue
  chain=$(basename "$pidfile" .pid)
  echo "chain $chain running: pid $(cat "$pidfile"), sweep pid $(cat "$HERE/logs/$chain.sweep.pid" 2>/dev/null)"
done
for toml in "$HERE"/campaigns/p*.toml; do
  name="v01-$(basename "$toml" .toml)"
  store="$HERE/stores/$name.store"
  done_arg=()
  [ -f "$HERE/results/$name.csv" ] && done_arg=(--done "$HERE/results/$name.csv")
  (cd /tmp && "$SJ" sweep "$toml" --dry-run --workers 1 --store "$store" "${done_arg[@]}" | sed -n '1,2p')
  # how far each unfinished point is (its checkpoint; the current package reads 0.1's too)
  [ -d "$store/checkpoints" ] && "$SJ" store info "$store" | sed -n '3,$p'
  nfail=$(ls "$store/failed" 2>/dev/null | wc -l)
  [ "$nfail" -gt 0 ] && echo "  failed points: $nfail (see $store/failed/)"
done
# the campaigns beyond the paper's model (Olsson-Teitel, friction) run on a newer engine and
# store under their own names (stores/<file stem>.store)
for toml in "$HERE"/campaigns/ot-*.toml "$HERE"/campaigns/friction-*.toml; do
  store="$HERE/stores/$(basename "$toml" .toml).store"
  done_arg=()
  [ -f "$HERE/results/$(basename "$toml" .toml).csv" ] && done_arg=(--done "$HERE/results/$(basename "$toml" .toml).csv")
  (cd /tmp && "$SJ" sweep "$toml" --dry-run --workers 1 --store "$store" "${done_arg[@]}" | sed -n '1,2p')
done
