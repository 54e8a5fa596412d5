#!/usr/bin/env bash
# Issue 34 part 1: isotropic jamming points (shearjam jam) of the mixtures the validation
# needs, on a frozen engine ($SHEARJAM, default /work/v08 = git 6aeb9b7, a detached worktree
# with its own non-editable venv), one core, one study after the other.
#
# Resumable, also on a new machine: each finished packing's record (packings/<id>.json, about
# 1 kB) is copied to results/<name>/ (committed) and copied back into the store before the
# study runs, so a packing of the repository is never computed again. The jammed
# configurations (<id>.npz) stay in the stores (stores/, ignored by git).
#   start:  setsid nohup validation/jam/run_jam.sh > validation/logs/jam.log 2>&1 < /dev/null &
#   stop:   kill -TERM $(cat validation/logs/jam.pid)   (finished packings are kept)
set -u
{
HERE=/work/main/validation/jam
SJ=${SHEARJAM:-/work/v08/.venv/bin/shearjam}
mkdir -p "$HERE/stores" "$HERE/results" /work/main/validation/logs
exec 9>/work/main/validation/logs/jam.lock
flock -n 9 || { echo "run_jam.sh: another instance runs"; exit 2; }
echo $$ > /work/main/validation/logs/jam.pid
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONUNBUFFERED=1
child=""
trap '[ -n "$child" ] && kill -TERM "$child"; exit 130' TERM INT

# name | arguments of shearjam jam (besides --store, --workers)
STUDIES=(
  "2d-bi14|--dim 2 --diameters 1,1.4 --fractions 0.5,0.5 --sizes 64,128,256,512 --packings 50"
  "2d-bi14|--dim 2 --diameters 1,1.4 --fractions 0.5,0.5 --sizes 1024,2048,4096 --packings 20"
  "2d-paper|--dim 2 --sizes 64,128,256,512 --packings 50"
  "2d-paper|--dim 2 --sizes 1024,2048,4096 --packings 20"
  "3d-mono|--dim 3 --diameters 1 --fractions 1 --sizes 128,256,512 --packings 40"
  "3d-mono|--dim 3 --diameters 1 --fractions 1 --sizes 1024,2048 --packings 20"
  "3d-paper|--dim 3 --sizes 128,256,512 --packings 40"
  "3d-paper|--dim 3 --sizes 1024,2048 --packings 20"
  "4d-paper|--dim 4 --sizes 128,256,512 --packings 30"
  "4d-paper|--dim 4 --sizes 1024,2048 --packings 16"
  "2d-paper|--dim 2 --sizes 8192,16384 --packings 8"
  "2d-bi14|--dim 2 --diameters 1,1.4 --fractions 0.5,0.5 --sizes 8192,16384 --packings 8"
)
for entry in "${STUDIES[@]}"; do
  name=${entry%%|*}; args=${entry#*|}
  store="$HERE/stores/jam-$name.store"; kept="$HERE/results/jam-$name"
  if [ -d "$kept" ]; then  # the committed packings, into the store (which may not exist yet)
    mkdir -p "$store/packings"
    [ -f "$store/store.json" ] || printf '{"kind": "jam", "format": 1}\n' > "$store/store.json"
    cp -n "$kept"/*.json "$store/packings/" 2>/dev/null
  fi
  echo "$(date -Is) jam-$name: $args"
  # shellcheck disable=SC2086
  "$SJ" jam $args --workers 1 --store "$store" --no-figures > "$HERE/stores/jam-$name.last.txt" 2>&1 &
  child=$!; wait "$child"; rc=$?; child=""
  echo "$(date -Is) jam-$name: exit status $rc"
  mkdir -p "$kept"
  cp -n "$store"/packings/*.json "$kept/" 2>/dev/null
  cp "$store/packings.csv" "$HERE/results/jam-$name.csv" 2>/dev/null
  [ $rc -ge 2 ] && break
done
rm -f /work/main/validation/logs/jam.pid
exit
}
