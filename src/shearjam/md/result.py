"""Time series and steady-state averages of a finished run, and their files.

Derived per record (docs/model.md, "Observables"): S = -P_xy, P = tr(P_ab)/D, power input
gammadot S V, omega = gammadot S / (n T). Averages use the records after the transient;
omega and the energy balance are ratios of means with linearised blocking errors. Frictional
runs also give the fraction of sliding contacts (``sliding_fraction``) and the mean angular
velocity about z (``omega_z``, to compare with the vorticity -gammadot/2), and their power is
-gammadot V P_yx integrated at every step. With a
bath (dynamics "drag", "overdamped") the records also hold the bath dissipation
zeta sum |u_i|^2 (``bath_dissipation``), and the energy balance compares the power with the
total dissipation, pair plus bath.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shearjam._version import __version__
from shearjam.jsonable import to_jsonable
from shearjam.md import integrator as itg
from shearjam.md.stats import Estimate, block_estimate, halves_z, ratio_estimate

if TYPE_CHECKING:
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
    if cfg.contact_law == "frictional":
        # friction: the power -gammadot V P_yx is integrated at every step (md.friction)
        from shearjam.md import friction as fr

        col = fr.obs_friction(d)
        power = rec[:, col + fr.FR_POWER]
        extra["sliding_fraction"] = rec[:, col + fr.FR_SLIDING]
        extra["omega_z"] = rec[:, col + fr.FR_OMEGA]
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
#: ``bath_dissipation``, friction ``sliding_fraction`` and ``omega_z``)
AVERAGED = ("T", "S", "P", "Z", "dissipation", "power", "epot", "bath_dissipation",
            "sliding_fraction", "omega_z")


def steady_estimates(ts: dict[str, np.ndarray], rate: float, number_density: float,
                     rattler_free: bool = False) -> tuple[dict[str, Estimate], Estimate]:
    """Steady-state estimates from a run's time series (``time_series``, or one read back
    from timeseries.h5): every recorded series of ``AVERAGED``, ``Z_nr`` if
    ``rattler_free``, omega = rate <S> / (n <T>) and the viscosity mu = <S> / rate; second,
    the ratio <power> / <total dissipation> of the energy balance.
    ``rate`` [1/t0], ``number_density`` n [1/sigma^D]."""
    steady = ~np.asarray(ts["transient"], bool)
    est = {key: block_estimate(ts[key][steady]) for key in AVERAGED if key in ts}
    if rattler_free:
        est["Z_nr"] = block_estimate(ts["Z_nr"][steady])
    est["omega"] = ratio_estimate(ts["S"][steady], ts["T"][steady], rate / number_density)
    est["mu"] = Estimate(est["S"].mean / rate, est["S"].err / rate, est["S"].n_eff,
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
    if cfg.contact_law == "frictional":
        # (the summary's "mu" is the viscosity S / rate; the friction coefficient is in
        # "config" and here as "friction_mu")
        summary.update({"contact_law": cfg.contact_law, "friction_mu": cfg.mu, "kt": cfg.kt,
                        "eta_t": cfg.eta_t})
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


def read_timeseries(path: str | Path) -> dict[str, np.ndarray]:
    """The named arrays of a run's timeseries.h5 (as ``RunResult.save`` wrote them), with
    ``transient`` as booleans."""
    import h5py

    with h5py.File(path, "r") as h5:
        ts = {key: h5[key][()] for key in h5.keys() if isinstance(h5[key], h5py.Dataset)}
    ts["transient"] = np.asarray(ts["transient"], bool)
    return ts


@dataclass
class RunResult:
    """Outcome of ``simulate``: ``summary`` (flat, JSON-able), ``timeseries`` (arrays) and the
    final configuration (positions [N, D] in [0, L), peculiar velocities, diameters)."""

    summary: dict[str, Any]
    timeseries: dict[str, np.ndarray]
    final_positions: np.ndarray
    final_velocities: np.ndarray
    diameters: np.ndarray
    box: float
    final_offset: float

    def __getattr__(self, name: str) -> Any:
        summary = self.__dict__.get("summary", {})
        if name in summary:
            return summary[name]
        raise AttributeError(name)

    def to_json(self) -> str:
        return json.dumps(to_jsonable(self.summary), sort_keys=False)

    def save(self, directory: str | Path) -> list[Path]:
        """Write timeseries.h5, final_state.{npz,gsd} and, last, summary.json into
        ``directory`` (each through a temporary file, fsynced and renamed), so that a
        summary.json is never newer than the files it describes; returns their paths."""
        import h5py

        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "timeseries.h5", out / "final_state.npz", out / "final_state.gsd",
                 out / "summary.json"]
        tmp = paths[0].with_suffix(".h5.tmp")
        with h5py.File(tmp, "w") as h5:
            h5.attrs["config"] = json.dumps(self.summary["config"])
            h5.attrs["version"] = __version__
            h5.attrs["summary"] = json.dumps(to_jsonable(self.summary))
            for key, arr in self.timeseries.items():
                h5.create_dataset(key, data=arr)
        _fsync_replace(tmp, paths[0])
        tmp = paths[1].with_suffix(".tmp.npz")
        np.savez(tmp, positions=self.final_positions, velocities=self.final_velocities,
                 diameters=self.diameters, box=self.box, offset=self.final_offset,
                 config=json.dumps(self.summary["config"]), version=__version__)
        _fsync_replace(tmp, paths[1])
        from shearjam.md.trajectory import write_frame_file

        if self.final_positions.shape[1] in (2, 3):
            tmp = paths[2].with_suffix(".gsd.tmp")
            write_frame_file(tmp, self.final_positions, self.final_velocities, self.diameters,
                             self.box, self.final_offset, step=int(self.summary["steps"]))
            _fsync_replace(tmp, paths[2])
        else:
            paths.remove(paths[2])
        _atomic_write_text(paths[-1], json.dumps(to_jsonable(self.summary), indent=2))
        return paths


def _fsync_replace(tmp: Path, final: Path) -> None:
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
