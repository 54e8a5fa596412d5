"""The whole scaling analysis of a summary table: paper-value collapse, fits, figures, reports.

``analyze_table`` writes to its output folder:
  scaled.csv   the table with the paper's scaling variables (``theory.scale``);
  fits.json    every result, nested by analysis and dimension (skipped ones with the reason);
  fits.csv     one row per fitted number: dim, analysis, parameter, value, error, theory,
               quality (chi2/dof), note;
  summary.txt  fitted phi_J and exponents against the theory, in words;
  figures      as ``plots`` makes them (PNG and PDF).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from shearjam._files import atomic_write, atomic_write_text
from shearjam._version import __version__
from shearjam.analysis import plots
from shearjam.analysis.collapse import (
    OVERLAP_LIMIT_NOTE,
    InsufficientDataError,
    collapse_quality,
    fit_collapse,
    fit_omega_envelope,
    fit_viscosity,
    not_determined,
)
from shearjam.analysis.theory import (
    PHI_J,
    QUANTITIES,
    derived_exponents,
    exponents,
    scale,
    table_delta,
    table_dynamics,
    table_exponents,
)
from shearjam.errors import ConfigError, DamagedFileError
from shearjam.jsonable import to_jsonable
from shearjam.units import current_names

SUMMARY_NAMES = ("summary.parquet", "summary.csv")


def load_table(path: str | Path) -> pd.DataFrame:
    """Read a summary table: a .parquet or .csv file, or a folder holding one of
    summary.parquet / summary.csv. A result store (with its store.json) is read from its
    points, the source of truth: damaged points are left out with a warning naming them
    (``shearjam store verify``). An unreadable table is a DamagedFileError naming it."""
    p = Path(path)
    if p.is_dir():
        from shearjam.campaign.store import MARKER, Store

        if (p / MARKER).is_file():
            return _store_table(Store(p))
        found = [p / name for name in SUMMARY_NAMES if (p / name).is_file()]
        if not found:
            raise ConfigError(f"{p} is a folder without {' or '.join(SUMMARY_NAMES)}")
        p = found[0]
    if not p.is_file():
        raise ConfigError(f"table {p} does not exist")
    if p.suffix not in (".parquet", ".pq", ".csv"):
        raise ConfigError(f"table {p} must be .parquet or .csv (or a store folder)")
    try:
        df = pd.read_parquet(p) if p.suffix in (".parquet", ".pq") else pd.read_csv(p)
    except MemoryError:
        raise
    except Exception as exc:  # ArrowInvalid, EmptyDataError, ParserError, OSError, ...
        raise DamagedFileError(
            f"table {p} is unreadable ({type(exc).__name__}: {' '.join(str(exc).split())}); "
            "a store's table is rebuilt from its points by `shearjam sweep CAMPAIGN --store "
            "STORE --export-csv`, or give the store folder itself", str(p)) from None
    return current_names(df)  # a table of before issue 35: today's column names


def _store_table(store: Any) -> pd.DataFrame:
    import warnings

    damaged = store.check_points()
    for pid, why in damaged.items():
        warnings.warn(f"point {pid} left out: {why} (`shearjam store verify {store.path} "
                      "--repair` sets it aside, the next sweep computes it again)",
                      stacklevel=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # each damaged point is named above
        return store.table(skip=set(damaged))


def default_out_dir(path: str | Path) -> Path:
    """STORE/analysis for a store folder, else an 'analysis' folder beside the table file."""
    p = Path(path)
    return (p if p.is_dir() else p.parent) / "analysis"


def _check_table(df: pd.DataFrame) -> list[str]:
    """The analysable quantities of a table; ConfigError when it cannot be analysed at all."""
    if not isinstance(df, pd.DataFrame) or len(df) == 0:
        raise ConfigError("the summary table is empty")
    missing = [c for c in ("dim", "phi", "rate") if c not in df.columns]
    if missing:
        raise ConfigError(f"the summary table lacks column(s) {', '.join(missing)}")
    if not usable_rows(df).any():
        raise ConfigError("no row of the summary table has a finite dim, phi and rate")
    quantities = [q for q in QUANTITIES if q in df.columns]
    if not quantities:
        raise ConfigError(f"the summary table has none of the columns {', '.join(QUANTITIES)}")
    return quantities


def usable_rows(df: pd.DataFrame) -> pd.Series:
    """Rows with a whole dim in 2..4 and finite phi and rate (others cannot be analysed)."""
    dim = pd.to_numeric(df["dim"], errors="coerce")
    ok = dim.isin([2, 3, 4])
    for col in ("phi", "rate"):
        ok &= np.isfinite(pd.to_numeric(df[col], errors="coerce").astype(float))
    return ok


def _measured(lower: float) -> Callable[[pd.Series], pd.Series]:
    """A measured value: missing (NaN: not measured) or finite and >= lower."""
    return lambda v: v.isna() | (np.isfinite(v) & (v >= lower))


#: The physical domain of every column the analysis reads, where the table has it: (what a
#: value outside it is, whether each value is inside). dim, phi and rate must be there; a
#: measured quantity or error may be missing (NaN), never infinite or negative.
DOMAIN: dict[str, tuple[str, Callable[[pd.Series], pd.Series]]] = {
    "dim": ("dim missing or not 2, 3 or 4", lambda v: v.isin([2, 3, 4])),
    "phi": ("phi missing or outside (0, 1)", lambda v: (v > 0) & (v < 1)),
    "rate": ("rate missing, <= 0 or infinite", lambda v: np.isfinite(v) & (v > 0)),
    "n": ("n not a whole number >= 1",
          lambda v: v.isna() | (np.isfinite(v) & (v >= 1) & (v == v.round()))),
    "delta": ("delta <= 0 or infinite", lambda v: v.isna() | (np.isfinite(v) & (v > 0))),
    **{q: (f"{q} < 0 or infinite", _measured(0.0)) for q in (*QUANTITIES, "Z")},
    **{f"{q}_err": (f"{q}_err < 0 or infinite", _measured(0.0))
       for q in (*QUANTITIES, "Z", "P")},
}

#: ``DataFrame.attrs`` key of what ``clean_table`` left out: {domain violation: rows}
DROPPED = "rows_left_out"


def domain_check(df: pd.DataFrame) -> tuple[pd.Series, dict[str, int]]:
    """Which rows lie inside the physical domain (``DOMAIN``) of every column they have, and
    how many rows each violation holds (a row may count under several)."""
    ok = pd.Series(True, index=df.index)
    counts: dict[str, int] = {}
    for column, (what, inside) in DOMAIN.items():
        if column not in df.columns:
            continue
        values = pd.to_numeric(df[column], errors="coerce").astype(float)
        bad = ~inside(values).astype(bool)
        if bad.any():
            counts[what] = int(bad.sum())
            ok &= ~bad
    return ok, counts


def dropped_text(dropped: Mapping[str, int], n_rows: int) -> str:
    """'left out 3 of 40 rows outside the physical domain (phi missing or outside (0, 1): 1;
    ...)'."""
    total = dropped.get("total", 0)
    parts = "; ".join(f"{what}: {k}" for what, k in dropped.items() if what != "total")
    return f"left out {total} of {n_rows} rows outside the physical domain ({parts})"


