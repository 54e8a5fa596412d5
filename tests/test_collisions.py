"""Two-body head-on collisions against their analytic solutions (docs/model.md, "Contact force")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import collide, two_body_state


def crossing_times(t: np.ndarray, r: np.ndarray, contact: float = 1.0) -> tuple[float, float]:
    """Start and end of the overlap r < contact, by linear interpolation between steps."""
    inside = np.flatnonzero(r < contact)
    a, b = inside[0], inside[-1]
    t_in = t[a - 1] + (t[a] - t[a - 1]) * (r[a - 1] - contact) / (r[a - 1] - r[a])
    t_out = t[b] + (t[b + 1] - t[b]) * (contact - r[b]) / (r[b + 1] - r[b])
    return t_in, t_out


def test_linear_contact_time_and_restitution(dim):
    # m = k = eta = 1, reduced mass 1/2: delta'' + 2 delta' + 2 delta = 0 -> t_c = pi, e = e^-pi
    # the dashpot force jumps at first contact, so the error is O(dt): dt = 2.5e-4 for 1e-3
    state = two_body_state(dim, speed=0.1, dt=2.5e-4)
    t, r, rel = collide(state, 13_600)
    t_in, t_out = crossing_times(t, r)
    assert t_out - t_in == pytest.approx(math.pi, rel=1e-3)
    e = rel[-1] / 0.1  # rel = u_1 - u_0 went from -0.1 to +e 0.1
    assert e == pytest.approx(math.exp(-math.pi), rel=1e-3)


def test_clamped_restitution(dim):
    # with the normal force clamped at zero the pair separates at t = pi/2: e = exp(-pi/2)
    state = two_body_state(dim, speed=0.1, dt=2.5e-4, clamp=True)
    _, _, rel = collide(state, 8000)
    assert rel[-1] / 0.1 == pytest.approx(math.exp(-math.pi / 2), rel=1e-3)


@pytest.mark.parametrize("delta", [1.5, 2.5])
def test_undamped_power_law_contact_time(delta):
    # mu delta'' = -k delta^Delta: delta_max = ((Delta+1) mu v^2 / 2k)^(1/(Delta+1)) and
    # t_c = 2 delta_max / v * sqrt(pi) Gamma(1 + 1/(Delta+1)) / Gamma(1/2 + 1/(Delta+1))
    v, mu, k = 0.2, 0.5, 1.0
    p = 1.0 / (delta + 1.0)
    dmax = ((delta + 1.0) * mu * v * v / (2 * k)) ** p
    t_c = 2 * dmax / v * math.sqrt(math.pi) * math.gamma(1 + p) / math.gamma(0.5 + p)
    state = two_body_state(2, speed=v, dt=2e-3, delta=delta, eta=0.0)
    t, r, rel = collide(state, int(1.3 * t_c / 2e-3) + 100)
    t_in, t_out = crossing_times(t, r)
    assert t_out - t_in == pytest.approx(t_c, rel=1e-3)
    assert rel[-1] / v == pytest.approx(1.0, abs=1e-6)  # elastic: energy conserved
