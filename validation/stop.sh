#!/usr/bin/env bash
# Stop the validation chains cleanly: SIGTERM to each running run_all.sh (run_all, core2:
# logs/<chain>.pid), which passes it to its sweep; the running point writes a checkpoint
# (within ~30 s) and a rerun of the chain resumes it.
HERE=/work/main/validation
running=0
for pidfile in "$HERE"/logs/*.pid; do
  case $pidfile in *.sweep.pid) continue ;; esac
  [ -f "$pidfile" ] || continue
  pid=$(cat "$pidfile")
  if kill -0 "$pid" 2>/dev/null; then
    echo "sending SIGTERM to $(basename "$pidfile" .pid) (run_all.sh pid $pid)"
    kill -TERM "$pid"
    running=1
  fi
done
[ "$running" = 1 ] || echo "no chain is running"