def clean_table(df: pd.DataFrame, source: str = "the summary table") -> pd.DataFrame:
    """The rows inside the physical domain of every column the analysis reads
    (``domain_check``), with numeric dim, phi, rate and quantity columns. A warning names
    ``source``, each violation and its rows; ``attrs[DROPPED]`` of the result counts them
    ({violation: rows, 'total': rows}, added to what an earlier cleaning left out)."""
    import warnings

    _check_table(df)
    ok, counts = domain_check(df)
    dropped = dict(df.attrs.get(DROPPED, {}))
    if not ok.all():
        counts["total"] = int((~ok).sum())
        warnings.warn(f"{source}: {dropped_text(counts, len(df))}", stacklevel=2)
        for what, k in counts.items():
            dropped[what] = dropped.get(what, 0) + k
    if not ok.any():
        raise ConfigError(f"no row of {source} lies in the physical domain "
                          f"({dropped_text(counts, len(df))})")
    out = df[ok].copy()
    out["dim"] = pd.to_numeric(out["dim"]).astype(int)
    for col in ("phi", "rate", *[c for q in QUANTITIES for c in (q, f"{q}_err")]):
        if col in out.columns:
            out[col] = pd.to_numeric(out[col], errors="coerce").astype(float)
    out = out.reset_index(drop=True)
    out.attrs = {**df.attrs, DROPPED: dropped}
    return out


