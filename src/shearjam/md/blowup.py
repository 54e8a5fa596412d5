"""When a run has blown up, and what to tell its user: the bound on the temperature that the
step loops of every backend test (``integrator.blow_up_status``), and the error each backend
raises for an ``integrator.STATUS_*`` code (naming the likely cause: dt and k, or the mixture).
"""

from __future__ import annotations

from shearjam.config import RunConfig
from shearjam.errors import BlowUpError
from shearjam.md import integrator as itg
from shearjam.md.contact import law_for


def temperature_bound(cfg: RunConfig) -> float:
    """T above which the run is declared blown up: kinetic energy per particle far above the
    work F_el(d) d of the contact law over a complete overlap d = d_max (k d^(Delta+1)) and
    the shear energy (rate L)^2."""
    law = law_for(cfg)
    dmax = max(cfg.diameters)
    return 100.0 * (law.elastic_force(law.params(cfg), dmax) * dmax / cfg.mass
                    + (cfg.rate * cfg.box_length) ** 2)


BLOWUP_CAUSES = {
    itg.STATUS_NONFINITE: "a non-finite temperature or dissipation (NaN/inf)",
    itg.STATUS_OVERLAP: f"an overlap above {itg.MAX_OVERLAP_RATIO} of the contact distance",
    itg.STATUS_HOT: "a runaway granular temperature",
}


#: a diameter ratio above which a blow-up is blamed on the mixture, not on dt and k
MAX_SANE_DIAMETER_RATIO = 10.0


def blowup_error(cfg: RunConfig, status: int, step: int) -> BlowUpError:
    """The error of a run that blew up at ``step`` with ``integrator.STATUS_*`` ``status``
    (every backend raises it)."""
    spread = max(cfg.diameters) / min(cfg.diameters)
    if spread > MAX_SANE_DIAMETER_RATIO:  # dt and k are not what to change then
        cause = (f"the mixture's diameters span a factor {spread:.3g} (diameters "
                 f"{', '.join(f'{d:g}' for d in cfg.diameters)}): overlaps and forces of "
                 "such sizes are far outside what one time step resolves; use diameters "
                 f"within a factor of {MAX_SANE_DIAMETER_RATIO:g}")
    else:
        cause = (f"the time step dt = {cfg.dt} is too large for the contact stiffness "
                 f"k = {cfg.k} (contact time ~ pi sqrt(m/2k)); lower dt or k")
    return BlowUpError(f"the run blew up at step {step} (strain "
                       f"{cfg.rate * cfg.dt * step:.4g}): {BLOWUP_CAUSES[status]}. Likely "
                       f"cause: {cause}")
