#!/usr/bin/env bash
# Second-core chain (see README "Using both cores"), engine v0.1: the N = 4000 finite-size
# tier (p06), the seed tier (p05: the errors against the scatter of independent packings),
# then the 4D fast tier (p09), then the N = 4000 tier at 1e-6 (p11), then the seeds of the
# Bagnold plateau test at Phi = -0.01 (p17), then N = 4000 on the N = 1000 grid at 1e-5 .. 1e-4
# (p22, p23: does the free collapse depend on N?), then 4D at 1e-5 (p13), then the seeds at 1e-6
# near phi_J (p10); each
# sweep resumable,
# each exported when it ends.
# (The OT jammed side, ot-overdamped-2d-above on /work/v02, ran first in this chain: done.)
set -u
cd /work/main || exit 1
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 PYTHONUNBUFFERED=1
# a sweep already running on one of these stores (an earlier form of this chain) goes first
while pgrep -f "shearjam sweep validation/campaigns/(p0[659]|p1[0137]|p2[23])" > /dev/null; do sleep 30; done
for stem in p06-2d-lin-N4000-finite-size-fast p05-2d-lin-N1000-seeds-fast p09-4d-lin-N2000-fast \
    p11-2d-lin-N4000-finite-size-1e-6 p17-2d-lin-N1000-seeds-bagnold p22-2d-lin-N4000-collapse-grid \
    p23-2d-lin-N4000-collapse-grid-near p13-4d-lin-N2000-slow p10-2d-lin-N1000-seeds-1e-6; do
  /work/v01/.venv/bin/shearjam sweep validation/campaigns/$stem.toml \
      --workers 1 --store validation/stores/v01-$stem.store
  validation/export.sh v01-$stem
done
