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
import re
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
from shearjam.analysis.limits import (
    BETA_THEORY,
    bagnold_beta_by_size,
    local_rate_exponents,
    yield_and_friction,
)
from shearjam.analysis.plots import (
    bagnold_beta_figure,
    local_exponent_figure,
    save_figure,
    yield_friction_figure,
)
from shearjam.analysis.theory import PHI_J, exponents
from shearjam.jsonable import to_jsonable

#: Vagberg, Olsson & Teitel, PRE 93, 052902 (2016): Bagnold beta with a correction term
BETA_VOT = (5.0, 0.4)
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
    lines = [f"### {ds.title}", ""]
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
    lines += limit_figure_lines(ds, chosen, figdir, files, out)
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


def limit_figure_lines(ds: Any, chosen: tuple[float, float, str], figdir: Path,
                       files: list[Path], out: dict[str, Any]) -> list[str]:
    """The figures of the flow curves' limits at the chosen phi_J (``analysis.limits``): the
    local rate exponent of S against phi, S_Y and S/P against Phi, and the effective Bagnold
    exponent per system size; their numbers into ``out``."""
    dim, key = ds.dim, ds.key
    exps = exponents(ds.delta)
    pj, paper = chosen[0], PHI_J[dim]
    marks = {rf"$\phi_J$ = {paper:g} (paper)": paper}
    if pj != paper:
        marks[rf"$\phi_J$ = {pj:.5f} (held fixed above)"] = pj
    lines = ["Figures of the limits (the numbers are in `report.json` under this data set's "
             "`limits`):", ""]
    entry: dict[str, Any] = {}
    local = local_rate_exponents(ds.rows, "S")
    entry["local_rate_exponent_S"] = local.to_dict()
    if len(local.table):
        name = f"claims-{key}-local-exponent"
        refs = {"Bagnold, 2": 2.0,
                rf"critical $y_{{\dot\gamma}}$ = {exps.y_gamma:.3g}": exps.y_gamma,
                "yield stress, 0": 0.0}
        files += save_figure(local_exponent_figure(local, marks, refs), figdir, name, ("png",))
        t = local.table
        at = t[(t["phi"] - paper).abs() < 1e-6]
        lowest = at.sort_values("rate").head(1)
        where = ""
        if len(lowest):
            r = lowest.iloc[0]
            where = (f" At the paper's φ_J the slope between the lowest two rates "
                     f"({r['rate_lo']:.2g} .. {r['rate_hi']:.2g}) is "
                     f"{_fmt(r['slope'], r['err'], 2)}"
                     f" at N = {int(r['n'])} (theory {exps.y_gamma:.3g}).")
        lines += [f"[![local exponent](figures/{name}.png)](figures/{name}.png)", "",
                  "*d ln S / d ln γ̇ between neighbouring rates at each φ (seeds averaged), "
                  "against φ, per system size: 2 on the Bagnold branch, 0 on the yield-stress "
                  f"branch, y_γ = {exps.y_gamma:.3g} at φ_J in the theory. Slopes with errors "
                  "above 0.5 are not drawn.*" + where, ""]
    yf = yield_and_friction(ds.rows, pj, exps.y_phi)
    entry["yield_and_friction"] = yf.to_dict()
    if len(yf.yield_points) or len(yf.friction):
        name = f"claims-{key}-yield-friction"
        files += save_figure(yield_friction_figure(yf, {k: v for k, v in marks.items()
                                                        if v != pj}), figdir, name, ("png",))
        f = yf.fit
        fit_text = (f"S_Y ∝ Φ^{_fmt(f.exponent, f.error)} over {f.points} φ (theory "
                    f"{yf.theory:g})" if f.determined else f"S_Y not fitted: {f.reason}")
        lo = yf.friction[yf.friction["rate"] == yf.friction["rate"].min()]
        span = ""
        if len(lo):
            span = (f"; at the lowest rate, {lo['rate'].iloc[0]:.2g}, S/P runs from "
                    f"{lo['S_over_P'].iloc[0]:.3f} at Φ = {lo['Phi'].iloc[0]:+.4f} to "
                    f"{lo['S_over_P'].iloc[-1]:.3f} at Φ = {lo['Phi'].iloc[-1]:+.4f}")
        lines += [f"[![yield stress and S/P](figures/{name}.png)](figures/{name}.png)", "",
                  f"*(a) the yield stress S_Y, the lowest rate's S above φ_J where the next "
                  f"rate agrees within three errors (N = {yf.n}, φ_J = {pj:.5f}): {fit_text}. "
                  "(b) the stress ratio S/P against Φ at each rate (errors of S and P "
                  f"combined as independent, an upper bound){span}.*", ""]
    sizes = sorted(int(n) for n in pd.unique(ds.rows["n"]))
    if len(sizes) > 1:
        phis = {"paper": paper} if pj == paper else {"held fixed above": pj, "paper": paper}
        bb = bagnold_beta_by_size(ds.rows, dim, phis)
        entry["bagnold_beta_by_size"] = bb.to_dict()
        with_pairs = sorted(int(n) for n in pd.unique(bb.table["n"]))
        if len(with_pairs) > 1:
            name = f"claims-{key}-bagnold-beta-by-size"
            files += save_figure(bagnold_beta_figure(bb, BETA_THEORY, BETA_VOT), figdir, name,
                                 ("png",))
            parts = []
            for n in with_pairs:
                g = bb.table[(bb.table["n"] == n) & (bb.table["phi_J"] == pj)]
                near = g.sort_values("abs_phi").iloc[0]
                parts.append(f"N = {n}: {len(g)} pairs, nearest φ_J "
                             f"{_fmt(near['beta'], near['err'], 2)} at |Φ| = "
                             f"{near['abs_phi_lo']:.4f} .. {near['abs_phi_hi']:.4f}")
            lines += [f"[![Bagnold beta by size](figures/{name}.png)](figures/{name}.png)", "",
                      "*The effective Bagnold exponent −Δln(S/γ̇²)/Δln|Φ| between neighbouring "
                      "rate → 0 plateaus, per system size, with the φ_J held fixed above "
                      f"(filled) and the paper's (open); {'; '.join(parts)} (φ_J = {pj:.5f}; "
                      f"theory {BETA_THEORY:g}).*", ""]
    out["limits"] = entry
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


