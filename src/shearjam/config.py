"""Validated configuration of one sheared run (the model of ``docs/model.md``).

Units: m = sigma0 = eta = 1 unless changed; lengths in sigma0, time in m/eta, rates in eta/m.
Every value is checked when the object is made, so a bad run fails before any work starts.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

from shearjam import model
from shearjam.errors import ConfigError

DEFAULT_DIAMETERS = (0.7, 0.8, 0.9, 1.0)
DEFAULT_FRACTIONS = (0.25, 0.25, 0.25, 0.25)

#: Largest n accepted (the memory available is checked when a run starts).
MAX_N = 50_000_000
#: Smallest Verlet-list skin [length]; the box must hold 2 (d_max + MIN_SKIN).
MIN_SKIN = 0.01
#: The equations of motion (``model.DYNAMICS``, docs/model.md, "Dynamics").
DYNAMICS = model.DYNAMICS
#: The contact laws (``model.LAWS``; their kernels ``md.contact.LAWS``): the frictionless
#: spring-dashpot of the paper, and the same normal law with a Cundall-Strack tangential
#: spring-dashpot and a Coulomb limit.
CONTACT_LAWS = model.CONTACT_LAWS
#: Defaults of the friction parameters, which a frictionless run must leave as they are.
FRICTION_DEFAULTS = {name: p.default for name, p in model.LAW_PARAMS.items()}


def sphere_volume(dim: int, diameter: float) -> float:
    """Volume of a D-ball of the given diameter: pi^(D/2) / Gamma(D/2 + 1) (d/2)^D."""
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1) * (diameter / 2) ** dim


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_real(name: str, value: Any, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False) -> float:
    """Return value as float, or raise ConfigError naming the parameter and its range."""
    lo_s = "-inf" if lo is None else repr(lo)
    hi_s = "inf" if hi is None else repr(hi)
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    rng = f"{left}{lo_s}, {hi_s}{right}"
    if not _is_number(value):
        raise ConfigError(f"{name} must be a real number in {rng}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, in {rng}; got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ConfigError(f"{name} = {value!r} is outside the allowed range {rng}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ConfigError(f"{name} = {value!r} is outside the allowed range {rng}")
    return v


def _check_int(name: str, value: Any, lo: int | None = None, hi: int | None = None) -> int:
    rng = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ConfigError(f"{name} must be an integer in {rng}, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{name} = {value!r} is outside the allowed range {rng}")
    return int(value)


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}")
    return value


def max_time_step(k: float, mass: float, eta: float, delta: float = 1.0) -> float:
    """Largest dt accepted [time].

    A tenth of the undamped half-period pi sqrt(m / (2 k max(Delta, 1))) of a pair (reduced
    mass m/2; the stiffness at unit overlap for Delta != 1), and at most m / (2 eta), below the
    explicit-integration stability limit m / eta of the pair dashpot.
    """
    t_spring = model.half_period(2 * model.normal_stiffness(k, delta), mass)
    damping = 0.5 * mass / eta if eta > 0 else math.inf
    return min(t_spring / 10.0, damping)


def max_overdamped_time_step(k: float, zeta: float, delta: float, dim: int) -> float:
    """Largest dt accepted for overdamped dynamics [time] (docs/model.md, "Dynamics").

    The step is an explicit Euler step of dr/dt = F(r)/zeta (+ the affine flow); linearised,
    a deviation is multiplied by 1 - dt H/zeta (H the stiffness matrix of the contacts), which
    is stable for dt < 2 zeta / lambda_max(H). By Gershgorin lambda_max <= 2 z k' with z the
    contacts of a particle and k' = k max(Delta, 1) the contact stiffness at unit overlap;
    with a generous z = 4 D (twice the isostatic mean 2 D) the step must stay below
    zeta / (4 D k'), and half of that is accepted: dt <= zeta / (8 D k').
    """
    return zeta / (8.0 * dim * model.normal_stiffness(k, delta))


moment_of_inertia_factor = model.moment_of_inertia_factor


def max_friction_time_step(kt: float, eta_t: float, mass: float, dim: int) -> float:
    """Largest dt the tangential spring-dashpot allows [time] (docs/model.md, "Friction").

    A contact point slides with the effective mass m_t = m / (2 (1 + m r^2 / I)) of the pair
    (m/6 for disks, m/7 for spheres: rolling makes the tangential mode stiffer than the
    normal one); the bound is a tenth of the half period pi sqrt(m_t / kt) and half of the
    dashpot's stability limit m_t / eta_t, as ``max_time_step`` for the normal mode.
    """
    m_t = model.tangential_mass(mass, dim)
    damping = 0.5 * m_t / eta_t if eta_t > 0 else math.inf
    return min(model.half_period(kt, m_t) / 10.0, damping)


@dataclass(frozen=True)
class RunConfig:
    """The physics of one state point: the model, its options and the measurement protocol;
    immutable and validated on creation.

    Parameters (dimensions in units of m, sigma0, m/eta):
        dim: spatial dimension D, 2..4.
        n: number of particles N.
        phi: volume fraction in (0, 1).
        rate: shear rate gammadot [1/time], in [0, 1]; 0 (no shear) only for the low-level
            engine API (``simulate`` needs a steady shear).
        delta: contact exponent Delta > 0 (1 linear, 1.5 Hertz).
        k: spring constant [force / length^Delta].
        eta: dashpot coefficient [mass / time].
        mass: particle mass m.
        diameters, fractions: size mixture; n * fraction must be whole numbers.
        dt: time step [time].
        equil_strain: strain discarded as transient before averaging.
        strain: strain over which averages are taken (after the transient).
        sample_every: steps between measurements.
        seed: seed of the initial configuration.
        clamp: clamp the normal force at zero (no attraction at the end of a contact).
        tangential_damping: dashpot on the full relative velocity instead of its normal part.
        exclude_rattlers: also report the rattler-free coordination number Z_nr.
        dynamics: "inertial" (SLLOD, the paper's model), "drag" (SLLOD with a force
            -zeta u_i on every particle, u_i the peculiar velocity) or "overdamped" (the
            massless limit: u_i = F_i / zeta; needs eta = 0 and mass = 1).
        zeta: drag coefficient of the background bath [mass / time], > 0; used by "drag"
            and "overdamped" only (must stay 1 with "inertial").
        contact_law: "power_law" (frictionless, the paper's), "frictional" (Cundall-Strack
            tangential spring-dashpot with a Coulomb limit, rotations; D = 2, 3, inertial
            dynamics only) or "hertz_mindlin" (Hertz normal law, delta = 1.5, with Mindlin's
            tangential spring of stiffness kt delta^(1/2); otherwise as "frictional").
        mu: Coulomb friction coefficient, |F_t| <= mu |F_n|, >= 0 (frictional laws only).
        kt: tangential spring constant [force / length], > 0 (frictional laws only; for
            "hertz_mindlin" the stiffness at unit overlap).
        eta_t: tangential dashpot coefficient [mass / time], >= 0 (frictional laws only).
        slide_rule: what a sliding contact's spring is reset to carry, the Coulomb force
            alone ("spring", the default, shearjam 0.2's rule) or with the dashpot
            ("spring_dashpot": spring plus dashpot equal the Coulomb force, LAMMPS's and
            Luding's rule); the two differ only with eta_t > 0 (frictional laws only).

    Every field is physics or measurement protocol: all of them, defaults included, make up
    the identity of a state point (``campaign.spec.point_id``). How the engine computes it
    (skins, threads, record limits) is ``EngineSettings``.
    """

    dim: int = 2
    n: int = 1000
    phi: float = 0.80
    rate: float = 1e-4
    delta: float = 1.0
    k: float = 1.0
    eta: float = 1.0
    mass: float = 1.0
    diameters: tuple[float, ...] = DEFAULT_DIAMETERS
    fractions: tuple[float, ...] = DEFAULT_FRACTIONS
    dt: float = 0.05
    equil_strain: float | None = None
    strain: float | None = None
    sample_every: int = 10
    seed: int = 0
    clamp: bool = False
    tangential_damping: bool = False
    exclude_rattlers: bool = False
    dynamics: str = DYNAMICS[0]
    zeta: float = 1.0
    contact_law: str = model.DEFAULT_LAW
    mu: float = FRICTION_DEFAULTS["mu"]
    kt: float = FRICTION_DEFAULTS["kt"]
    eta_t: float = FRICTION_DEFAULTS["eta_t"]
    slide_rule: str = FRICTION_DEFAULTS["slide_rule"]
    _validated: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "dim", _check_int("dim", self.dim, 2, 4))
        set_(self, "n", _check_int("n", self.n, 2, MAX_N))
        set_(self, "phi", check_real("phi", self.phi, 0.0, 1.0, lo_open=True, hi_open=True))
        set_(self, "rate", check_real("rate", self.rate, 0.0, 1.0))
        set_(self, "delta", check_real("delta", self.delta, 0.0, 5.0, lo_open=True))
        set_(self, "k", check_real("k", self.k, 0.0, None, lo_open=True))
        set_(self, "eta", check_real("eta", self.eta, 0.0, None))
        set_(self, "mass", check_real("mass", self.mass, 0.0, None, lo_open=True))
        set_(self, "seed", _check_int("seed", self.seed, 0, 2**63 - 1))
        set_(self, "sample_every", _check_int("sample_every", self.sample_every, 1, 10**6))
        for name in ("clamp", "tangential_damping", "exclude_rattlers"):
            set_(self, name, _check_bool(name, getattr(self, name)))
        self._check_mixture()
        self._check_dynamics()
        self._check_friction()
        if self.dynamics == "overdamped":
            dt_max = max_overdamped_time_step(self.k, self.zeta, self.delta, self.dim)
            dt = check_real("dt", self.dt, 0.0, None, lo_open=True)
            if dt > dt_max:
                raise ConfigError(
                    f"dt = {self.dt!r} is above the stability bound of overdamped dynamics, "
                    f"dt <= zeta / (8 D k max(Delta, 1)) = {dt_max:.6g} for zeta = {self.zeta!r}"
                    f", k = {self.k!r}, Delta = {self.delta!r}, D = {self.dim}; lower dt or "
                    "raise zeta")
            set_(self, "dt", dt)
        else:
            dt_max = max_time_step(self.k, self.mass, self.eta, self.delta)
            if model.has_rotations(self.contact_law):
                # (hertz_mindlin's tangential stiffness kt delta^(1/2) stays below kt)
                dt_max = min(dt_max, max_friction_time_step(self.kt, self.eta_t, self.mass,
                                                            self.dim))
            set_(self, "dt", check_real("dt", self.dt, 0.0, dt_max, lo_open=True))
        eq = default_equil_strain(self) if self.equil_strain is None else self.equil_strain
        meas = default_strain(self) if self.strain is None else self.strain
        set_(self, "equil_strain", check_real("equil_strain", eq, 0.0, 1e6))
        set_(self, "strain", check_real("strain", meas, 0.0, 1e6, lo_open=True))
        if self.box_length < 2.0 * (max(self.diameters) + MIN_SKIN):
            raise ConfigError(
                f"n = {self.n} is too small for phi = {self.phi} in D = {self.dim}: the box side "
                f"L = {self.box_length:.3g} must be at least 2 (d_max + {MIN_SKIN}) = "
                f"{2 * (max(self.diameters) + MIN_SKIN):.3g}; use a larger n"
            )
        # in floating point: a tiny rate gives an infinite step count, not an integer
        steps = (self.equil_strain + self.strain) / (self.rate * self.dt) if self.rate else 0.0
        if steps > 1e13:
            raise ConfigError(
                f"strain {self.equil_strain + self.strain} at rate {self.rate} with dt {self.dt} "
                f"needs {steps:.3g} steps; the allowed maximum is 1e13"
            )
        set_(self, "_validated", True)

    def __repr__(self) -> str:
        """The fields that define the point: the parameters of a contact law it does not
        use (the friction of a frictionless run) are left out."""
        hidden = set(model.inactive_params(self.contact_law))
        shown = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in dataclasses.fields(self)
                          if f.repr and f.name not in hidden)
        return f"RunConfig({shown})"

    def _check_dynamics(self) -> None:
        """The dynamics and its drag coefficient, and the combinations it refuses."""
        if self.dynamics not in DYNAMICS:
            raise ConfigError(f"dynamics must be one of {', '.join(DYNAMICS)}, got "
                              f"{self.dynamics!r}")
        object.__setattr__(self, "zeta", check_real("zeta", self.zeta, 0.0, None,
                                                    lo_open=True))
        if self.dynamics == "inertial" and self.zeta != 1.0:
            raise ConfigError(
                f"zeta = {self.zeta!r} has no effect with dynamics = 'inertial' (no bath); "
                "leave zeta at 1 or choose dynamics = 'drag' or 'overdamped'")
        if self.dynamics == "overdamped":
            bad = [f"{name} = {getattr(self, name)!r}" for name, ok in (
                ("mass", self.mass == 1.0), ("eta", self.eta == 0.0),
                ("clamp", not self.clamp), ("tangential_damping", not self.tangential_damping))
                if not ok]
            if bad:
                raise ConfigError(
                    f"dynamics = 'overdamped' (massless particles, u_i = F_i / zeta) refuses "
                    f"{', '.join(bad)}: it needs mass = 1 (the mass only enters T, as 1), "
                    "eta = 0 (a pair dashpot would make u_i implicit) and no clamp or "
                    "tangential damping (dashpot options)")

    def _check_friction(self) -> None:
        """The contact law, its friction parameters, and the combinations it refuses."""
        set_ = object.__setattr__
        if self.contact_law not in CONTACT_LAWS:
            raise ConfigError(f"contact_law must be one of {', '.join(CONTACT_LAWS)}, got "
                              f"{self.contact_law!r}")
        for p in model.LAW_PARAMS.values():
            value = getattr(self, p.name)
            if p.choices:
                if value not in p.choices:
                    raise ConfigError(f"{p.name} must be {p.range_text}, got {value!r}")
                continue
            set_(self, p.name, check_real(p.name, value, p.lo, p.hi, lo_open=p.lo_open,
                                          hi_open=p.hi_open))
        law = model.LAWS[self.contact_law]
        inactive = [model.LAW_PARAMS[name] for name in model.inactive_params(law.name)]
        changed = [f"{p.name} = {getattr(self, p.name)!r}" for p in inactive
                   if getattr(self, p.name) != p.neutral]
        if changed:
            owners = sorted({other.name for other in model.LAWS.values() for p in inactive
                             if p in other.params})
            raise ConfigError(
                f"{', '.join(changed)} has no effect with contact_law = {law.name!r}; leave "
                f"{', '.join(p.name for p in inactive)} at their defaults "
                f"({', '.join(f'{p.name} = {p.neutral}' for p in inactive)}) or choose "
                f"contact_law = {' or '.join(repr(o) for o in owners)}")
        bad = [f"{name} = {value!r}" for name, value, ok in (
            ("dim", self.dim, self.dim in law.dims),
            ("dynamics", self.dynamics, self.dynamics in law.dynamics),
            *((name, getattr(self, name), not getattr(self, name)) for name in law.refuses))
            if not ok]
        if law.delta is not None and self.delta != law.delta:
            bad.append(f"delta = {self.delta!r}")
        if bad:
            where = [f"dim {' and '.join(str(d) for d in law.dims)}",
                     *([f"delta = {law.delta!r}"] if law.delta is not None else []),
                     f"dynamics = {' or '.join(repr(d) for d in law.dynamics)}",
                     *(f"{name} = false" for name in law.refuses)]
            raise ConfigError(
                f"contact_law = {law.name!r} refuses {', '.join(bad)}: it is implemented for "
                f"{', '.join(where)}{f' ({law.note})' if law.note else ''}")

    def _check_mixture(self) -> None:
        set_ = object.__setattr__
        for name in ("diameters", "fractions"):
            value = getattr(self, name)
            if isinstance(value, str | bytes) or not hasattr(value, "__iter__"):
                raise ConfigError(f"{name} must be a list of positive numbers, got {value!r}")
            value = tuple(value)
            if not value:
                raise ConfigError(f"{name} must not be empty")
            set_(self, name, tuple(
                check_real(f"{name}[{i}]", v, 0.0, None, lo_open=True) for i, v in enumerate(value)
            ))
        if len(self.diameters) != len(self.fractions):
            raise ConfigError(
                f"diameters ({len(self.diameters)} values) and fractions "
                f"({len(self.fractions)} values) must have the same length"
            )
        if abs(sum(self.fractions) - 1.0) > 1e-9:
            raise ConfigError(f"fractions must sum to 1, they sum to {sum(self.fractions)!r}")
        counts = [self.n * f for f in self.fractions]
        if any(abs(c - round(c)) > 1e-6 for c in counts):
            if self.diameters == DEFAULT_DIAMETERS and self.fractions == DEFAULT_FRACTIONS:
                raise ConfigError(
                    f"n = {self.n} must be a multiple of 4 with the default mixture "
                    "(N/4 particles of each diameter 0.7, 0.8, 0.9, 1.0)"
                )
            raise ConfigError(
                f"n = {self.n} times fractions {self.fractions} must give whole particle numbers"
            )

    # -- derived quantities -------------------------------------------------------------
    @property
    def counts(self) -> tuple[int, ...]:
        """Number of particles of each diameter."""
        return tuple(int(round(self.n * f)) for f in self.fractions)

    @property
    def solid_volume(self) -> float:
        """sum_i v_D(d_i) [length^D]."""
        return sum(c * sphere_volume(self.dim, d) for c, d in zip(self.counts, self.diameters,
                                                                  strict=True))

    @property
    def box_length(self) -> float:
        """Side L of the cubic box giving the volume fraction phi [length]."""
        return (self.solid_volume / self.phi) ** (1.0 / self.dim)

    @property
    def volume(self) -> float:
        return self.box_length**self.dim

    @property
    def number_density(self) -> float:
        """n = N / L^D."""
        return self.n / self.volume

    def require_shear(self) -> None:
        """A steady sheared state, and step counts from strains, need rate > 0."""
        if self.rate <= 0.0:
            raise ConfigError(
                "rate = 0 has no steady shear state to measure; a sheared run needs rate in "
                "(0, 1]"
            )

    @property
    def equil_steps(self) -> int:
        self.require_shear()
        return int(math.ceil(self.equil_strain / (self.rate * self.dt)))

    @property
    def measure_steps(self) -> int:
        self.require_shear()
        return max(int(math.ceil(self.strain / (self.rate * self.dt))), self.sample_every)

    @property
    def total_steps(self) -> int:
        return self.equil_steps + self.measure_steps

    # -- (de)serialisation -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        d["diameters"] = list(self.diameters)
        d["fractions"] = list(self.fractions)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        """Build from a mapping; unknown keys are an error that lists the known ones."""
        if not isinstance(data, dict):
            raise ConfigError(f"a run configuration must be a table/mapping, got {data!r}")
        known = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(data) - known)
        engine = [k for k in unknown if k in ENGINE_FIELDS]
        if engine:
            raise ConfigError(
                f"{', '.join(engine)}: engine setting(s), not physics; pass them as "
                "EngineSettings (the [engine] table of a campaign takes both)")
        if unknown:
            raise ConfigError(
                f"unknown run parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        return cls(**data)

    def replace(self, **changes: Any) -> RunConfig:
        return RunConfig.from_dict({**self.to_dict(), **changes})


def default_equil_strain(cfg: RunConfig) -> float:
    """Transient strain discarded before averaging.

    A strain of 1 rearranges the contact network; in addition at least 200 time units
    (many dashpot times m/eta) must pass so that fast shears also reach their steady T.
    """
    return max(1.0, 200.0 * cfg.rate)


def default_strain(cfg: RunConfig) -> float:
    """Measured strain: 2 (several independent rearrangements), and at least 500 time units."""
    return max(2.0, 500.0 * cfg.rate)


@dataclass(frozen=True)
class EngineSettings:
    """How the engine computes a state point: these change speed and memory, never the
    physics, and are not part of a point's identity.

    Parameters:
        skin: skin of the Verlet list built from the cell list [length], in
            [MIN_SKIN, 2].
        near_skin: skin of the short list the force loop reads, rebuilt cheaply from the
            Verlet list [length], in (0, skin].
        max_records: cap on the number of stored time-series records of the measured strain
            (measurements are averaged in consecutive groups so that at most this many are
            kept), in [10, 1e8].
        threads: numba threads of one run (each owns a range of particles), >= 1.
        backend: what advances the run (``md.backend``): "cpu" (numba), "cuda" (a GPU) or
            "auto" (per configuration: cuda where a GPU is present and the cuda backend
            supports the configuration, else cpu).
    """

    skin: float = 0.2
    near_skin: float = 0.01
    max_records: int = 20000
    threads: int = 1
    backend: str = model.DEFAULT_BACKEND

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "skin", check_real("skin", self.skin, MIN_SKIN, 2.0))
        set_(self, "near_skin", check_real("near_skin", self.near_skin, 0.0, self.skin,
                                           lo_open=True))
        set_(self, "max_records", _check_int("max_records", self.max_records, 10, 10**8))
        set_(self, "threads", _check_int("threads", self.threads, 1, 4096))
        if self.backend not in model.BACKEND_CHOICES:
            raise ConfigError(f"backend must be one of {', '.join(model.BACKEND_CHOICES)}, "
                              f"got {self.backend!r}")

    def check_for(self, cfg: RunConfig) -> None:
        """Refuse settings that cannot run ``cfg``: a skin too wide for its box, threads
        other than 1 for friction. (Whether the backend can run ``cfg`` is the backend's
        answer: ``md.backend.choose_backend``.)"""
        if model.has_rotations(cfg.contact_law) and self.threads != 1:
            raise ConfigError(
                f"contact_law = {cfg.contact_law!r} runs on one thread (threads = 1), got "
                f"threads = {self.threads}")
        if cfg.box_length < 2.0 * (max(cfg.diameters) + self.skin):
            raise ConfigError(
                f"skin = {self.skin} is too wide for the box of n = {cfg.n}, phi = {cfg.phi} in "
                f"D = {cfg.dim}: L = {cfg.box_length:.3g} must be at least 2 (d_max + skin) = "
                f"{2 * (max(cfg.diameters) + self.skin):.3g}; use a smaller skin or a larger n"
            )

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EngineSettings:
        """Build from a mapping; unknown keys are an error that lists the known ones."""
        if not isinstance(data, dict):
            raise ConfigError(f"engine settings must be a table/mapping, got {data!r}")
        known = set(ENGINE_FIELDS)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown engine setting(s) {', '.join(unknown)}; known: "
                              f"{', '.join(sorted(known))}")
        return cls(**data)

    def replace(self, **changes: Any) -> EngineSettings:
        return EngineSettings.from_dict({**self.to_dict(), **changes})


#: the fields of EngineSettings (not part of a point's identity)
ENGINE_FIELDS = tuple(f.name for f in dataclasses.fields(EngineSettings))
#: the fields of RunConfig (all part of a point's identity)
PHYSICS_FIELDS = tuple(f.name for f in dataclasses.fields(RunConfig) if f.init)


def split_settings(data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a flat mapping of run parameters into (RunConfig fields, EngineSettings fields);
    keys of neither stay with the first, whose ``from_dict`` names them."""
    physics = {k: v for k, v in data.items() if k not in ENGINE_FIELDS}
    engine = {k: v for k, v in data.items() if k in ENGINE_FIELDS}
    return physics, engine


def estimate_memory_bytes(cfg: RunConfig, settings: EngineSettings | None = None,
                          max_neighbors: int | None = None) -> int:
    """Rough peak memory of a run [bytes]: particle arrays, neighbour list and time series."""
    settings = EngineSettings() if settings is None else settings
    d = cfg.dim
    nb = max_neighbors if max_neighbors is not None else 8 * 3**d
    per_particle = 8 * d * 8 + 8 * 4 + 4 * nb
    records = settings.max_records if cfg.rate == 0 else min(
        settings.max_records, cfg.total_steps // cfg.sample_every + 1)
    return cfg.n * per_particle + records * 8 * (12 + d * d)


def check_memory(cfg: RunConfig, settings: EngineSettings | None = None) -> None:
    """Refuse a run that would need more than 80 % of the memory available now (a check of
    this machine at run start, not a property of the configuration)."""
    need = estimate_memory_bytes(cfg, settings)
    avail = available_memory_bytes()
    if avail is not None and need > 0.8 * avail:
        raise ConfigError(
            f"n = {cfg.n} in D = {cfg.dim} needs about {need / 2**30:.1f} GiB, more than "
            f"80% of the {avail / 2**30:.1f} GiB available here; use a smaller n"
        )


def available_memory_bytes() -> int | None:
    """Memory this process can still get: the physical memory available now, capped by an
    address-space limit (``ulimit -v``, less what is mapped already) and by a cgroup memory
    limit (containers, batch jobs); None where none can be read."""
    limits = []
    try:
        limits.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        pass
    try:
        import resource

        soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            mapped = 0
            try:
                with open("/proc/self/statm") as fh:
                    mapped = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            except (OSError, ValueError, IndexError):
                pass
            limits.append(max(0, soft - mapped))
    except (ImportError, ValueError, OSError):
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            text = fh.read().strip()
        if text != "max":
            with open("/sys/fs/cgroup/memory.current") as fh:
                used = int(fh.read().strip())
            limits.append(max(0, int(text) - used))
    except (OSError, ValueError):
        pass
    return min(limits) if limits else None
