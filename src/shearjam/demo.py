"""The main job: a reduced 2D campaign that ends in the scaling collapse and the fits.

``run_demo(out)`` sweeps the ``demo`` campaign (``shearjam/examples/demo.toml``) into
``out/demo.store``
(finished points are kept, so a rerun only does what is missing), analyses the summary table
(collapse with the paper's values, fitted phi_J and exponents, viscosity and omega fits) into
``out/analysis`` and returns a short text that compares the fits with the theory.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from shearjam._files import atomic_write_text
from shearjam.analysis.collapse import OVERLAP_LIMIT_NOTE, fit_collapse, not_determined
from shearjam.analysis.fits import analyze_table
from shearjam.analysis.report import PAPER_WINDOW
from shearjam.analysis.theory import PHI_J, exponents
from shearjam.campaign.spec import Campaign, example_path, load_campaign, loads_campaign
from shearjam.campaign.store import Store
from shearjam.campaign.sweep import run_campaign
from shearjam.errors import ConfigError

#: A tiny grid for a check in seconds: same shape as the demo, high rates, N = 128.
QUICK_CAMPAIGN = """
name = "demo-quick"
[grid]
dims = [2]
phi = [0.80, 0.82, 0.86, 0.88]
rates = [1e-3, 3e-3, 1e-2]
[n]
default = 128
[strain]
equil = 0.3
equil_min_time = 20.0
measure = 0.5
min_time = 50.0
"""


def demo_campaign(quick: bool = False) -> Campaign:
    return loads_campaign(QUICK_CAMPAIGN) if quick else load_campaign(example_path("demo"))


def run_demo(out: str | Path = "demo-output", workers: int | None = None, quick: bool = False,
             progress: bool | str = True, n_bootstrap: int = 50) -> tuple[str, dict[str, Any]]:
    """Sweep, analyse, plot; returns (summary text, fits dict). Files go under ``out``."""
    out = Path(out)
    campaign = demo_campaign(quick)
    store = Store(out / f"{campaign.name}.store")
    report = run_campaign(campaign, store, workers=workers, progress=progress)
    table = store.table()
    fits = analyze_table(table, out / "analysis", n_bootstrap=n_bootstrap)
    fits["paper_window"] = paper_window_fit(table, n_bootstrap)
    text = summary_text(campaign, report, fits, out)
    atomic_write_text(out / "analysis" / "demo_summary.txt", text)
    return text, fits


#: the least a window fit needs: rates per phi, and the factor they span (a collapse of two or
#: three rates within a factor of a few fits the noise: the 40-point demo's two window rates
#: gave y_phi = -1.0 +- 1.4, three within a factor 3.3 y_phi = 0.0 +- 0.6, theory 1)
WINDOW_MIN_RATES = 3
WINDOW_MIN_SPAN = 10.0


def paper_window_fit(table: Any, n_bootstrap: int) -> dict[str, Any]:
    """The joint T, S, omega collapse fit of the rows in the paper's rate window only (the
    paper's own argument: its exponents show at low rates); {'skipped': why} without enough
    rows there, or with fewer than ``WINDOW_MIN_RATES`` rates spanning ``WINDOW_MIN_SPAN``."""
    rows = table[(table["dim"] == 2) & (table["rate"] <= PAPER_RATES[1] * (1 + 1e-9))]
    if len(rows) == 0:
        return {"skipped": f"no points at rates <= {PAPER_RATES[1]:g}", "rows": 0}
    rates = sorted(set(rows["rate"]))
    if len(rates) < WINDOW_MIN_RATES or rates[-1] / rates[0] < WINDOW_MIN_SPAN:
        listed = ", ".join(f"{r:g}" for r in rates)
        return {"skipped": f"not fitted: its {len(rates)} rates ({listed}) span a factor "
                           f"{rates[-1] / rates[0]:.2g}; the exponents need at least "
                           f"{WINDOW_MIN_RATES} rates over a factor {WINDOW_MIN_SPAN:g} (a "
                           f"narrower set fits the noise); the validation report fits this "
                           f"window down to 5e-7", "rows": len(rows)}
    try:
        fit = fit_collapse(rows, ("T", "S", "omega"), dim=2, n_bootstrap=n_bootstrap)
    except ConfigError as exc:  # InsufficientDataError included
        return {"skipped": str(exc), "rows": len(rows)}
    return {**fit.to_dict(), "rows": len(rows)}


def _pm(value: Any, err: Any, undetermined: str = "") -> str:
    if undetermined:
        return not_determined(undetermined)
    if not isinstance(value, int | float) or not math.isfinite(value):
        return "n/a"
    if isinstance(err, int | float) and math.isfinite(err):
        return f"{value:.4g} +- {err:.2g}"
    return f"{value:.4g}"


def summary_text(campaign: Campaign, report: Any, fits: dict[str, Any], out: Path) -> str:
    exps = exponents(1.0)
    lines = [f"shearjam demo: campaign '{campaign.name}', {report.total} state points "
             f"({len(report.completed)} run now, {report.already_done} already in the store, "
             f"{len(report.failed)} failed)"]
    joint = fits.get("collapse", {}).get("2", {}).get("joint", {})
    lines += _fit_lines("joint T, S, omega collapse fit, all rates", joint, exps)
    if "paper_window" in fits:
        lines += _fit_lines(f"the same fit, rates in the paper's window only "
                            f"({fits['paper_window'].get('rows', 0)} points)",
                            fits["paper_window"], exps)
    visc = fits.get("viscosity", {}).get("2", {})
    if "preferred" in visc:
        lines.append(f"Bagnold viscosity: preferred model '{visc['preferred']}'")
    lines += regime_text([c.rate for c in campaign.points() if c.dim == 2])
    lines.append(f"figures, fits.json/fits.csv and summary.txt: {out / 'analysis'}")
    return "\n".join(lines)


def _fit_lines(title: str, joint: dict[str, Any], exps: Any) -> list[str]:
    if "params" not in joint:
        return [f"{title}: {joint.get('skipped', 'not available')}"]
    p, e, why = joint["params"], joint["errors"], joint.get("undetermined", {})

    def value(key: str) -> str:
        return _pm(p.get(key), e.get(key), why.get(key, ""))

    lines = [f"{title}:"]
    if why:
        lines.append(f"  not a meaningful fit: the data do not determine {', '.join(why)}")
    lines += [f"  phi_J = {value('phi_J')}   (paper: {PHI_J[2]})",
              f"  alpha = x_Phi/x_gamma = {value('alpha')}   (theory: {exps.alpha:g})"]
    for key, theory in (("x_phi", exps.x_phi), ("y_phi", exps.y_phi), ("z_phi", exps.z_phi)):
        if key in p:
            lines.append(f"  {key} = {value(key)}   (theory: {theory:g})")
    if "quality" in joint and "quality_theory" in joint:
        paper_why = joint.get("quality_theory_undetermined", "")
        paper = f"n/a ({paper_why})" if paper_why else _pm(joint["quality_theory"], None)
        lines.append(f"  collapse quality (chi2 per dof): free fit "
                     f"{_pm(joint['quality'], None)}, paper's values {paper}")
    if joint.get("at_overlap_limit"):
        lines.append(f"  {OVERLAP_LIMIT_NOTE}")
    return lines


#: the paper's shear-rate window in 2D and 3D, and the rate above which it says the fits give
#: Hatano's exponents (x_Phi = 2.5, x_gamma = 1.3, y_Phi = 1.2, y_gamma = 0.57) instead
PAPER_RATES = PAPER_WINDOW[2]
HATANO_RATE = 1e-4


def regime_text(rates: list[float]) -> list[str]:
    """What the rates of the data imply for the fitted exponents (the paper's own argument)."""
    if not rates:
        return []
    lo, hi = min(rates), max(rates)
    above = sum(r > PAPER_RATES[1] for r in rates) / len(rates)
    text = [f"regime: rates {lo:.3g} .. {hi:.3g}; the paper's window is "
            f"{PAPER_RATES[0]:g} .. {PAPER_RATES[1]:g}"]
    if above > 0:
        text.append(
            f"  {above:.0%} of the points lie above it: at rates above about {HATANO_RATE:g} "
            "the paper expects fits near Hatano's exponents (x_Phi = 2.5, y_Phi = 1.2) rather "
            "than its own (3, 1), and the collapse with the paper's values to be poor; this "
            "says where the data are, not that the code or the paper is wrong.")
    text.append("  the paper's regime at N = 1000 down to lower rates, with the fit-window study, "
                "N = 4000 at phi_J (mean slopes near the paper's, though one power law does not "
                "fit all seven rates), and the exponents with total errors at an independent "
                "phi_J: the validation report (docs/report/report.md, rebuilt by `shearjam "
                "report`)")
    return text
