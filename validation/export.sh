#!/usr/bin/env bash
# Copy each store's summary table (one row per finished point: config, version, means and
# errors) to validation/results/<name>.csv, small enough to commit. Reads points/ directly
# (the source of truth; no lock needed, so it can run while a sweep writes the store).
#   validation/export.sh            # every store
#   validation/export.sh NAME ...   # only these (campaign names, e.g. v01-p01-2d-lin-N1000-fast)
exec "${SHEARJAM_PYTHON:-/work/v01/.venv/bin/python}" "$(dirname "$0")/export.py" "$@"
