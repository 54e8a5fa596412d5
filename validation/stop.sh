#!/usr/bin/env bash
# Stop the validation chain cleanly: SIGTERM to run_all.sh, which passes it to the running
# sweep; the running point writes a checkpoint (within ~30 s) and a rerun of run_all.sh
# resumes it.
HERE=/work/main/validation
if [ -f "$HERE/logs/run_all.pid" ] && kill -0 "$(cat "$HERE/logs/run_all.pid")" 2>/dev/null; then
  pid=$(cat "$HERE/logs/run_all.pid")
  echo "sending SIGTERM to run_all.sh pid $pid"
  kill -TERM "$pid"
else
  echo "run_all.sh is not running"
fi
