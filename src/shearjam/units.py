"""Units and one-line descriptions of every quantity a run or a store writes.

The units are those of docs/model.md, section 1: the particle mass m, the largest diameter
of the default mixture sigma0 and the time tau = m / eta. ``field_info`` gives the unit and
description of a time series, a summary field or a configuration field; timeseries.h5
carries them as dataset attributes, summary.parquet as column metadata, and
``RunResult.to_pandas`` in ``df.attrs``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

#: the unit system, as the files state it
UNITS_NOTE = ("m (particle mass), sigma0 (largest diameter of the default mixture), "
              "tau = m / eta (docs/model.md, section 1)")

#: the axis names of vectors and tensors: x (flow), y (gradient), then the neutral z, w
AXES = "xyzw"

#: units as powers of the unit mass m, length sigma0 and time tau = m/eta (docs/model.md,
#: section 1); the power of sigma0 is (a, b) for a + b D, D the dimension
_UNITS: dict[str, tuple[int, tuple[int, int], int]] = {
    "1": (0, (0, 0), 0),
    "length": (0, (1, 0), 0),
    "time": (0, (0, 0), 1),
    "rate": (0, (0, 0), -1),
    "energy": (1, (2, 0), -2),
    "power": (1, (2, 0), -3),
    "stress": (1, (2, -1), -2),
    "viscosity": (1, (2, -1), -1),
    "density": (0, (0, -1), 0),
    "mass": (1, (0, 0), 0),
    "damping": (1, (0, 0), -1),
    "stiffness": (1, (1, 0), -2),  # force / length^Delta for Delta = 1 (docs/model.md)
}


def unit(kind: str, dim: int | None = None) -> str:
    """The unit of a quantity of ``kind`` (a key of ``_UNITS``) in m, sigma0 and tau = m/eta,
    e.g. "m sigma0^-1 tau^-2" for a stress in D = 3, "m sigma0^(2-D) tau^-2" without ``dim``;
    "1" for a pure number, "s" for wall-clock seconds."""
    if kind == "s":
        return "s"
    m, (a, b), t = _UNITS[kind]
    if dim is not None or not b:
        length = str(a + b * (dim or 0))
    else:
        d = "D" if abs(b) == 1 else f"{abs(b)}D"
        length = (f"({a}{'+' if b > 0 else '-'}{d})" if a else d if b > 0 else f"-{d}")
    parts = ["m"] if m else []
    if length != "0":
        parts.append("sigma0" if length == "1" else f"sigma0^{length}")
    if t:
        parts.append("tau" if t == 1 else f"tau^{t}")
    return " ".join(parts) or "1"


#: each time series of a run (``time_series``, timeseries.h5): (kind of unit, description)
SERIES_INFO: dict[str, tuple[str, str]] = {
    "step": ("1", "MD step at the end of the record"),
    "time": ("time", "time at the end of the record, step dt"),
    "strain": ("1", "accumulated shear strain at the end of the record, rate time"),
    "transient": ("1", "True for the records of the discarded transient (equil_strain)"),
    "T": ("energy", "granular temperature sum m |u|^2 / (D N), peculiar velocities u"),
    "S": ("stress", "shear stress S = -P_xy"),
    "P": ("stress", "pressure, trace of the pressure tensor / D"),
    "Z": ("1", "mean coordination number 2 N_contacts / N, rattlers included"),
    "Z_nr": ("1", "coordination number without rattlers (exclude_rattlers; else NaN)"),
    "omega": ("rate", "rate S / (n T), the paper's eq. (3), n = N / V"),
    "dissipation": ("power", "total dissipation rate of the contacts (energy per time)"),
    "power": ("power", "power of the shear -rate V P_yx (rate S V for central forces)"),
    "epot": ("energy", "elastic energy per particle"),
    "max_overlap": ("1", "largest overlap / contact distance (mean over the record)"),
    "pressure_tensor": ("stress", "pressure tensor P_ab, kinetic plus contact part [D, D]"),
    "pressure_tensor_kinetic": ("stress", "kinetic part of P_ab, m sum_i u_a u_b / V [D, D]"),
    "pressure_tensor_contact": ("stress", "contact part of P_ab, sum_{i<j} r_a F_b / V "
                                "[D, D]"),
    "P_kinetic": ("stress", "kinetic part of the pressure, n T"),
    "P_contact": ("stress", "contact part of the pressure"),
    "S_kinetic": ("stress", "kinetic part of the measured shear stress -P_xy"),
    "S_contact": ("stress", "contact part of the measured shear stress -P_xy"),
    "bath_dissipation": ("power", "dissipation of the background bath zeta sum |u|^2"),
    "sliding_fraction": ("1", "fraction of the contacts sliding at the Coulomb limit"),
    "omega_z": ("rate", "mean angular velocity about z (compare -rate / 2)"),
}

#: the fields of a run's summary (summary.json, a store's summary table) that are not
#: ``SERIES_INFO`` means or ``RunConfig`` fields: (kind of unit, description)
SUMMARY_INFO: dict[str, tuple[str, str]] = {
    "viscosity": ("viscosity", "shear viscosity <S> / rate"),
    "energy_balance": ("1", "<power> / <total dissipation> - 1, zero in steady state"),
    "n_eff": ("1", "effective number of independent samples of each mean"),
    "errors_converged": ("1", "whether every blocking error reached its plateau"),
    "halves_z": ("1", "second half against first half of the measured window, in errors"),
    "box": ("length", "box side L"),
    "number_density": ("density", "number density n = N / L^D"),
    "steps": ("1", "MD steps of the run"),
    "equil_steps": ("1", "steps of the discarded transient"),
    "records": ("1", "records averaged (after the transient)"),
    "fire_iterations": ("1", "FIRE iterations of the initial packing (0 from a given state)"),
    "wall_s": ("s", "wall time of this session"),
    "resumed_from_step": ("1", "step this session resumed from (0: from the start)"),
    "stepping_wall_s": ("s", "wall time of the stepping over all sessions"),
    "ns_per_particle_step": ("1", "wall time per particle and step, in nanoseconds"),
    "threads": ("1", "threads of the force loop"),
    "engine": ("1", "engine settings (speed only, no physics)"),
    "version": ("1", "shearjam version that ran the point"),
    "initial": ("1", "where the initial state came from (simulate(initial=...))"),
}

#: RunConfig fields: (kind of unit, description) (docs/model.md, section 11.1)
CONFIG_INFO: dict[str, tuple[str, str]] = {
    "dim": ("1", "dimension D"),
    "n": ("1", "number of particles N"),
    "phi": ("1", "volume fraction"),
    "rate": ("rate", "shear rate"),
    "delta": ("1", "contact exponent Delta (1 linear, 1.5 Hertz)"),
    "k": ("stiffness", "spring constant, force / length^Delta"),
    "eta": ("damping", "dashpot coefficient"),
    "mass": ("mass", "particle mass"),
    "diameters": ("length", "diameters of the species"),
    "fractions": ("1", "number fraction of each species"),
    "dt": ("time", "time step"),
    "equil_strain": ("1", "strain discarded as transient"),
    "strain": ("1", "strain averaged over"),
    "sample_every": ("1", "steps between measurements"),
    "seed": ("1", "seed of the initial packing"),
    "clamp": ("1", "normal force clamped at zero"),
    "tangential_damping": ("1", "dashpot on the full relative velocity"),
    "exclude_rattlers": ("1", "rattler-free coordination Z_nr measured"),
    "dynamics": ("1", "inertial, drag or overdamped"),
    "zeta": ("damping", "drag coefficient of the bath"),
    "contact_law": ("1", "power_law (frictionless) or frictional"),
    "mu": ("1", "Coulomb friction coefficient"),
    "kt": ("stiffness", "tangential spring constant"),
    "eta_t": ("damping", "tangential dashpot coefficient"),
    "slide_rule": ("1", "what carries a sliding contact's Coulomb force"),
}


def field_info(name: str, dim: int | None = None) -> tuple[str, str] | None:
    """(unit, description) of a time series or summary field (``<x>_err``: the error of
    ``x``), the unit for dimension ``dim`` (in terms of D without it); None if unknown."""
    base, suffix = (name[:-4], " (blocking error)") if name.endswith("_err") else (name, "")
    for table in (SERIES_INFO, SUMMARY_INFO, CONFIG_INFO):
        if base in table:
            kind, text = table[base]
            return unit(kind, dim), text + suffix
    return None


# -- names written before issue 35 -------------------------------------------------------------
#: summary fields and table columns of shearjam before issue 35 -> their names now: "mu" was
#: the viscosity <S> / rate, "friction_mu" the friction coefficient (now "mu" alone, as in
#: RunConfig); the committed tables of validation/results/ have them
LEGACY_NAMES: dict[str, str] = {"mu": "viscosity", "mu_err": "viscosity_err",
                                "friction_mu": "mu"}


def legacy_renames(names: Iterable[str]) -> dict[str, str]:
    """The renames that bring the field names of a summary or table written before issue 35
    to today's ({} for today's). Old names are told, where there is no "viscosity", by a
    "friction_mu", or by "mu" beside "mu_err" (the viscosity's error: today "mu" is the
    friction coefficient, which has none)."""
    names = set(names)
    if "viscosity" in names or not ("friction_mu" in names or {"mu", "mu_err"} <= names):
        return {}
    return {old: new for old, new in LEGACY_NAMES.items() if old in names}


def current_names(data: Any) -> Any:
    """A summary (a mapping; its ``n_eff`` too) or a table (a DataFrame) with today's field
    names: the one place where the names written before issue 35 are read."""
    if hasattr(data, "columns") and hasattr(data, "rename"):
        renames = legacy_renames(data.columns)
        return data.rename(columns=renames) if renames else data
    renames = legacy_renames(data)
    if not renames:
        return data
    out = {renames.get(k, k): v for k, v in data.items()}
    if isinstance(out.get("n_eff"), dict):
        out["n_eff"] = {LEGACY_NAMES["mu"] if k == "mu" else k: v
                        for k, v in out["n_eff"].items()}
    return out
