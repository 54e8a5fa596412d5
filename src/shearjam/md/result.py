"""Time series and steady-state averages of a finished run, and their files.

Derived per record (docs/model.md, "Observables"): S = -P_xy, P = tr(P_ab)/D, power input
gammadot S V, omega = gammadot S / (n T); the kinetic part of the tensor, m sum_i u_a u_b / V
(recorded; zero in the overdamped limit, equal to n T otherwise), the contact part the
rest (S_kinetic and S_contact from the measured tensor: they add up to its -P_xy, and to
S within errors).
Averages use the records after the transient; omega and the energy balance are ratios of
means with linearised blocking errors. Frictional runs also give the fraction of sliding
contacts (``sliding_fraction``) and the mean angular velocity about z (``omega_z``, to
compare with the vorticity -gammadot/2), and their power is -gammadot V P_yx integrated at
every step. With a bath (dynamics "drag", "overdamped") the records also hold the bath
dissipation zeta sum |u_i|^2 (``bath_dissipation``), and the energy balance compares the
power with the total dissipation, pair plus bath.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shearjam import model
from shearjam._files import atomic_write, atomic_write_text
from shearjam._version import __version__
from shearjam.config import RunConfig
from shearjam.jsonable import to_jsonable
from shearjam.md import integrator as itg
from shearjam.md.stats import Estimate, block_estimate, halves_z, ratio_estimate
from shearjam.units import AXES, UNITS_NOTE, field_info

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

    from shearjam.md.state import EngineState

def time_series(state: EngineState) -> dict[str, np.ndarray]:
    """Named arrays over the finished records; pressure_tensor has shape [R, D, D]."""
    cfg = state.config
    d = cfg.dim
    r = int(state.istate[itg.I_RECORD])
    rec = state.records[:r]
    steps = state.record_steps[:r]
    tensor = rec[:, itg.OBS_P:itg.OBS_P + d * d].reshape(r, d, d)
    shear = rec[:, itg.OBS_S]
    temp = rec[:, itg.OBS_T]
    volume = state.box**d
    time = steps * cfg.dt
    # The work of the shear is -gammadot V P_yx: the x force across planes normal to y. For
    # central forces P is symmetric and this is gammadot S V, integrated at every step. A
    # tangential dashpot makes P asymmetric (S = -P_xy by docs/model.md no longer carries the
    # power): then the power comes from P_yx, averaged over the measurements.
    power = cfg.rate * volume * (-tensor[:, 1, 0] if cfg.tangential_damping else shear)
    extra = {}
    if cfg.dynamics != "inertial":
        extra["bath_dissipation"] = rec[:, itg.obs_bath(d)]
    if model.has_rotations(cfg.contact_law):
        # friction: the power -gammadot V P_yx is integrated at every step (integrator.FR_*)
        col = itg.obs_friction(d)
        power = rec[:, col + itg.FR_POWER]
        extra["sliding_fraction"] = rec[:, col + itg.FR_SLIDING]
        extra["omega_z"] = rec[:, col + itg.FR_OMEGA]
    slot = state.kinetic_slot
    if slot >= 0:  # the kinetic and contact parts of the tensor (measured, as P)
        kinetic = rec[:, slot:slot + d * d].reshape(r, d, d)
        contact = tensor - kinetic
        extra.update({
            "pressure_tensor_kinetic": kinetic, "pressure_tensor_contact": contact,
            "P_kinetic": np.trace(kinetic, axis1=1, axis2=2) / d,
            "P_contact": np.trace(contact, axis1=1, axis2=2) / d,
            "S_kinetic": -kinetic[:, 0, 1], "S_contact": -contact[:, 0, 1]})
    return {
        "step": steps,
        "time": time,
        "strain": cfg.rate * time,
        "transient": steps <= state.schedule.equil_steps,
        "T": temp,
        "S": shear,
        "P": np.trace(tensor, axis1=1, axis2=2) / d,
        "Z": rec[:, itg.OBS_Z],
        "Z_nr": rec[:, itg.OBS_ZNR],
        "omega": cfg.rate * shear / (cfg.n / volume * temp),
        "dissipation": rec[:, itg.OBS_DIS],
        "power": power,
        "epot": rec[:, itg.OBS_EPOT],
        "max_overlap": rec[:, itg.OBS_MAX_OVERLAP],
        "pressure_tensor": tensor,
        **extra,
    }


#: series whose steady mean is an observable, where the run records them (a bath adds
#: ``bath_dissipation``, friction ``sliding_fraction`` and ``omega_z``; the kinetic and
#: contact parts of P and S are absent in a run resumed from a checkpoint without them)
AVERAGED = ("T", "S", "P", "Z", "dissipation", "power", "epot", "bath_dissipation",
            "sliding_fraction", "omega_z", "P_kinetic", "P_contact", "S_kinetic",
            "S_contact")


def steady_estimates(ts: dict[str, np.ndarray], rate: float, number_density: float,
                     rattler_free: bool = False) -> tuple[dict[str, Estimate], Estimate]:
    """Steady-state estimates from a run's time series (``time_series``, or one read back
    from timeseries.h5): every recorded series of ``AVERAGED``, ``Z_nr`` if
    ``rattler_free``, omega = rate <S> / (n <T>) and the viscosity <S> / rate; second,
    the ratio <power> / <total dissipation> of the energy balance.
    ``rate`` [1/t0], ``number_density`` n [1/sigma^D]."""
    steady = ~np.asarray(ts["transient"], bool)
    est = {key: block_estimate(ts[key][steady]) for key in AVERAGED if key in ts}
    if rattler_free:
        est["Z_nr"] = block_estimate(ts["Z_nr"][steady])
    est["omega"] = ratio_estimate(ts["S"][steady], ts["T"][steady], rate / number_density)
    est["viscosity"] = Estimate(est["S"].mean / rate, est["S"].err / rate, est["S"].n_eff,
                                est["S"].converged)
    total = ts["dissipation"] + ts["bath_dissipation"] if "bath_dissipation" in ts \
        else ts["dissipation"]
    balance = ratio_estimate(ts["power"][steady], total[steady])
    return est, balance


def estimate_fields(ts: dict[str, np.ndarray], rate: float, number_density: float,
                    rattler_free: bool = False) -> dict[str, Any]:
    """The summary's statistical fields (means, ``<name>_err``, the energy balance, n_eff,
    errors_converged, halves_z) from a run's time series with the current estimators."""
    est, balance = steady_estimates(ts, rate, number_density, rattler_free)
    steady = ~np.asarray(ts["transient"], bool)
    fields: dict[str, Any] = {}
    for key, e in est.items():
        fields[key] = e.mean
        fields[f"{key}_err"] = e.err
    fields.update({
        "energy_balance": balance.mean - 1.0,
        "energy_balance_err": balance.err,
        "n_eff": {k: e.n_eff for k, e in est.items()},
        "errors_converged": all(e.converged for e in est.values()),
        # second half against first half of the measured window, in combined errors
        "halves_z": {k: halves_z(ts[k][steady]) for k in ("T", "S", "P", "Z")},
    })
    return fields


