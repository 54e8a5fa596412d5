"""Conservation laws of the SLLOD dynamics and the unsheared limit."""

from __future__ import annotations

import numpy as np
import pytest

from shearjam.config import RunConfig
from shearjam.md.engine import initial_state, run_state


def test_total_peculiar_momentum_stays_zero(dim):
    # pair forces cancel (Newton's third law) and -gammadot P_y e_x vanishes with P_y = 0
    cfg = RunConfig(dim=dim, n=128, phi={2: 0.85, 3: 0.66, 4: 0.48}[dim], rate=5e-3,
                    equil_strain=0.0, strain=0.2)
    state = initial_state(cfg)
    run_state(state, stop_after_steps=400)
    speed = np.sqrt((state.u**2).sum(axis=1)).mean()
    assert speed > 0  # the shear set the grains in motion
    np.testing.assert_allclose(state.u.sum(axis=0), 0.0, atol=1e-12 * cfg.n * max(speed, 1e-9))


def test_elastic_gas_conserves_energy():
    # eta = 0 and no shear: kinetic + elastic energy is conserved up to O(dt^2) (velocity Verlet)
    cfg = RunConfig(dim=2, n=64, phi=0.5, rate=0.0, eta=0.0, dt=0.01, sample_every=1,
                    equil_strain=0.0, strain=1.0)
    from shearjam.md.engine import Schedule

    state = initial_state(cfg, schedule=Schedule(1, 1, 0, 4000))
    rng = np.random.default_rng(1)
    state.u[:] = rng.normal(0.0, 0.1, state.u.shape)
    state.u -= state.u.mean(axis=0)

    def energy() -> float:
        from shearjam.md import integrator as itg

        run_state(state, stop_after_steps=1)
        r = int(state.istate[itg.I_RECORD]) - 1
        kin = 0.5 * cfg.mass * (state.u**2).sum()
        return kin + state.records[r, itg.OBS_EPOT] * cfg.n

    e0 = energy()
    run_state(state, stop_after_steps=3000)
    e1 = energy()
    assert e1 == pytest.approx(e0, rel=1e-4)


def test_neighbour_overflow_in_mid_step_is_transparent():
    # a list too small for the next rebuild is grown in the middle of the step; the dynamics
    # must be exactly those of a run that never overflowed
    import copy

    from shearjam.md import integrator as itg

    cfg = RunConfig(dim=2, n=128, phi=0.84, rate=1e-3, equil_strain=0.0, strain=0.2)
    roomy = initial_state(cfg)
    roomy.istate[itg.I_BUILD] = roomy.istate[itg.I_NEAR_BUILD] = -10**9  # rebuild at once
    tight = copy.deepcopy(roomy)
    tight.outer_nbr = np.empty((cfg.n, 1), roomy.outer_nbr.dtype)
    tight.outer_image = np.empty((cfg.n, 1), roomy.outer_image.dtype)
    tight.pair_i, tight.pair_j = np.empty(1, np.uint32), np.empty(1, np.uint32)  # too small
    run_state(roomy, stop_after_steps=300)
    run_state(tight, stop_after_steps=300)
    assert tight.outer_nbr.shape[1] > 1
    np.testing.assert_array_equal(tight.x, roomy.x)
    np.testing.assert_array_equal(tight.u, roomy.u)