def _attempt(results: dict[str, Any], key: str, run: Callable[..., Any], *args: Any,
             **kwargs: Any) -> Any:
    """results[key] = run(*args, **kwargs).to_dict(), or {'skipped': reason} when the data are
    too few; returns the result (None when skipped)."""
    try:
        out = run(*args, **kwargs)
    except InsufficientDataError as exc:
        results[key] = {"skipped": str(exc)}
        return None
    results[key] = out.to_dict()
    return out


def _rows(dim: int, analysis: str, values: dict[str, float], errors: dict[str, float],
          theory: dict[str, float], quality: float, fixed: Iterable[str] = (),
          undetermined: Mapping[str, str] | None = None) -> list[dict]:
    """fits.csv rows: a parameter the data do not determine has no value or error (NaN) and
    its reason as the note."""
    fixed, undetermined = set(fixed), undetermined or {}
    return [{"dim": dim, "analysis": analysis, "parameter": k,
             "value": math.nan if k in undetermined else v,
             "error": math.nan if k in undetermined else errors.get(k, math.nan),
             "theory": theory.get(k, math.nan), "quality": quality,
             "note": ("fixed" if k in fixed else
                      not_determined(undetermined[k]) if k in undetermined else "")}
            for k, v in values.items()]


def _fmt(value: float | None, error: float | None = None, theory: float | None = None,
         undetermined: str = "") -> str:
    """'0.8431 +- 0.0004   (theory 0.84285)', or 'not determined (why)' in its place."""
    if undetermined or value is None or not math.isfinite(value):
        text = not_determined(undetermined or "no value")
    else:
        text = f"{value:.5g}"
        if error is not None and math.isfinite(error):
            text += f" +- {error:.2g}"
    if theory is not None and math.isfinite(theory):
        text += f"   (theory {theory:.5g})"
    return text


