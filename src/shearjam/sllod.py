"""The exact SLLOD sub-steps of one particle (MODEL.md), shared by the integrator's passes.

    kick  (time h, fixed force F):  u_y += h F_y/m,
                                    u_x += h F_x/m - gammadot (u_y h + F_y h^2 / 2m)
    drift (time dt):                y += dt u_y,
                                    x += dt (u_x + gammadot (y - L/2)) + gammadot dt^2 u_y / 2

Both are exact for fixed forces. Arrays: x, u, f, x_ref [N, D].
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def kick_into(src, dst, f, i, h, rate, inv_m, d):
    """dst[i] = src[i] kicked for a time h by f[i] (src may be dst); returns u_x u_y after."""
    fy = f[i, 1] * inv_m
    uy = src[i, 1]
    ux = src[i, 0] + h * f[i, 0] * inv_m - rate * (uy * h + 0.5 * fy * h * h)
    uy += h * fy
    dst[i, 0] = ux
    dst[i, 1] = uy
    for a in range(2, d):
        dst[i, a] = src[i, a] + h * f[i, a] * inv_m
    return ux * uy


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def drift(x, u, x_ref, i, dt, rate, half_box, sheared, d):
    """Drift particle i for a time dt at peculiar velocity u[i]; return |s_i|^2 for the list
    criterion, s_i = x_i - x_ref_i - gammadot t (y_ref_i - L/2) e_x: its displacement since
    the list build (positions x_ref) less the streaming at its height then. ``sheared`` =
    gammadot t, t the time since that build at the end of this drift."""
    x[i, 0] += dt * (u[i, 0] + rate * (x[i, 1] - half_box)) + 0.5 * rate * dt * dt * u[i, 1]
    s0 = x[i, 0] - x_ref[i, 0] - sheared * (x_ref[i, 1] - half_box)
    d2 = s0 * s0
    for a in range(1, d):
        x[i, a] += dt * u[i, a]
        sa = x[i, a] - x_ref[i, a]
        d2 += sa * sa
    return d2