# --- the headline numbers, for pages that quote the report ----------------------------------------

def _data_set_label(key: str) -> str:
    """'inertial-delta1-D2-paper' -> 'D2', 'inertial-delta1.5-D2-paper' -> 'D2_delta1.5'."""
    m = re.match(r"inertial-delta([0-9.]+)-D(\d)-paper$", key)
    if not m:
        return key
    return f"D{m.group(2)}" + ("" if float(m.group(1)) == 1.0 else f"_delta{m.group(1)}")


def _get(d: Any, *path: Any) -> Any:
    for p in path:
        if d is None:
            return None
        d = d.get(p) if isinstance(d, dict) else (d[p] if isinstance(p, int) and
                                                    p < len(d) else None)
    return d


#: the |Phi| exponent a collapse of each quantity fits
_PHI_EXPONENT = {"T": "x_phi", "S": "y_phi", "omega": "z_phi"}


def _amplitude_ranges(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The amplitude ratios (measured / the paper's) of one size, per quantity: their
    range over the seeds at each rate (keyed by the rate, ``f"{rate:g}"``) and over all
    rates ("all")."""
    out: dict[str, Any] = {}
    for q in ("T", "S", "omega"):
        ratios: dict[str, list[float]] = {}
        for r in rows:
            if r["quantity"] == q:
                ratios.setdefault(f"{r['rate']:g}", []).append(r["ratio"])
        if ratios:
            every = [v for vs in ratios.values() for v in vs]
            out[q] = {rate: {"min": min(vs), "max": max(vs), "seeds": len(vs)}
                      for rate, vs in ratios.items()}
            out[q]["all"] = {"min": min(every), "max": max(every), "seeds": len(every)}
    return out


def _dataset_headline(ds: dict[str, Any], claim: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    value, err, source = claim["phi_j"]
    out["phi_j"] = {"value": value, "err": err, "source": source}
    budget = claim.get("budget", {})
    if "rows" in budget:
        out["budget"] = {r["parameter"]: {k.replace(" ", "_"): v for k, v in r.items()
                                          if k != "parameter"} for r in budget["rows"]}
        out["budget"]["error_scale"] = budget["error_scale"]
        out["budget"]["n_points"] = budget["n_points"]
        out["budget"]["missing"] = sorted(budget.get("missing", {}))
    out["branches"] = {k: {n: b[n] for n in ("exponent", "error", "distance", "theory",
                                             "points")}
                       for k, b in claim.get("branches", {}).items()}
    out["relations"] = {}
    for r in claim.get("relations", []):
        m = re.search(r"\((\d+)\)", r["name"])
        out["relations"][f"eq{m.group(1)}" if m else r["name"]] = {
            "difference": r["difference"], "error": r["error"], "holds": r["holds"],
            "identity": r["identity"]}
    by_size = ds.get("rate_exponents_by_size") or {}
    if not by_size and ds.get("rate_exponents_at_phi_j"):
        by_size = {"": ds["rate_exponents_at_phi_j"]}
    out["rate_exponents"] = {
        f"N{n}" if n else "all": {r["quantity"]: {
            "exponent": r["exponent"], "err": r["err"], "theory": r["theory"],
            "chi2_dof": r["chi2_per_dof"], "n_rates": r["n_rates"],
            "distance": (r["exponent"] - r["theory"]) / r["err"] if r["err"] else None,
            "hatano_distance": ((r["exponent"] - r["hatano"]) / r["err"]
                                if r["err"] and r.get("hatano") is not None else None)}
            for r in rows} for n, rows in by_size.items()}
    for window, name in (("paper window", "free_collapse"), ("all rates", "free_collapse_all")):
        out[name] = {}
        for e in ds.get("collapse", []):
            if e.get("window") == window and "fit" in e:
                q = e["quantity"]
                exp_key = _PHI_EXPONENT[q]
                fit_q, theory_q = e.get("quality_fit"), e.get("quality_theory")
                out[name][q] = {
                    "phi_exponent": e["fit"].get(exp_key),
                    "phi_exponent_err": e["errors"].get(exp_key),
                    "alpha": e["fit"].get("alpha"), "alpha_err": e["errors"].get("alpha"),
                    "phi_J": e["fit"].get("phi_J"), "phi_J_err": e["errors"].get("phi_J"),
                    "quality_fit": fit_q, "quality_theory": theory_q,
                    # how many times worse the theory's exponents collapse the same rows
                    "quality_ratio": theory_q / fit_q if fit_q and theory_q else None}
    out["fit_window"] = {}
    for e in ds.get("fit_window", []):
        param = _PHI_EXPONENT[e["quantity"]]
        if e.get(param) is None:
            continue
        out["fit_window"].setdefault(e["window"], {}).setdefault(f"{e['limit']:g}", {})[
            e["quantity"]] = {"value": e[param], "err": e.get(f"{param}_err"),
                              "rows": e["rows"]}
    amps = ds.get("amplitudes_by_size") or ({"": ds["amplitudes"]} if ds.get("amplitudes")
                                            else {})
    out["amplitudes_lowest_rate"] = {}
    for n, rows in amps.items():
        per: dict[str, Any] = {}
        for q in ("T", "S", "omega"):
            qs = [r for r in rows if r["quantity"] == q]
            if qs:
                low = min(r["rate"] for r in qs)
                at = [r for r in qs if r["rate"] == low]
                per[q] = {"rate": low, "ratio": at[0]["ratio"],
                          "ratio_err": at[0]["err"] / at[0]["paper"], "seeds": len(at)}
        out["amplitudes_lowest_rate"][f"N{n}" if n else "all"] = per
    out["amplitude_ranges"] = {f"N{n}" if n else "all": _amplitude_ranges(rows)
                               for n, rows in amps.items()}
    models = _get(ds, "bagnold", "models") or {}
    bag: dict[str, Any] = {}
    for name, short in (("power_phi_J_fixed", "fixed_phi_j"), ("power", "free"),
                        ("power_beta4", "beta4"), ("power_corrected", "corrected")):
        m = models.get(name)
        if m:
            bag[short] = {"beta": m["params"].get("beta"), "beta_err": m["errors"].get("beta"),
                          "phi_J": m["params"].get("phi_J"),
                          "phi_J_err": m["errors"].get("phi_J"),
                          "chi2_dof": m["chi2_per_dof"], "n_points": m["n_points"]}
    window = _get(ds, "bagnold", "distance_window") or {}
    if window.get("abs_phi_max"):
        bag["window"] = {f"{a:.4g}": {"beta": b, "err": e, "n": n, "chi2_dof": c}
                         for a, n, b, e, c in zip(window["abs_phi_max"], window["n"],
                                                  window["beta"], window["err"],
                                                  window["chi2_dof"], strict=True)}
    out["bagnold"] = bag
    f2b = ds.get("fig2b")
    if f2b:
        out["fig2b"] = {"phi_c": f2b["phi_c"], "phi_J": f2b["phi_J"],
                        "inverse_chi2_dof": _get(f2b, "inverse", "chi2_per_dof"),
                        "inverse_points": _get(f2b, "inverse", "n_points"),
                        "power_chi2_dof": f2b["power"]["chi2_per_dof"],
                        "power_points": f2b["power"]["n_points"],
                        "plateaus_beyond_phi_c": f2b["n_beyond_phi_c"],
                        "rows_beyond_phi_c": f2b["rows_beyond_phi_c"]}
    env = ds.get("omega_envelope") or {}
    if "params" in env:
        out["omega_envelope"] = {"z_phi": env["params"].get("z_phi"),
                                 "z_phi_err": env["errors"].get("z_phi"),
                                 "chi2_dof": env["chi2_per_dof"], "n_points": env["n_points"]}
    limits = claim.get("limits", {})
    bb = _get(limits, "bagnold_beta_by_size", "table")
    if bb:
        out["beta_eff"] = {}
        for r in bb:
            key = f"N{r['n']}_{r['phi_j_label'].replace(' ', '_')}"
            out["beta_eff"].setdefault(key, []).append(
                {"abs_phi_lo": r["abs_phi_lo"], "abs_phi_hi": r["abs_phi_hi"],
                 "beta": r["beta"], "err": r["err"]})
    local = _get(limits, "local_rate_exponent_S", "table") or []
    paper = PHI_J.get(int(ds.get("dim", 0) or 0))
    out["local_S_slope_at_paper_phi_j"] = {}
    for r in sorted(local, key=lambda r: r["rate"]):
        if paper is not None and abs(r["phi"] - paper) < 1e-6:
            out["local_S_slope_at_paper_phi_j"].setdefault(f"N{r['n']}", []).append(
                {"rate_lo": r["rate_lo"], "rate_hi": r["rate_hi"], "slope": r["slope"],
                 "err": r["err"]})
    return out


def headline(numbers: dict[str, Any]) -> dict[str, Any]:
    """The numbers a page quotes from the report, under short stable keys: per data set of
    the paper's model (``D2``, ``D3``, ``D4``, ``D2_delta1.5``) the phi_J held fixed, the
    budget (value, stat, sys, total, distance per exponent), the branches, the relations
    (``eq8`` .. ``eq13``), the rate exponents at phi_J per size, the free collapse (the
    paper's window and all rates), the fit-window study, the amplitudes at the lowest rate
    and their ranges per rate, the Bagnold fits and Fig. 2(b); and per ``shearjam jam``
    study its phi_J(inf) and nu. Built from ``numbers`` (report.json) alone."""
    out: dict[str, Any] = {"paper_phi_j": {f"D{d}": v for d, v in PHI_J.items()}}
    claims = numbers.get("claims", {})
    for key, claim in claims.items():
        if key == "jamming" or "phi_j" not in claim:
            continue
        ds = dict(numbers.get("datasets", {}).get(key, {}))
        m = re.search(r"-D(\d)-", key)
        ds["dim"] = int(m.group(1)) if m else None
        out[_data_set_label(key)] = _dataset_headline(ds, claim)
    out["jamming"] = {}
    for key, j in claims.get("jamming", {}).items():
        mf, wf = j["mean_fit"], j["width_fit"]
        lit = j.get("literature") or [None, None, None]
        out["jamming"][key] = {"phi_inf": mf.get("value"), "phi_inf_err": mf.get("value_err"),
                               "nu": mf.get("nu"), "nu_err": mf.get("nu_err"),
                               "nu_width": wf.get("nu"), "nu_width_err": wf.get("nu_err"),
                               "packings": sum(s["packings"] for s in j["sizes"]),
                               "n_min": min(s["n"] for s in j["sizes"]),
                               "n_max": max(s["n"] for s in j["sizes"]),
                               "literature": lit[0], "literature_err": lit[1],
                               "literature_distance": j.get("literature_distance")}
    fr = numbers.get("datasets", {}).get("friction-D2", {}).get("friction_phi_j", [])
    if fr:
        out["friction"] = {}
        for r in sorted(fr, key=lambda r: r["rate"]):
            key = f"mu{r['mu']:g}_N{r['n']}"
            if key not in out["friction"] and r.get("phi_J") is not None:
                out["friction"][key] = {"phi_J": r["phi_J"], "resolution": r["resolution"],
                                        "rate": r["rate"]}
    for key, ds in numbers.get("datasets", {}).items():
        if key.startswith("overdamped") and "newtonian" in ds:
            models = ds["newtonian"].get("models", {})
            od: dict[str, Any] = {}
            for name, m in models.items():
                od[name.replace(", ", "_").replace(" = ", "_").replace(" ", "_")] = {
                    "beta": _get(m, "params", "beta"), "beta_err": _get(m, "errors", "beta"),
                    "phi_J": _get(m, "params", "phi_J"),
                    "phi_J_err": _get(m, "errors", "phi_J"), "chi2_dof": m.get("chi2_per_dof")}
            for c in ds.get("collapse", []):
                if c.get("fit") == "y_Φ = Δ":
                    od["collapse_y_phi_delta"] = {k: c.get(k) for k in (
                        "phi_J", "phi_J_err", "beta", "beta_err", "quality")}
            out["overdamped"] = od
    return to_jsonable(out)