def analyze_table(df: pd.DataFrame, out_dir: str | Path, n_bootstrap: int = 50, seed: int = 0,
                  figures: bool = True, joint: bool = True,
                  formats: Sequence[str] = plots.FORMATS) -> dict[str, Any]:
    """Run the scaling analysis of a summary table and write its reports into out_dir.

    Per dimension in the table: the collapse quality at the paper's values; collapse fits of
    phi_J, alpha and each quantity's |Phi| exponent (and a joint T, S, omega fit when joint);
    the Bagnold viscosity fits and the jammed omega envelope. Analyses without enough data are
    recorded as skipped with the reason, and parameters the data do not determine as null
    with theirs ('undetermined'). Rows outside the physical domain are left out
    (``clean_table``) and counted under 'rows_left_out'. Returns the dict written to
    fits.json (plus 'files').
    """
    df = clean_table(df)
    quantities = _check_table(df)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dims = sorted(int(d) for d in pd.unique(df["dim"]))
    delta = table_delta(df)
    dynamics = table_dynamics(df)
    # the exponents of the data's dynamics (overdamped / drag: beta fitted from the data)
    exps = exponents(delta) if dynamics == "inertial" else table_exponents(df)
    result: dict[str, Any] = {
        "shearjam_version": __version__, "n_rows": len(df),
        "rows_left_out": df.attrs.get(DROPPED, {}), "dims": dims, "delta": delta,
        "dynamics": dynamics, "n_bootstrap": n_bootstrap, "seed": seed,
        "theory": {**exps.as_dict(), **derived_exponents(exps, dynamics),
                   "phi_J": {str(d): PHI_J[d] for d in dims if d in PHI_J}},
        "paper_collapse": {}, "collapse": {}, "viscosity": {}, "omega_envelope": {},
    }
    rows: list[dict] = []
    viscosity_fits: dict[int, Any] = {}
    omega_fits: dict[int, Any] = {}
    known = [d for d in dims if d in PHI_J]
    files: list[Path] = []
    if known:
        scaled = scale(df[df["dim"].isin(known)])
        atomic_write(out / "scaled.csv", lambda tmp: scaled.to_csv(tmp, index=False))
        files.append(out / "scaled.csv")

    for dim in dims:
        key = str(dim)
        paper = result["paper_collapse"][key] = {}
        fits = result["collapse"][key] = {}
        for q in quantities:
            if dim in PHI_J:
                _attempt(paper, q, collapse_quality, df, q, dim)
            fit = _attempt(fits, q, fit_collapse, df, q, dim, n_bootstrap=n_bootstrap, seed=seed)
            if fit is not None:
                rows += _rows(dim, f"collapse_{q}", fit.params, fit.errors, fit.theory,
                              fit.quality, fit.fixed, fit.undetermined)
        if joint and len(quantities) > 1:
            fit = _attempt(fits, "joint", fit_collapse, df, quantities, dim,
                           n_bootstrap=n_bootstrap, seed=seed)
            if fit is not None:
                rows += _rows(dim, "collapse_joint", fit.params, fit.errors, fit.theory,
                              fit.quality, fit.fixed, fit.undetermined)
        if dim not in PHI_J:
            reason = f"no paper phi_J for dim = {dim}"
            result["viscosity"][key] = result["omega_envelope"][key] = {"skipped": reason}
            continue
        if "S" in quantities:
            vf = _attempt(result["viscosity"], key, fit_viscosity, df, dim)
            if vf is not None:
                viscosity_fits[dim] = vf
                for name, m in vf.models.items():
                    rows += _rows(dim, f"viscosity_{name}", m.params, m.errors, m.theory,
                                  m.chi2_per_dof, m.fixed, m.undetermined)
        if "omega" in quantities:
            ef = _attempt(result["omega_envelope"], key, fit_omega_envelope, df, dim)
            if ef is not None:
                omega_fits[dim] = ef
                rows += _rows(dim, "omega_envelope", ef.fit.params, ef.fit.errors,
                              ef.fit.theory, ef.fit.chi2_per_dof, ef.fit.fixed,
                              ef.fit.undetermined)

    table = pd.DataFrame(rows, columns=["dim", "analysis", "parameter", "value", "error",
                                        "theory", "quality", "note"])
    atomic_write(out / "fits.csv", lambda tmp: table.to_csv(tmp, index=False))
    atomic_write_text(out / "summary.txt", _summary_text(result))
    files += [out / "fits.csv", out / "summary.txt"]
    if figures:
        data = df[df["dim"].isin(known)]
        if len(data):
            files += plots.plot_collapse(data, out, quantities=quantities, formats=formats)
            if "S" in quantities:
                files += plots.plot_viscosity(data, out, fit=viscosity_fits, formats=formats)
            if "omega" in quantities:
                files += plots.plot_omega(data, out, fit=omega_fits, formats=formats)
        files += plots.plot_raw(df, out, formats=formats)
    result["files"] = [str(f) for f in [*files, out / "fits.json"]]
    result = to_jsonable(result)
    atomic_write_text(out / "fits.json", json.dumps(result, indent=2, allow_nan=False))
    return result


