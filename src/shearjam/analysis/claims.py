"""The report's section "What the data can claim": the paper's model tested at a jamming point
fixed before the collapse, with total errors.

For each data set of the paper's model (``report.DataSet.paper_model``) it gives

1. the phi_J estimates that do not come from the collapse: the isotropic jamming point of its
   mixture (``shearjam jam`` studies, ``analysis.jamming``), and the paper's value;
2. the joint T + S collapse at the chosen phi_J as value +- stat +- sys (``analysis.budget``),
   and the exponents against the phi_J they were fitted with (a figure);
3. the limiting branches at the same phi_J and the paper's six relations on them
   (``analysis.branches``), and phi_J from the rattler-free contact number where the rows
   have it.

The phi_J of the budget is the isotropic one where a study of the data set's mixture and
dimension determines phi_J(inf); otherwise the paper's, whose error is unknown, so that the
phi_J systematic is then not evaluated and the totals are lower bounds (the table says so).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from shearjam.analysis.branches import fit_branches, fit_contact_number, relations_table
from shearjam.analysis.budget import (
    exponent_budget,
    phi_j_scan,
    plot_phi_j_scan,
    seed_error_scale,
)
from shearjam.analysis.jamming import JamAnalysis, analyze_jamming, plot_jamming
from shearjam.analysis.theory import PHI_J, exponents
from shearjam.jsonable import to_jsonable

#: the report's mixture string of the paper's mixture, and its label in a jam table
_PAPER_MIXTURE = "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25"


def jam_studies(folder: Path, n_bootstrap: int = 200) -> list[tuple[str, JamAnalysis]]:
    """(table stem, analysis) of every packing table ``folder/*.csv`` (``shearjam jam``)."""
    out = []
    for path in sorted(Path(folder).glob("*.csv")):
        table = pd.read_csv(path)
        if len(table):
            out += [(path.stem, a) for a in analyze_jamming(table, n_bootstrap=n_bootstrap)]
    return out


def _isotropic(studies: list[tuple[str, JamAnalysis]], dim: int
               ) -> tuple[float, float, str] | None:
    for stem, a in studies:
        if a.dim == dim and a.mixture == _PAPER_MIXTURE and a.mean_fit.determined:
            sizes = a.stats["n"]
            return (a.mean_fit.value, a.mean_fit.value_err,
                    f"isotropic jamming, `{stem}`, N = {int(sizes.min())} .. "
                    f"{int(sizes.max())} extrapolated to N → ∞")
    return None


def _fmt(value: float, err: float | None = None, digits: int = 3) -> str:
    if value is None or not math.isfinite(value):
        return "not determined"
    if err is None or not math.isfinite(err):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ± {err:.{digits}f}"


def jam_lines(studies: list[tuple[str, JamAnalysis]], figdir: Path, files: list[Path],
              entry: dict[str, Any]) -> list[str]:
    """The isotropic jamming points: one table row per study, and its figure."""
    lines = ["### Isotropic jamming points", "",
             "From `shearjam jam` (docs/jamming.md): per packing the compress-decompress "
             "protocol of O'Hern et al. (2003); per study the finite-size extrapolation of "
             "the mean, and ν from the width. Errors: bootstrap over packings.", "",
             "| study | D | mixture | N | packings | φ_J(∞) | ν (mean) | ν (width) | "
             "literature |", "|---|---|---|---|---|---|---|---|---|"]
    entry["jamming"] = {}
    for stem, a in studies:
        m, w = a.mean_fit, a.width_fit
        lit = "—"
        if a.literature is not None:
            value, err, source = a.literature
            dist = a.literature_distance()
            lit = (f"{value:g}{f' ± {err:g}' if err else ''} ({source})"
                   + (f", {dist:+.1f} σ" if dist is not None else ""))
        sizes = a.stats["n"]
        lines.append(f"| `{stem}` | {a.dim} | {a.mixture} | {int(sizes.min())} .. "
                     f"{int(sizes.max())} | {int(a.stats['packings'].sum())} | "
                     f"{_fmt(m.value, m.value_err, 4) if m.determined else 'not determined'}"
                     f" | {_fmt(m.nu, m.nu_err, 2) if m.determined else 'not determined'} | "
                     f"{_fmt(w.nu, w.nu_err, 2) if w.determined else 'not determined'} | "
                     f"{lit} |")
        why = [f"{f.quantity}: {f.reason}" for f in (m, w) if not f.determined]
        if why:
            lines.append(f"| | | | | | {'; '.join(why)} | | | |")
        name = f"jamming-{stem}-D{a.dim}"
        files += plot_jamming(a, figdir / name)
        entry["jamming"][f"{stem}-D{a.dim}"] = a.to_dict()
    lines.append("")
    for stem, a in studies:
        lines.append(f"[![{stem}](figures/jamming-{stem}-D{a.dim}.png){{ width=\"48%\" }}]"
                     f"(figures/jamming-{stem}-D{a.dim}.png)")
    lines.append("")
    return lines


def dataset_lines(ds: Any, studies: list[tuple[str, JamAnalysis]], window_rates: tuple[float,
                  float], figdir: Path, files: list[Path], entry: dict[str, Any],
                  n_bootstrap: int, seed: int) -> list[str]:
    """Budget, phi_J scan, branches and relations of one data set of the paper's model;
    window_rates: the paper's rate window of its dimension (the budget's rows)."""
    dim = ds.dim
    exps = exponents(ds.delta)
    theory = {"alpha": exps.alpha, "x_phi": exps.x_phi, "y_phi": exps.y_phi,
              "x_gamma": exps.x_gamma, "y_gamma": exps.y_gamma}
    lo, hi = window_rates
    window = ds.rows[(ds.rows["rate"] >= lo * (1 - 1e-9)) & (ds.rows["rate"] <= hi * (1 + 1e-9))]
    iso = _isotropic(studies, dim)
    paper = (PHI_J[dim], 0.0, "the paper's value (no error given)")
    chosen = iso or paper
    key = ds.key
    lines = [f"### {key}", ""]
    out: dict[str, Any] = {"phi_j": list(chosen)}
    lines.append(f"φ_J held fixed at {chosen[0]:.5f}"
                 + (f" ± {chosen[1]:.5f}" if chosen[1] else "") + f" ({chosen[2]}); the "
                 f"paper's value is {PHI_J[dim]:g}.")
    lines.append("")
    scale = seed_error_scale(window)
    try:
        budget = exponent_budget(window, dim, chosen, theory, error_scale=scale,
                                 n_bootstrap=n_bootstrap, seed=seed)
    except Exception as exc:  # a data set too small for the collapse: said, not fitted
        lines += [f"Joint T + S collapse at this φ_J: not determined ({exc}).", ""]
        out["budget"] = {"error": str(exc)}
    else:
        lines += ["Joint T + S collapse in the paper's rate window, value ± stat ± sys "
                  "(systematic shifts per source; distance from the theory in total "
                  "errors):", "", budget.markdown(), ""]
        out["budget"] = budget.to_dict()
    marks = {"paper": (PHI_J[dim], 0.0)}
    if iso:
        marks["isotropic"] = (iso[0], iso[1])
    centre = chosen[0]
    scan = phi_j_scan(window[window["n"] == window["n"].min()], dim,
                      [centre + d for d in (-0.002, -0.001, -0.0005, 0.0, 0.0005, 0.001,
                                            0.002)], n_bootstrap=min(10, n_bootstrap),
                      seed=seed)
    name = f"claims-{key}-phi_j_scan"
    files += plot_phi_j_scan(scan, theory, figdir / name, marks)
    out["phi_j_scan"] = to_jsonable(scan.to_dict(orient="records"))
    lines += [f"[![exponents against phi_J](figures/{name}.png)](figures/{name}.png)", "",
              "*The joint collapse's exponents against the φ_J held fixed; dashed: the theory; "
              "bands: the φ_J estimates.*", ""]
    ref_n = int(ds.rows["n"].min())
    rows = ds.rows[ds.rows["n"] == ref_n]
    fits = fit_branches(rows, chosen[0], exps)
    lines += [f"Limiting branches at the same φ_J (N = {ref_n}; each on the φ whose two lowest "
              "rates agree):", "", "| branch | exponent | theory | points | distance |",
              "|---|---|---|---|---|"]
    for f in fits.values():
        dist = f.distance
        value = _fmt(f.exponent, f.error) if f.determined else f"not determined: {f.reason}"
        lines.append(f"| {f.name} | {value} | {f.theory:.3f} | {f.points} | "
                     f"{'n/a' if dist is None else f'{dist:+.1f} σ'} |")
    lines += ["", "The paper's six relations on these branches (left − right; the first three "
              "follow from ω = γ̇S/(nT) alone, the last three are the physics):", "",
              "| relation | equation | left − right | holds (3 σ) |", "|---|---|---|---|"]
    relations = relations_table(fits, ds.delta)
    for r in relations:
        verdict = {True: "yes", False: "**no**", None: "n/a"}[r.holds]
        value = r.missing if r.missing else f"{r.difference:+.3f} ± {r.error:.3f}"
        lines.append(f"| {r.name} | {r.equation} | {value} | {verdict} |")
    lines.append("")
    contacts = {}
    for n, group in ds.rows.groupby("n"):
        contacts[int(n)] = fit_contact_number(group, dim)
    lines += ["A second φ_J from the flow data: the rattler-free coordination number at each "
              "φ's lowest rate, Z_nr − 2D = c (φ − φ_J)^(1/2) on the jammed side:", ""]
    lines += [f"- N = {n}: {c.text()}" for n, c in contacts.items()]
    lines.append("")
    out["contact_number"] = {str(n): c.to_dict() for n, c in contacts.items()}
    out["branches"] = {k: f.to_dict() for k, f in fits.items()}
    out["relations"] = [r.to_dict() for r in relations]
    entry[key] = out
    return lines


def claims_job(datasets: list[Any], jam_dir: Path | None,
               windows: dict[int, tuple[float, float]], figdir: Path, n_bootstrap: int,
               seed: int) -> tuple[list[str], dict[str, Any], list[Path]]:
    """The section (lines, numbers, files) for ``report.build_report``: datasets, the data
    sets of the paper's model; jam_dir, the folder of packing tables; windows, the paper's
    rate window per dimension."""
    entry: dict[str, Any] = {}
    files: list[Path] = []
    studies = jam_studies(jam_dir) if jam_dir is not None and Path(jam_dir).is_dir() else []
    lines = ["## What the data can claim", "",
             "The collapse fits of the sections below choose φ_J themselves. Here φ_J is fixed "
             "beforehand, from the isotropic jamming point of the same mixture where a study "
             "determines it, else at the paper's value; the exponents carry statistical and "
             "systematic errors, and the limiting branches share that φ_J.", ""]
    if studies:
        lines += jam_lines(studies, figdir, files, entry)
    for ds in datasets:
        lines += dataset_lines(ds, studies, windows[ds.dim], figdir, files, entry,
                               n_bootstrap, seed)
    return lines, entry, files
