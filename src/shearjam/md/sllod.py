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
multiply-adds (``target.fma``): a kick is four of them, and rounds the same wherever it
is used. Every function here is a single-source formula (``md.target``): the CPU integrator
and the CUDA kernels run the same code.
"""

from __future__ import annotations

import math

from shearjam.md.target import fma, formula

# the equations of motion, a compile-time constant of the CPU kernels (``kernels.compiled``)
# and a per-system value on the GPU
DYN_INERTIAL = 0
DYN_DRAG = 1
DYN_OVERDAMPED = 2


@formula
def kick_factors(h, rate, inv_m):
    """(h/m, -gammadot h, -gammadot h^2 / 2m) for ``kick``: units time/mass, 1, time^2/mass."""
    return h * inv_m, -rate * h, -0.5 * rate * h * h * inv_m


@formula
def kick(ux, uy, fx, fy, factors):
    """(u_x, u_y) after a kick of time h by the force (f_x, f_y); the other components
    are fma(h/m, f_a, u_a), h/m = ``factors[0]``."""
    h_m, rate_h, shear_f = factors
    return fma(shear_f, fy, fma(rate_h, uy, fma(h_m, fx, ux))), fma(h_m, fy, uy)


@formula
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


@formula
def kick_drag(ux, uy, fx, fy, factors):
    """(u_x, u_y) after a kick of time h with the drag: the exact solution of
    m du/dt = F - m gammadot u_y e_x - zeta u for fixed F,

        u_y <- a u_y + b F_y,    u_x <- a u_x + b F_x + e1 u_y + e2 F_y

    (u_y on the right its value before the kick; ``factors`` = ``drag_factors``). The other
    components are ``kick_drag_axis``."""
    b, e1, e2, a = factors
    return fma(e2, fy, fma(e1, uy, fma(b, fx, a * ux))), fma(b, fy, a * uy)


@formula
def kick_drag_axis(ua, fa, factors):
    """A neutral component (a >= 2) after a kick with the drag: a u_a + b F_a."""
    return fma(factors[0], fa, factors[3] * ua)


@formula
def drift_factors(dt, rate, box):
    """(dt, gammadot dt, gammadot dt^2 / 2, L/2) for ``drift_x``."""
    return dt, rate * dt, 0.5 * rate * dt * dt, 0.5 * box


@formula
def drift_x(x0, y, ux, uy, factors):
    """The streamwise coordinate after a drift of time dt from (x0, y) at peculiar velocity
    (u_x, u_y); the other coordinates are fma(dt, u_a, x_a)."""
    dt, rate_dt, shear_dt, half_box = factors
    return fma(shear_dt, uy, fma(rate_dt, y - half_box, fma(dt, ux, x0)))


@formula
def displacement_x(x0, x_ref0, y_ref, sheared, half_box):
    """Streamwise part of s_i = x_i - x_ref_i - gammadot t (y_ref_i - L/2) e_x, the
    displacement since the list build (positions x_ref) less the streaming at its height
    then; ``sheared`` = gammadot t, t the time since that build. The other components are
    x_a - x_ref_a."""
    return fma(-sheared, y_ref - half_box, x0 - x_ref0)


@formula
def kick_xy(ux, uy, fx, fy, kick_f, drag_f, dynamics):
    """The x, y kick of the dynamics (``kick``, or ``kick_drag`` with DRAG)."""
    if dynamics == DYN_DRAG:
        return kick_drag(ux, uy, fx, fy, drag_f)
    return kick(ux, uy, fx, fy, kick_f)


@formula
def kick_axis(ua, fa, kick_f, drag_f, dynamics):
    """A neutral component's kick of the dynamics."""
    if dynamics == DYN_DRAG:
        return kick_drag_axis(ua, fa, drag_f)
    return fma(kick_f[0], fa, ua)


@formula
def square(u, i, d):
    """|u_i|^2, in the same order everywhere."""
    q = u[i, 0] * u[i, 0]
    for a in range(1, d):
        q = fma(u[i, a], u[i, a], q)
    return q


@formula
def drift_particle(x, u, i, ux, uy, drift_f, x_ref, sheared, d):
    """The exact drift of particle i for dt at the peculiar velocity (ux, uy, u[i, 2:]), in
    place. Returns |s_i|^2 for the list criterion (``displacement_x``; ``sheared`` = gammadot
    t since the short-list build, at the end of the drift)."""
    y = x[i, 1]
    x0 = drift_x(x[i, 0], y, ux, uy, drift_f)
    y = fma(drift_f[0], uy, y)
    x[i, 0] = x0
    x[i, 1] = y
    s0 = displacement_x(x0, x_ref[i, 0], x_ref[i, 1], sheared, drift_f[3])
    s1 = y - x_ref[i, 1]
    d2 = fma(s1, s1, s0 * s0)
    for a in range(2, d):
        xa = fma(drift_f[0], u[i, a], x[i, a])
        x[i, a] = xa
        sa = xa - x_ref[i, a]
        d2 = fma(sa, sa, d2)
    return d2


@formula
def start_step(x, u, f, upred, i, ux, uy, fx, fy, kicks, kick_f, drag_f, drift_f, x_ref,
               sheared, dynamics, d):
    """The first part of a step for particle i (inertial and drag dynamics), from (ux, uy)
    = its u_x, u_y and (fx, fy) = f_x, f_y: half kick, the predicted velocity upred = u + h
    F/m for the dashpot, exact drift. The other components of u get ``kicks`` half kicks (2
    when the last one of the previous step is done here, as the x and y ones were by the
    caller). Returns |s_i|^2 (``drift_particle``)."""
    ux, uy = kick_xy(ux, uy, fx, fy, kick_f, drag_f, dynamics)
    u[i, 0] = ux
    u[i, 1] = uy
    px, py = kick_xy(ux, uy, fx, fy, kick_f, drag_f, dynamics)
    upred[i, 0] = px
    upred[i, 1] = py
    for a in range(2, d):
        fa = f[i, a]
        ua = u[i, a]
        for _ in range(kicks):
            ua = kick_axis(ua, fa, kick_f, drag_f, dynamics)
        u[i, a] = ua
        upred[i, a] = kick_axis(ua, fa, kick_f, drag_f, dynamics)
    return drift_particle(x, u, i, ux, uy, drift_f, x_ref, sheared, d)


@formula
def overdamped_velocity(u, f, i, zeta, d):
    """OVERDAMPED: u_i <- F_i/zeta in place. Returns u_i(t).(u_i(t) + u_i(t+dt)), this
    particle's part of the trapezoidal work of the bath force along the step (times
    2/(zeta dt))."""
    w = 0.0
    for a in range(d):
        old = u[i, a]
        new = f[i, a] / zeta
        w = fma(old, old + new, w)
        u[i, a] = new
    return w
