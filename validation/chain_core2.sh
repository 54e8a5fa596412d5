#!/usr/bin/env bash
# Second-core chain (README "Using both cores"): run_all.sh under its own lock (CHAIN=core2),
# on the campaigns that are left, in an order that differs from run_all's so that the two
# chains work on different campaigns; a campaign whose store the other chain holds is
# skipped. Each sweep goes on from the committed table (--done) and is exported when it ends.
# What ran in this chain before (p05, p06, p09, p11, p13, p17, p22, p23, and the Olsson-Teitel
# jammed side) is done.
#   setsid nohup /work/main/validation/chain_core2.sh >> /work/main/validation/logs/chain_core2.log 2>&1 < /dev/null &
export CHAIN=core2
# 3D at 5e-6 (p14, a third rate of the paper's 3D window) went ahead of the seeds (p10), and
# since 2026-12-23 3D at 2e-6 (p24, phi_J first) does too: the 3D rate exponents at phi_J
# (T and omega still 2.6 and 3.8 errors off the theory over three rates) need its Phi = 0
# point more than the seeds' error check needs its last six.
exec /work/main/validation/run_all.sh p21-4d-lin-N2000-5e-6 p14-3d-lin-N2000-slow \
    p26-3d4d-lin-N2000-bagnold-far p27-3d4d-lin-N2000-bagnold-near \
    p24-3d-lin-N2000-2e-6 p10-2d-lin-N1000-seeds-1e-6 p15-3d-lin-N2000-1e-6 p20-2d-hertz-N1000-1e-6