def summarize(state: EngineState, wall_total: float) -> RunResult:
    cfg = state.config
    ts = time_series(state)
    steady = ~ts["transient"]
    density = cfg.n / state.box**cfg.dim
    summary: dict[str, Any] = {
        "dim": cfg.dim, "n": cfg.n, "phi": cfg.phi, "rate": cfg.rate, "delta": cfg.delta,
        "dt": cfg.dt, "seed": cfg.seed,
    }
    if cfg.dynamics != "inertial":
        summary.update({"dynamics": cfg.dynamics, "zeta": cfg.zeta})
    if cfg.contact_law != "power_law":  # the law and its own parameters (mu: friction)
        summary.update({"contact_law": cfg.contact_law,
                        **{name: getattr(cfg, name) for name in model.LAWS[
                            cfg.contact_law].param_names}})
    summary.update(estimate_fields(ts, cfg.rate, density, cfg.exclude_rattlers))
    steps = state.step
    summary.update({
        "box": state.box,
        "number_density": density,
        "steps": steps,
        "equil_steps": state.schedule.equil_steps,
        "records": int(steady.sum()),
        "fire_iterations": state.fire_iterations,
        # wall_s is this session's; a resumed run (resumed_from_step > 0) took longer in all,
        # and stepping_wall_s and ns_per_particle_step count the stepping of every session
        "wall_s": wall_total,
        "resumed_from_step": state.resumed_from_step,
        "stepping_wall_s": state.wall_s,
        "ns_per_particle_step": (1e9 * state.wall_s / (state.timed_steps * cfg.n)
                                 if state.timed_steps else float("nan")),
        "threads": state.settings.threads,
        "engine": state.settings.to_dict(),
        "version": __version__,
        "config": cfg.to_dict(),
    })
    return RunResult(summary=summary, timeseries=ts, final_positions=state.wrapped_positions(),
                     final_velocities=state.u.copy(), diameters=state.diam.copy(),
                     box=state.box, final_offset=float(itg.offset_at(
                         steps, cfg.dt, cfg.rate, state.box, state.strain0)))


