"""The model's declarations as plain Python: what ``config`` checks, ``md`` implements and the
command line offers, written once (docs/model.md).

Nothing here imports numpy, numba or another module of shearjam but ``errors``: ``config``
sits above this module and ``md`` above ``config`` (the import contracts of pyproject.toml),
so both read the same declarations.

- ``DYNAMICS``: the equations of motion;
- ``LAWS``: each contact law's name, its own parameters (``Param``: name, kind of unit,
  allowed range, default, the value that reproduces the physics from before it existed, and
  its help text), where it applies (dimensions, dynamics, options it refuses, the normal
  exponent it is defined for), whether it rotates the particles, and the stiffness of its
  normal and tangential modes (the time-step bounds of ``config``);
- ``BACKEND_NAMES``: the backends ``md.backend`` registers, in the order ``"auto"`` tries
  them, and ``BACKEND_CHOICES``, what ``EngineSettings.backend`` accepts;
- ``PHI_J``: the jamming points of the paper's mixture per dimension (the campaigns' grids
  in Phi = phi - phi_J, the analysis' default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The equations of motion (docs/model.md, "Dynamics"): SLLOD without a bath (the paper's),
#: SLLOD with a background drag -zeta u_i, and the massless limit u_i = F_i / zeta.
DYNAMICS = ("inertial", "drag", "overdamped")


@dataclass(frozen=True)
class Param:
    """One parameter of a model component: a ``RunConfig`` field.

    unit: kind of unit (``units.unit``); lo, hi (None: unbounded) and lo_open, hi_open the
    allowed range of a number, or choices, the allowed values of a named option (a string);
    default: the ``RunConfig`` default; neutral: the value that reproduces the physics from
    before the parameter existed (a law that is not chosen must leave its parameters
    there); help: one line for the command line and the docs.
    """

    name: str
    unit: str
    default: float | str
    help: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    neutral: float | str | None = None
    choices: tuple[str, ...] = ()

    @property
    def range_text(self) -> str:
        """The allowed range as ``check_real`` writes it, e.g. ``[0.0, inf)``, or the
        choices, e.g. ``'spring' or 'spring_dashpot'``."""
        if self.choices:
            return " or ".join(repr(c) for c in self.choices)
        left = "(" if self.lo_open or self.lo is None else "["
        right = ")" if self.hi_open or self.hi is None else "]"
        lo = "-inf" if self.lo is None else repr(self.lo)
        hi = "inf" if self.hi is None else repr(self.hi)
        return f"{left}{lo}, {hi}{right}"


@dataclass(frozen=True)
class Law:
    """A contact law as the configuration sees it.

    params: its own parameters (beyond the normal law's k, eta, delta, clamp, which every
    law has); dims, dynamics: where it is implemented; refuses: boolean options it has no
    use for (each must stay false); help: one line; note: why it refuses them; rotations:
    whether its contacts carry a tangential history and exert torques (the particles then
    rotate: ``md.friction``); delta: the normal exponent Delta it is defined for (None: any).
    (Its kernels and the width of its history are ``md.contact``'s.)
    """

    name: str
    help: str
    params: tuple[Param, ...] = ()
    dims: tuple[int, ...] = (2, 3, 4)
    dynamics: tuple[str, ...] = DYNAMICS
    refuses: tuple[str, ...] = ()
    note: str = ""
    rotations: bool = False
    delta: float | None = None

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)


def normal_stiffness(k: float, delta: float) -> float:
    """d F_el / d delta of the normal law k delta^Delta at unit overlap, k Delta, never taken
    below k [force / length] (the time-step bounds; ``md.contact.power_law.stiffness``)."""
    return k * max(delta, 1.0)


def moment_of_inertia_factor(dim: int) -> float:
    """I / (m d^2) of a uniform disk (D = 2: m r^2 / 2) or solid sphere (D = 3: 2 m r^2 / 5),
    r = d / 2: 1/8 and 1/10."""
    return {2: 1.0 / 8.0, 3: 1.0 / 10.0}[dim]


def tangential_mass(mass: float, dim: int) -> float:
    """Effective mass m_t = m / (2 (1 + m r^2 / I)) with which a contact point slides (m/6
    for disks, m/7 for spheres: rolling makes the tangential mode stiffer than the normal
    one)."""
    return mass / (2.0 * (1.0 + 0.25 / moment_of_inertia_factor(dim)))


def half_period(stiffness: float, mass: float) -> float:
    """pi sqrt(mass / stiffness): half the period of an undamped spring-mass mode."""
    return math.pi * math.sqrt(mass / stiffness)


#: the frictionless spring-dashpot of the paper
POWER_LAW = Law("power_law", "frictionless spring-dashpot k delta^Delta - eta g_n (the "
                "paper's, default)")
#: what carries the Coulomb force when a contact slides (the spring is reset to it)
SLIDE_RULES = ("spring", "spring_dashpot")
#: the tangential parameters of the frictional laws (one set: each is one RunConfig field)
TANGENTIAL_PARAMS = (
    Param("mu", "1", 0.5, "Coulomb friction coefficient, |F_t| <= mu |F_n|", lo=0.0,
          neutral=0.5),
    Param("kt", "stiffness", 0.5, "tangential spring constant (hertz_mindlin: at unit "
          "overlap, kt delta^(1/2))", lo=0.0, lo_open=True, neutral=0.5),
    Param("eta_t", "damping", 0.5, "tangential dashpot coefficient", lo=0.0, neutral=0.5),
    Param("slide_rule", "1", "spring", "what carries the Coulomb force of a sliding contact: "
          "the spring alone (spring: xi = -F_t/kt, shearjam 0.2) or the spring with the "
          "dashpot (spring_dashpot: -kt xi - eta_t v_t = F_t, as LAMMPS and Luding)",
          choices=SLIDE_RULES, neutral="spring"),
)
_FRICTION_NOTE = ("with the rotations of the particles; its own tangential dashpot eta_t "
                  "takes the place of tangential_damping")
#: the same normal law with a Cundall-Strack tangential spring-dashpot and a Coulomb limit
FRICTIONAL = Law(
    "frictional",
    "Cundall-Strack tangential spring-dashpot with Coulomb limit and rotations (D = 2, 3)",
    params=TANGENTIAL_PARAMS, dims=(2, 3), dynamics=("inertial",),
    refuses=("tangential_damping",), note=_FRICTION_NOTE, rotations=True)
#: Hertz's normal law with Mindlin's tangential spring, stiffness kt delta^(1/2) (LAMMPS's
#: hertz + mindlin granular models)
HERTZ_MINDLIN = Law(
    "hertz_mindlin",
    "Hertz normal k delta^(3/2) with a Mindlin tangential spring of stiffness kt delta^(1/2), "
    "Coulomb limit and rotations (D = 2, 3; delta = 1.5)",
    params=TANGENTIAL_PARAMS, dims=(2, 3), dynamics=("inertial",),
    refuses=("tangential_damping",), note=_FRICTION_NOTE, rotations=True, delta=1.5)

#: the contact laws by name, the default first
LAWS: dict[str, Law] = {law.name: law for law in (POWER_LAW, FRICTIONAL, HERTZ_MINDLIN)}
CONTACT_LAWS = tuple(LAWS)
DEFAULT_LAW = POWER_LAW.name
#: every law's own parameters by name (each a RunConfig field)
LAW_PARAMS: dict[str, Param] = {p.name: p for law in LAWS.values() for p in law.params}


def has_rotations(contact_law: str) -> bool:
    """Whether a run with ``contact_law`` has rotations and contact history (``Law``)."""
    return LAWS[contact_law].rotations


def inactive_params(contact_law: str) -> tuple[str, ...]:
    """The law parameters a configuration with ``contact_law`` has no use for: those of the
    other laws (they stay at their neutral values, and are not shown)."""
    own = LAWS[contact_law].param_names if contact_law in LAWS else ()
    return tuple(name for name in LAW_PARAMS if name not in own)


#: the backends of ``md.backend``
BACKEND_NAMES = ("cpu", "cuda")
#: the order in which ``"auto"`` tries them: the first that runs here for real (never
#: numba's CUDA simulator) and supports the configuration
AUTO_ORDER = ("cuda", "cpu")
#: what ``EngineSettings.backend`` accepts
BACKEND_CHOICES = ("auto", *BACKEND_NAMES)
#: the default of ``EngineSettings.backend``
DEFAULT_BACKEND = "cpu"

#: jamming points of the paper's mixture (the 1:1:1:1 mixture of 0.7 .. 1.0) per dimension
PHI_J: dict[int, float] = {2: 0.84285, 3: 0.64455, 4: 0.4615}