def _summary_text(result: dict[str, Any]) -> str:
    """A short report: fitted phi_J and exponents against the theory, per dimension."""
    th = result["theory"]
    lines = [
        f"shearjam {result['shearjam_version']} scaling analysis: {result['n_rows']} rows, "
        f"dims {result['dims']}, Delta = {result['delta']:g}",
        "theory: " + ", ".join(f"{k} = {th[k]:.4g}" for k in
                               ("x_phi", "x_gamma", "y_phi", "y_gamma", "z_phi", "z_gamma",
                                "alpha")),
        f"        Bagnold viscosity ~ |Phi|^{th['bagnold_viscosity']:.3g}, "
        f"omega ~ Phi^{th['omega_jammed']:.3g} (jammed, rate -> 0)",
        "quality = Houdayer-Hartmann chi2 per degree of freedom (about 1 for a collapse within "
        "the errors)",
    ]
    if result.get("rows_left_out"):
        lines.append(dropped_text(result["rows_left_out"],
                                  result["n_rows"] + result["rows_left_out"]["total"]))
    lines.append("")
    for dim in map(str, result["dims"]):
        lines.append(f"D = {dim}")
        for q, entry in result["paper_collapse"].get(dim, {}).items():
            if "skipped" in entry:
                continue
            if entry.get("undetermined"):
                lines.append(f"  paper-value collapse of {q}: quality n/a "
                             f"({entry['undetermined']})")
            else:
                lines.append(f"  paper-value collapse of {q}: quality "
                             f"{_none_fmt(entry['quality'])} ({entry['n_overlap']} of "
                             f"{entry['n_points']} points overlapping)")
        for name, fit in result["collapse"][dim].items():
            if "skipped" in fit:
                lines.append(f"  collapse {name}: skipped ({fit['skipped']})")
                continue
            theory_quality = _quality_fmt(fit["quality_theory"],
                                          fit.get("quality_theory_undetermined", ""))
            lines.append(f"  collapse {name}: quality {_none_fmt(fit['quality'])} "
                         f"(paper values: {theory_quality}), "
                         f"{fit['n_overlap']} of {fit['n_points']} points overlapping, "
                         f"{fit['n_bootstrap']} bootstrap replicas")
            if fit["at_overlap_limit"]:
                lines.append(f"    {OVERLAP_LIMIT_NOTE}")
            if fit.get("undetermined"):
                lines.append("    not a meaningful fit: the data do not determine "
                             f"{', '.join(fit['undetermined'])}")
            for k, v in fit["params"].items():
                text = _fmt(v, _nan(fit["errors"].get(k)), _nan(fit["theory"].get(k)),
                            fit.get("undetermined", {}).get(k, ""))
                lines.append(f"    {k:8s} = {text}{' (fixed)' if k in fit['fixed'] else ''}")
        lines += _viscosity_lines(result["viscosity"].get(dim, {}), -th["bagnold_viscosity"])
        env = result["omega_envelope"].get(dim, {})
        if "skipped" in env:
            lines.append(f"  omega envelope: skipped ({env['skipped']})")
        elif env:
            z = _fmt(env["params"]["z_phi"], _nan(env["errors"]["z_phi"]), th["z_phi"],
                     env.get("undetermined", {}).get("z_phi", ""))
            lines.append(f"  omega envelope: z_phi = {z}, "
                         f"chi2/dof {_none_fmt(env['chi2_per_dof'])}")
        lines.append("")
    return "\n".join(lines)


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _none_fmt(value: float | None) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.3g}"


def _quality_fmt(value: float | None, undetermined: str) -> str:
    """A collapse quality, or 'n/a (why)' where the collapse has none."""
    return f"n/a ({undetermined})" if undetermined else _none_fmt(value)


def _viscosity_lines(entry: dict[str, Any], beta_theory: float) -> list[str]:
    if not entry:
        return []
    if "skipped" in entry:
        return [f"  viscosity: skipped ({entry['skipped']})"]
    m = entry["models"]
    power, inv, restricted = m["power"], m["inverse"], m["inverse_restricted"]

    def value(model: dict[str, Any], name: str, theory: float | None = None) -> str:
        return _fmt(model["params"][name], _nan(model["errors"][name]), theory,
                    model.get("undetermined", {}).get(name, ""))

    left = entry.get("left_out") or {}
    left_line = (["    left out, not on a plateau: " + "; ".join(
        f"phi = {phi:.5g} ({why})" for phi, why in zip(left["phi"], left["reason"], strict=True))]
        if left.get("phi") else [])
    return [
        f"  viscosity (Bagnold, {power['n_points']} phis): preferred model {entry['preferred']}",
        *left_line,
        f"    B |phi_J - phi|^-beta: beta = {value(power, 'beta', beta_theory)}, "
        f"phi_J = {value(power, 'phi_J')}, chi2/dof {_none_fmt(power['chi2_per_dof'])}",
        f"    beta fixed at {beta_theory:.3g}: chi2/dof "
        f"{_none_fmt(m['power_beta4']['chi2_per_dof'])}, "
        f"dAIC {entry['delta_aic']['power_beta4']:.3g}",
        f"    C/(phi_c - phi): phi_c = {value(inv, 'phi_c')}, "
        f"chi2/dof {_none_fmt(inv['chi2_per_dof'])}, dAIC {entry['delta_aic']['inverse']:.3g}",
        f"    C/(phi_c - phi) on phi < phi_c only ({restricted['n_points']} phis): "
        f"phi_c = {value(restricted, 'phi_c')}, p = {_none_fmt(restricted['p_value'])}"
        + ("" if entry["n_beyond_phi_c"] is None else
           f"; {entry['n_beyond_phi_c']} rows with finite viscosity at phi_c <= phi < phi_J"),
    ]