def _series_name(column: str, series: dict[str, np.ndarray]) -> str:
    """The time series a ``RunResult.to_pandas`` column comes from (``pressure_tensor_xy``:
    ``pressure_tensor``)."""
    if column in series:
        return column
    return column.rsplit("_", 1)[0]


def read_timeseries(path: str | Path) -> dict[str, np.ndarray]:
    """The named arrays of a run's timeseries.h5 (as ``RunResult.save`` wrote them), with
    ``transient`` as booleans."""
    import h5py

    with h5py.File(path, "r") as h5:
        ts = {key: h5[key][()] for key in h5.keys() if isinstance(h5[key], h5py.Dataset)}
    ts["transient"] = np.asarray(ts["transient"], bool)
    return ts


def _observable(name: str, doc: str) -> property:
    """A typed, documented attribute that reads ``summary[name]``."""

    def get(self: RunResult) -> float:
        try:
            return self.summary[name]
        except KeyError:
            raise AttributeError(f"this run's summary has no {name!r}") from None

    return property(get, doc=doc)


@dataclass
class RunResult:
    """Outcome of ``simulate``: ``summary`` (flat, JSON-able), ``timeseries`` (arrays) and the
    final configuration (positions [N, D] in [0, L), peculiar velocities, diameters).

    The steady-state means are attributes (``result.T``, ``result.S_err``, ...; every other
    summary field too, and ``dir(result)`` lists them all); ``to_pandas`` and ``to_xarray``
    give the time series as a table; ``shearjam.units.field_info`` the unit and meaning of
    every name.
    """

    summary: dict[str, Any]
    timeseries: dict[str, np.ndarray]
    final_positions: np.ndarray
    final_velocities: np.ndarray
    diameters: np.ndarray
    box: float
    final_offset: float

    T = _observable("T", "granular temperature [m sigma0^2 tau^-2]")
    T_err = _observable("T_err", "blocking error of T")
    S = _observable("S", "shear stress -P_xy [m sigma0^(2-D) tau^-2]")
    S_err = _observable("S_err", "blocking error of S")
    P = _observable("P", "pressure [m sigma0^(2-D) tau^-2]")
    P_err = _observable("P_err", "blocking error of P")
    Z = _observable("Z", "mean coordination number")
    Z_err = _observable("Z_err", "blocking error of Z")
    omega = _observable("omega", "rate S / (n T) [tau^-1]")
    omega_err = _observable("omega_err", "error of omega")
    viscosity = _observable("viscosity", "shear viscosity S / rate [m sigma0^(2-D) tau^-1]")
    viscosity_err = _observable("viscosity_err", "error of viscosity")
    dissipation = _observable("dissipation", "dissipation rate [m sigma0^2 tau^-3]")
    dissipation_err = _observable("dissipation_err", "blocking error of dissipation")
    power = _observable("power", "power of the shear [m sigma0^2 tau^-3]")
    power_err = _observable("power_err", "blocking error of power")
    epot = _observable("epot", "elastic energy per particle [m sigma0^2 tau^-2]")
    epot_err = _observable("epot_err", "blocking error of epot")
    energy_balance = _observable("energy_balance", "<power> / <dissipation> - 1")
    energy_balance_err = _observable("energy_balance_err", "error of energy_balance")

    @property
    def n_eff(self) -> dict[str, float]:
        """Effective number of independent samples of each mean."""
        return self.summary["n_eff"]

    @property
    def errors_converged(self) -> bool:
        """Whether every blocking error reached its plateau."""
        return bool(self.summary["errors_converged"])

    @property
    def config(self) -> RunConfig:
        """The configuration of the run."""
        return RunConfig.from_dict(self.summary["config"])

    def __getattr__(self, name: str) -> Any:
        summary = self.__dict__.get("summary", {})
        if name in summary:
            return summary[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r} (nor a "
                             "summary field of that name)")

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | {k for k in self.summary if k.isidentifier()})

    def _columns(self) -> dict[str, np.ndarray]:
        """The time series as 1-D columns: each component of a [R, D, D] series is its own
        column ``<name>_<ab>`` (``pressure_tensor_xy``: row x, column y)."""
        columns: dict[str, np.ndarray] = {}
        for key, arr in self.timeseries.items():
            if arr.ndim == 3:
                d = arr.shape[1]
                for a in range(d):
                    for b in range(d):
                        columns[f"{key}_{AXES[a]}{AXES[b]}"] = arr[:, a, b]
            else:
                columns[key] = arr
        return columns

    def to_pandas(self) -> pd.DataFrame:
        """The time series as a DataFrame, one row per record and one column per scalar
        (``step``, ``time``, ``strain``, ``transient``, ``T``, ``S``, ...; the tensor as
        ``pressure_tensor_xx``, ``pressure_tensor_xy``, ...). ``df.attrs["units"]`` and
        ``df.attrs["descriptions"]`` map each column to its unit and meaning; the records of
        the steady state are ``df[~df.transient]``."""
        import pandas as pd

        dim = int(self.summary["dim"])
        df = pd.DataFrame(self._columns())
        info = {col: field_info(_series_name(col, self.timeseries), dim) for col in df.columns}
        df.attrs["units"] = {col: i[0] for col, i in info.items() if i is not None}
        df.attrs["descriptions"] = {col: i[1] for col, i in info.items() if i is not None}
        return df

    def to_xarray(self) -> xr.Dataset:
        """The time series as an ``xarray.Dataset`` over the dimension ``record`` (with
        ``step``, ``time`` and ``strain`` as its coordinates; ``pressure_tensor`` also over
        ``row`` and ``column``, labelled x, y, ...), each variable with the attributes
        ``units`` and ``description``, the run's summary as the dataset's attributes
        ``config`` and ``summary`` (JSON). Needs xarray, which shearjam does not install."""
        try:
            import xarray as xr
        except ImportError:
            raise ImportError("RunResult.to_xarray needs xarray, which shearjam does not "
                              "install: pip install xarray (or use RunResult.to_pandas)"
                              ) from None
        dim = int(self.summary["dim"])
        coords = {key: ("record", self.timeseries[key]) for key in ("step", "time", "strain")}
        data_vars = {}
        for key, arr in self.timeseries.items():
            if key in coords:
                continue
            dims = ("record", "row", "column") if arr.ndim == 3 else ("record",)
            units, text = field_info(key, dim) or ("", "")
            data_vars[key] = (dims, arr, {"units": units, "description": text})
        ds = xr.Dataset(data_vars, coords={**coords, "row": list(AXES[:dim]),
                                           "column": list(AXES[:dim])})
        for key in coords:
            units, text = field_info(key, dim) or ("", "")
            ds[key].attrs.update(units=units, description=text)
        ds.attrs["config"] = json.dumps(self.summary["config"])
        ds.attrs["summary"] = json.dumps(to_jsonable(self.summary))
        ds.attrs["version"] = __version__
        return ds

    def to_json(self) -> str:
        return json.dumps(to_jsonable(self.summary), sort_keys=False)

    def save(self, directory: str | Path) -> list[Path]:
        """Write timeseries.h5, final_state.{npz,gsd} and, last, summary.json into
        ``directory`` (each through a temporary file, fsynced and renamed), so that a
        summary.json is never newer than the files it describes; returns their paths.

        Every dataset of timeseries.h5 has the attributes ``units`` and ``description``
        (``field_info``). GSD holds at most three dimensions: for D = 4 there is no
        final_state.gsd (final_state.npz holds the state in any D)."""
        import h5py

        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "timeseries.h5", out / "final_state.npz", out / "final_state.gsd",
                 out / "summary.json"]
        dim = int(self.summary["dim"])

        def timeseries(tmp: Path) -> None:
            with h5py.File(tmp, "w") as h5:
                h5.attrs["config"] = json.dumps(self.summary["config"])
                h5.attrs["version"] = __version__
                h5.attrs["summary"] = json.dumps(to_jsonable(self.summary))
                h5.attrs["units"] = UNITS_NOTE
                for key, arr in self.timeseries.items():
                    dataset = h5.create_dataset(key, data=arr)
                    units, text = field_info(key, dim) or ("", "")
                    dataset.attrs["units"] = units
                    dataset.attrs["description"] = text

        atomic_write(paths[0], timeseries)
        atomic_write(paths[1], lambda tmp: np.savez(
            tmp, positions=self.final_positions, velocities=self.final_velocities,
            diameters=self.diameters, box=self.box, offset=self.final_offset,
            config=json.dumps(self.summary["config"]), version=__version__))
        from shearjam.md.trajectory import write_frame_file

        if self.final_positions.shape[1] in (2, 3):
            atomic_write(paths[2], lambda tmp: write_frame_file(
                tmp, self.final_positions, self.final_velocities, self.diameters, self.box,
                self.final_offset, step=int(self.summary["steps"])))
        else:
            paths.remove(paths[2])
        atomic_write_text(paths[-1], json.dumps(to_jsonable(self.summary), indent=2))
        return paths
