#!/usr/bin/env bash
# Copy each store's summary table (one row per finished point: config, version, means and
# errors) to validation/results/<name>.csv, small enough to commit, keeping the rows of the
# committed table for points the store does not hold. Reads points/ directly (the source of
# truth; no lock needed, so it can run while a sweep writes the store).
# Then recompute the tables' errors from the stored time series with the current package
# (reestimate.py, $MAIN_PYTHON): the engines that ran the campaign estimated them with the
# plateau rule alone, which is low for short windows (docs/model.md, section 8.3).
#   validation/export.sh            # every store
#   validation/export.sh NAME ...   # only these (campaign names, e.g. v01-p01-2d-lin-N1000-fast)
here="$(dirname "$0")"
python="${MAIN_PYTHON:-/work/main/.venv/bin/python}"
# the tables as they were: reestimate.py keeps a row's errors_by where its numbers are unchanged
previous="$(mktemp -d)"
trap 'rm -rf "$previous"' EXIT
cp "$here"/results/*.csv "$previous"/ 2>/dev/null
"$python" "$here/export.py" "$@" || exit $?
"$python" "$here/reestimate.py" --previous "$previous" "$@"
