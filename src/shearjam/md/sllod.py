"""The exact SLLOD sub-steps of one particle (docs/model.md), shared by the integrator's passes.

    kick  (time h, fixed force F):  u_y += h F_y/m,
                                    u_x += h F_x/m - gammadot (u_y h + F_y h^2 / 2m)
    drift (time dt):                y += dt u_y,
                                    x += dt (u_x + gammadot (y - L/2)) + gammadot dt^2 u_y / 2

Both are exact for fixed forces. With a background drag -zeta u (dynamics "drag") the kick
solves m du/dt = F - m gammadot u_y e_x - zeta u in closed form over h (``kick_drag``,
factors ``drag_factors``); it is the inertial kick as zeta -> 0.

The functions work on the values of one particle (the x and y components in registers: the
passes load and store each array once per particle), with the constant factors computed
once per pass (``kick_factors``, ``drift_factors``), and are written as explicit fused
multiply-adds (``_intrinsics.fma``): a kick is four of them, and rounds the same wherever it
is used.
"""

from __future__ import annotations

import math

from numba import njit

from shearjam.md._intrinsics import fma


@njit(cache=True, inline="always", error_model="numpy")
def kick_factors(h, rate, inv_m):
    """(h/m, -gammadot h, -gammadot h^2 / 2m) for ``kick``: units time/mass, 1, time^2/mass."""
    return h * inv_m, -rate * h, -0.5 * rate * h * h * inv_m


@njit(cache=True, inline="always", error_model="numpy")
def kick(ux, uy, fx, fy, factors):
    """(u_x, u_y) after a kick of time h by the force (f_x, f_y); the other components
    are fma(h/m, f_a, u_a), h/m = ``factors[0]``."""
    h_m, rate_h, shear_f = factors
    return fma(shear_f, fy, fma(rate_h, uy, fma(h_m, fx, ux))), fma(h_m, fy, uy)


@njit(cache=True, inline="always", error_model="numpy")
def drag_factors(h, rate, inv_m, zeta):
    """(b, e1, e2, a) for ``kick_drag``: with c = zeta/m, s = c h and a = exp(-s),
    b = (1 - a)/zeta [time/mass], e1 = -gammadot h a, e2 = -gammadot h f(s)/zeta
    [time/mass], f(s) = (1 - a)/s - a (a power series below s = 0.1, where the difference
    would cancel)."""
    s = zeta * inv_m * h
    a = math.exp(-s)
    if s < 0.1:  # f(s) = sum_{n >= 1} (-1)^(n+1) n s^n / (n+1)!
        f = 0.0
        term = 1.0  # s^n / (n+1)!
        for n in range(1, 12):
            term *= s / (n + 1)
            f += (n if n % 2 == 1 else -n) * term
    else:
        f = -math.expm1(-s) / s - a
    return -math.expm1(-s) / zeta, -rate * h * a, -rate * h * f / zeta, a


@njit(cache=True, inline="always", error_model="numpy")
def kick_drag(ux, uy, fx, fy, factors):
    """(u_x, u_y) after a kick of time h with the drag: the exact solution of
    m du/dt = F - m gammadot u_y e_x - zeta u for fixed F,

        u_y <- a u_y + b F_y,    u_x <- a u_x + b F_x + e1 u_y + e2 F_y

    (u_y on the right its value before the kick; ``factors`` = ``drag_factors``). The other
    components are ``kick_drag_axis``."""
    b, e1, e2, a = factors
    return fma(e2, fy, fma(e1, uy, fma(b, fx, a * ux))), fma(b, fy, a * uy)


@njit(cache=True, inline="always", error_model="numpy")
def kick_drag_axis(ua, fa, factors):
    """A neutral component (a >= 2) after a kick with the drag: a u_a + b F_a."""
    return fma(factors[0], fa, factors[3] * ua)


@njit(cache=True, inline="always", error_model="numpy")
def drift_factors(dt, rate, box):
    """(dt, gammadot dt, gammadot dt^2 / 2, L/2) for ``drift_x``."""
    return dt, rate * dt, 0.5 * rate * dt * dt, 0.5 * box


@njit(cache=True, inline="always", error_model="numpy")
def drift_x(x0, y, ux, uy, factors):
    """The streamwise coordinate after a drift of time dt from (x0, y) at peculiar velocity
    (u_x, u_y); the other coordinates are fma(dt, u_a, x_a)."""
    dt, rate_dt, shear_dt, half_box = factors
    return fma(shear_dt, uy, fma(rate_dt, y - half_box, fma(dt, ux, x0)))


@njit(cache=True, inline="always", error_model="numpy")
def displacement_x(x0, x_ref0, y_ref, sheared, half_box):
    """Streamwise part of s_i = x_i - x_ref_i - gammadot t (y_ref_i - L/2) e_x, the
    displacement since the list build (positions x_ref) less the streaming at its height
    then; ``sheared`` = gammadot t, t the time since that build. The other components are
    x_a - x_ref_a."""
    return fma(-sheared, y_ref - half_box, x0 - x_ref0)
