"""Campaigns: a grid of state points described in one TOML file.

A campaign file looks like this (every key is optional unless marked *required*)::

    name = "paper"                 # required; letters, digits, '.', '_', '-'
    description = "free text"

    [grid]
    dims = [2, 3]                  # required: dimensions D (2, 3 or 4)
    # volume fractions, EITHER absolute ...
    [grid.phi]                     # a table D -> list, or one plain list used for every D
    2 = [0.80, 0.82, 0.8428, 0.86]
    3 = [0.62, 0.643, 0.6443, 0.66]
    # ... OR relative to the dimension's jamming point, phi = phi_J + Phi:
    #   Phi = [-0.04, -0.02, 0.0, 0.02]        (a plain list or a table D -> list)
    #   phi_J = { 2 = 0.8428 }                  (optional; default shearjam.model.PHI_J)
    rates = [5e-7, 5e-6, 5e-5]     # required: shear rates, a plain list or a table D -> list
    replicas = 1                   # independent seeds seed_offset .. seed_offset + replicas - 1
    seed_offset = 0
    mu = [0.0, 0.1, 1.0]           # friction coefficients: each point of the grid for each,
                                   # with [engine]'s contact_law if it has friction, else
                                   # "frictional" (then mu is not in [engine])

    [n]                            # particle number N of each state point
    default = 2000                 # required
    near_jamming = 4000            # N where |phi - phi_J| <= near_window (default: default)
    near_window = 0.002

    [strain]                       # per point: equil_strain = max(equil, equil_min_time * rate),
    equil = 1.0                    #            strain = max(measure, min_time * rate)
    equil_min_time = 200.0         # (the defaults are those of RunConfig)
    measure = 2.0
    min_time = 500.0

    [engine]                       # any other RunConfig field, the same for every point,
    delta = 1.0                    # and the EngineSettings (skin, near_skin, max_records,
    dt = 0.05                      # threads, backend): speed only, not in the points' ids

Every value in ``[n]`` and ``[strain]`` may also be a table D -> value (``near_jamming =
{ 2 = 4000, 3 = 4000, 4 = 2000 }``). Keys of a D-table must be dimensions listed in
``grid.dims``, and every listed dimension needs an entry. Unknown keys, wrong types, NaN or
infinite numbers, empty lists, duplicates and out-of-range values raise ``ConfigError``
naming the key path (``grid.rates[2][1]`` is item 1 of the D = 2 list) while loading: every
``RunConfig`` of the grid is built and validated before any work starts.

A point is identified by ``point_id(config)``, a short hash of the canonical JSON of every
field of ``config.to_dict()`` (defaults written out) and the id schema ``ID_SCHEMA``, so the
same physics always has the same id whatever campaign lists it, and two configurations with
different physics never share one, whatever the defaults of a later version.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from shearjam import model
from shearjam.config import ENGINE_FIELDS, EngineSettings, RunConfig, check_real, split_settings
from shearjam.errors import ConfigError
from shearjam.model import PHI_J

#: Fields of RunConfig set by the grid rules, hence not allowed in ``[engine]``.
GRID_FIELDS = ("dim", "n", "phi", "rate", "seed", "equil_strain", "strain")

MAX_REPLICAS = 1000
MAX_POINTS = 100_000

_TOP_KEYS = {"name", "description", "grid", "n", "strain", "engine"}
_GRID_KEYS = {"dims", "phi", "Phi", "phi_J", "rates", "replicas", "seed_offset", "mu"}
_N_KEYS = {"default", "near_jamming", "near_window"}
_STRAIN_DEFAULTS = {"equil": 1.0, "equil_min_time": 200.0, "measure": 2.0, "min_time": 500.0}
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


# -- identities ---------------------------------------------------------------------------
#: Version of the identity scheme, hashed into every id. 1 (shearjam 0.1) left out fields at
#: their then-current defaults and hashed the engine settings; 2 hashes every physics field.
ID_SCHEMA = 2

#: RunConfig fields added after id schema 2, each with the value that reproduces the physics
#: from before it existed. Only at exactly that value is a field left out of the hash, so old
#: ids stay valid when a field is added, and a later change of its default cannot alias.
#: Frozen: an entry is never edited once released.
ADDED_FIELDS: dict[str, Any] = {
    # issue 10: the equations of motion; "inertial" (no bath) is the physics before them
    "dynamics": "inertial",
    "zeta": 1.0,
    # issue 10 part 2: friction; the frictionless law is the physics before it (mu, kt,
    # eta_t have no effect there and must stay at these values)
    "contact_law": "power_law",
    "mu": 0.5,
    "kt": 0.5,
    "eta_t": 0.5,
    # issue 36: the sliding rule; the spring alone carrying the Coulomb force is the rule
    # before it
    "slide_rule": "spring",
}


def canonical_json(config: RunConfig | Mapping[str, Any]) -> str:
    """Canonical JSON of a configuration's physics: every RunConfig field, defaults written
    out, and the id schema; sorted keys, no spaces, floats as repr.

    A mapping is read as a RunConfig (engine settings in it are dropped, missing fields take
    today's defaults): so a stored config and the same physics built anew hash alike.
    """
    if not isinstance(config, RunConfig):
        physics, _ = split_settings(dict(config))
        config = RunConfig.from_dict(physics)
    data = {k: v for k, v in config.to_dict().items()
            if k not in ADDED_FIELDS or ADDED_FIELDS[k] != v}
    data["id_schema"] = ID_SCHEMA
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def point_id(config: RunConfig | Mapping[str, Any]) -> str:
    """Stable short id of a configuration: 12 hex digits of sha256 of its canonical JSON."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()[:12]


def legacy_point_id(config: Mapping[str, Any]) -> str:
    """The id shearjam 0.1 (id schema 1) gave a stored config: fields at the 0.1 defaults left
    out, engine settings included. Only for finding and migrating 0.1 stores."""
    data = {k: v for k, v in dict(config).items()
            if k not in _LEGACY_DEFAULTS or _LEGACY_DEFAULTS[k] != v}
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":"),
                                     allow_nan=True).encode()).hexdigest()[:12]


#: RunConfig defaults of shearjam 0.1, which its ids left out (fixed here for good)
_LEGACY_DEFAULTS: dict[str, Any] = {
    "dim": 2, "n": 1000, "phi": 0.80, "rate": 1e-4, "delta": 1.0, "k": 1.0, "eta": 1.0,
    "mass": 1.0, "diameters": [0.7, 0.8, 0.9, 1.0], "fractions": [0.25, 0.25, 0.25, 0.25],
    "dt": 0.05, "sample_every": 10, "seed": 0, "clamp": False, "tangential_damping": False,
    "exclude_rattlers": False, "max_records": 20000, "skin": 0.2, "near_skin": 0.01,
}


def point_label(config: RunConfig) -> str:
    """Human label, e.g. ``D2-phi0.8428-rate5e-07-N4000-s0``."""
    law = config.contact_law
    # (frictional points kept their labels of before hertz_mindlin: the law's name is left out)
    friction = (f"{'' if law == 'frictional' else '-' + law}-mu{config.mu:g}"
                if model.has_rotations(law) else "")
    return (f"D{config.dim}-phi{config.phi:g}-rate{config.rate:.3g}-N{config.n}"
            f"-s{config.seed}{friction}")


# -- the campaign -------------------------------------------------------------------------
@dataclass(frozen=True)
class Campaign:
    """A named list of validated run configurations.

    ``source`` is the TOML text it was read from (None when built from a mapping) and
    ``spec`` the parsed mapping.
    """

    name: str
    configs: tuple[RunConfig, ...]
    description: str = ""
    settings: EngineSettings = field(default_factory=EngineSettings)
    source: str | None = None
    path: Path | None = None
    spec: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def points(self) -> list[RunConfig]:
        """Every state point of the grid, in file order (D, mu, phi, rate, seed)."""
        return list(self.configs)

    def ids(self) -> list[str]:
        return [point_id(c) for c in self.configs]

    @staticmethod
    def point_id(config: RunConfig) -> str:
        return point_id(config)

    @staticmethod
    def label(config: RunConfig) -> str:
        return point_label(config)

    def __len__(self) -> int:
        return len(self.configs)

    def to_toml(self) -> str:
        """The campaign as TOML: its source text, or a rendering of ``spec``."""
        return self.source if self.source is not None else dumps_toml(self.spec)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign TOML file; raises ConfigError before any work starts."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"campaign file {p} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"campaign file {p} cannot be read: {exc}") from None
    return loads_campaign(text, path=p)


def loads_campaign(text: str, path: Path | None = None) -> Campaign:
    """Parse campaign TOML text (see the module docstring)."""
    where = str(path) if path is not None else "campaign"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where} is not valid TOML: {exc}") from None
    camp = campaign_from_dict(data)
    return Campaign(name=camp.name, configs=camp.configs, description=camp.description,
                    settings=camp.settings, source=text, path=path, spec=data)


def example_path(name: str) -> Path:
    """Path of a campaign shipped with the package (``"paper"``, ``"small"``)."""
    stem = name[:-5] if name.endswith(".toml") else name
    base = resources.files("shearjam") / "examples"
    available = sorted(e.name[:-5] for e in base.iterdir() if e.name.endswith(".toml")) \
        if base.is_dir() else []
    if stem not in available:
        raise ConfigError(f"no example campaign {name!r}; available: {', '.join(available)}")
    return Path(str(base / f"{stem}.toml"))


def phi_j_table() -> dict[int, float]:
    """Jamming points of the paper's mixture by dimension (``model.PHI_J``, which the
    analysis uses too)."""
    return dict(PHI_J)


# -- parsing ------------------------------------------------------------------------------
def _is_real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _fmt(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _check_finite_tree(value: Any, path: str) -> None:
    """Reject NaN/inf anywhere in the document, naming the key path."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{path} = {value!r}: NaN and infinite numbers are not allowed")
    if isinstance(value, Mapping):
        for k, v in value.items():
            if path and str(k).isdigit():
                sub = f"{path}[{k}]"
            else:
                sub = f"{path}.{k}" if path else str(k)
            _check_finite_tree(v, sub)
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_finite_tree(v, f"{path}[{i}]")


def _table(data: Mapping[str, Any], key: str, path: str, known: set[str],
           required: bool = False) -> dict[str, Any]:
    value = data.get(key)
    if value is None:
        if required:
            raise ConfigError(f"{path} is missing (a [{path}] table is required)")
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path} must be a table, got {_fmt(value)}")
    _check_keys(value, path, known)
    return dict(value)


def _check_keys(table: Mapping[str, Any], path: str, known: set[str]) -> None:
    unknown = sorted(str(k) for k in table if k not in known)
    if unknown:
        prefix = f"{path}." if path else ""
        raise ConfigError(
            f"unknown key(s) {', '.join(prefix + k for k in unknown)}; "
            f"known in {path or 'the top level'}: {', '.join(sorted(known))}"
        )


def _real(v: Any, path: str, lo: float, hi: float | None = None, lo_open: bool = False,
          hi_open: bool = False) -> float:
    return check_real(path, v, lo, hi, lo_open=lo_open, hi_open=hi_open)


def _int(v: Any, path: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{path} must be an integer in [{lo}, {hi}], got {_fmt(v)}")
    if not lo <= v <= hi:
        raise ConfigError(f"{path} = {v!r} is outside the allowed range [{lo}, {hi}]")
    return v


def _dim_key(k: Any, path: str, dims: list[int]) -> int:
    if isinstance(k, int) and not isinstance(k, bool):
        d = k
    elif isinstance(k, str) and k.strip().isascii() and k.strip().isdigit():
        d = int(k)
    else:
        raise ConfigError(f"{path}: key {k!r} is not a dimension (expected one of {dims})")
    if d not in dims:
        raise ConfigError(
            f"{path}[{k}]: D = {d} is not in grid.dims {dims}; add it there or remove the entry"
        )
    return d


def _per_dim(value: Any, path: str, dims: list[int],
             parse: Callable[[Any, str], Any]) -> dict[int, Any]:
    """A value for every D: one value for all, or a table D -> value covering grid.dims."""
    if isinstance(value, Mapping):
        out: dict[int, Any] = {}
        for k, v in value.items():
            d = _dim_key(k, path, dims)
            if d in out:
                raise ConfigError(f"{path}: D = {d} is given twice")
            out[d] = parse(v, f"{path}[{k}]")
        missing = [d for d in dims if d not in out]
        if missing:
            raise ConfigError(f"{path} has no entry for D = {', '.join(map(str, missing))}")
        return out
    return {d: parse(value, path) for d in dims}


def _real_list(parse_item: Callable[[Any, str], float]) -> Callable[[Any, str], list[float]]:
    def parse(v: Any, path: str) -> list[float]:
        if not isinstance(v, list | tuple):
            raise ConfigError(f"{path} must be a list of numbers, got {_fmt(v)}")
        if not v:
            raise ConfigError(f"{path} is empty: the grid needs at least one value")
        out = [parse_item(x, f"{path}[{i}]") for i, x in enumerate(v)]
        for i, x in enumerate(out):
            if x in out[:i]:
                raise ConfigError(f"{path}[{i}] = {x!r} is listed twice")
        return out
    return parse


def _parse_dims(v: Any) -> list[int]:
    path = "grid.dims"
    if v is None:
        raise ConfigError(f"{path} is missing: list the dimensions, e.g. dims = [2, 3]")
    if not isinstance(v, list | tuple):
        raise ConfigError(f"{path} must be a list of dimensions (2, 3, 4), got {_fmt(v)}")
    if not v:
        raise ConfigError(f"{path} is empty: the grid needs at least one dimension")
    dims = [_int(d, f"{path}[{i}]", 2, 4) for i, d in enumerate(v)]
    for i, d in enumerate(dims):
        if d in dims[:i]:
            raise ConfigError(f"{path}[{i}] = {d} is listed twice")
    return dims


def campaign_from_dict(data: Mapping[str, Any]) -> Campaign:
    """Build a Campaign from the parsed TOML mapping (see the module docstring)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"a campaign must be a table, got {_fmt(data)}")
    _check_keys(data, "", _TOP_KEYS)
    _check_finite_tree(data, "")

    name = data.get("name")
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ConfigError(
            f"name must be a string of letters, digits, '.', '_', '-' (at most 100, not "
            f"starting with '.' or '-'), got {_fmt(name)}"
        )
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description must be a string, got {_fmt(description)}")

    grid = _table(data, "grid", "grid", _GRID_KEYS, required=True)
    dims = _parse_dims(grid.get("dims"))

    # phi_J and volume fractions
    phi_j = phi_j_table()
    if "phi_J" in grid:
        given = _per_dim(grid["phi_J"], "grid.phi_J", dims,
                         lambda v, p: _real(v, p, 0.0, 1.0, lo_open=True, hi_open=True))
        phi_j.update(given)
    for d in dims:
        if d not in phi_j:
            raise ConfigError(f"grid.phi_J: no jamming point known for D = {d}; give it")
    if ("phi" in grid) == ("Phi" in grid):
        raise ConfigError("grid needs exactly one of grid.phi (absolute) and grid.Phi "
                          "(relative to phi_J)")
    if "phi" in grid:
        phis = _per_dim(grid["phi"], "grid.phi", dims, _real_list(
            lambda v, p: _real(v, p, 0.0, 1.0, lo_open=True, hi_open=True)))
    else:
        rel = _per_dim(grid["Phi"], "grid.Phi", dims, _real_list(
            lambda v, p: _real(v, p, -1.0, 1.0, lo_open=True, hi_open=True)))
        phis = {}
        for d, values in rel.items():
            key = f"grid.Phi[{d}]" if isinstance(grid["Phi"], Mapping) else "grid.Phi"
            phis[d] = []
            for i, x in enumerate(values):
                phi = round(phi_j[d] + x, 12)
                if not 0.0 < phi < 1.0:
                    raise ConfigError(f"{key}[{i}] = {x!r}: phi = phi_J + Phi = {phi:g} for "
                                      f"D = {d} is outside (0, 1)")
                phis[d].append(phi)

    if "rates" not in grid:
        raise ConfigError("grid.rates is missing: list the shear rates")
    rates = _per_dim(grid["rates"], "grid.rates", dims, _real_list(
        lambda v, p: _real(v, p, 0.0, 1.0, lo_open=True)))
    replicas = _int(grid.get("replicas", 1), "grid.replicas", 1, MAX_REPLICAS)
    seed_offset = _int(grid.get("seed_offset", 0), "grid.seed_offset", 0, 2**62)

    # particle numbers
    nrule = _table(data, "n", "n", _N_KEYS, required=True)
    if "default" not in nrule:
        raise ConfigError("n.default is missing: the particle number of every state point")
    n_int = lambda v, p: _int(v, p, 4, 50_000_000)  # noqa: E731
    n_default = _per_dim(nrule["default"], "n.default", dims, n_int)
    n_near = _per_dim(nrule["near_jamming"], "n.near_jamming", dims, n_int) \
        if "near_jamming" in nrule else dict(n_default)
    window = _per_dim(nrule.get("near_window", 0.002), "n.near_window", dims,
                      lambda v, p: _real(v, p, 0.0, 1.0))

    # strain rule
    srule = _table(data, "strain", "strain", set(_STRAIN_DEFAULTS))
    strain: dict[str, dict[int, float]] = {}
    for key, default in _STRAIN_DEFAULTS.items():
        lo_open = key == "measure"
        strain[key] = _per_dim(srule.get(key, default), f"strain.{key}", dims,
                               lambda v, p, lo_open=lo_open: _real(v, p, 0.0, 1e6,
                                                                   lo_open=lo_open))

    # physics options and engine settings
    engine = _table(data, "engine", "engine", _engine_keys())
    engine = {k: list(v) if isinstance(v, tuple) else v for k, v in engine.items()}
    engine, speed = split_settings(engine)
    try:
        settings = EngineSettings.from_dict(speed)
    except ConfigError as exc:
        raise ConfigError(f"engine.{exc}") from None

    # friction coefficients: the grid once for each (a law with friction: [engine]'s
    # contact_law, "frictional" by default), or once as [engine] says
    if "mu" in grid:
        mus = _real_list(lambda v, p: _real(v, p, 0.0, 1e6))(grid["mu"], "grid.mu")
        if "mu" in engine:
            raise ConfigError("engine.mu: grid.mu sets the friction of every point; leave mu "
                              "out of [engine]")
        law = engine.pop("contact_law", "frictional")
        if law not in model.LAWS or not model.has_rotations(law):
            with_friction = [name for name, lw in model.LAWS.items() if lw.rotations]
            raise ConfigError(f"engine.contact_law = {law!r}: grid.mu needs a law with "
                              f"friction ({' or '.join(map(repr, with_friction))})")
        variants = [{"contact_law": law, "mu": m} for m in mus]
    else:
        variants = [{}]

    configs: list[RunConfig] = []
    ids: dict[str, str] = {}
    for d, variant in ((d, v) for d in dims for v in variants):
        count = len(phis[d]) * len(rates[d]) * replicas
        if len(configs) + count > MAX_POINTS:
            raise ConfigError(f"the grid has more than {MAX_POINTS} points; split it")
        for phi in phis[d]:
            near = abs(phi - phi_j[d]) <= window[d] + 1e-12
            n = n_near[d] if near else n_default[d]
            for rate in rates[d]:
                for seed in range(seed_offset, seed_offset + replicas):
                    params = dict(
                        engine, **variant, dim=d, n=n, phi=phi, rate=rate, seed=seed,
                        equil_strain=max(strain["equil"][d], strain["equil_min_time"][d] * rate),
                        strain=max(strain["measure"][d], strain["min_time"][d] * rate),
                    )
                    cfg = _build(params, engine, f"D={d}, phi={phi:g}, rate={rate:g}, "
                                                 f"seed={seed}, N={n}")
                    try:
                        settings.check_for(cfg)
                    except ConfigError as exc:
                        raise ConfigError(f"engine.{exc}") from None
                    pid = point_id(cfg)
                    if pid in ids:
                        raise ConfigError(f"grid: state point {point_label(cfg)} appears twice")
                    ids[pid] = point_label(cfg)
                    configs.append(cfg)
    return Campaign(name=name, configs=tuple(configs), description=description,
                    settings=settings, spec=data)


def _engine_keys() -> set[str]:
    from dataclasses import fields

    return ({f.name for f in fields(RunConfig) if f.init} - set(GRID_FIELDS)) | set(ENGINE_FIELDS)


def _build(params: dict[str, Any], engine: Mapping[str, Any], where: str) -> RunConfig:
    try:
        return RunConfig.from_dict(params)
    except ConfigError as exc:
        msg = str(exc)
        for key in engine:
            if msg.startswith((f"{key} ", f"{key}[", f"{key} =")):
                raise ConfigError(f"engine.{key}: {msg}") from None
        raise ConfigError(f"grid point {where}: {msg}") from None
    except (TypeError, ValueError, ArithmeticError) as exc:  # defensive: never leak these
        raise ConfigError(f"grid point {where}: invalid setting: {exc}") from None


# -- a tiny TOML writer (for campaigns built from mappings) -------------------------------
_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        o = ord(ch)
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif o < 0x20 or o == 0x7F or 0xD800 <= o <= 0xDFFF:
            out.append(f"\\u{o:04X}" if o < 0xD800 else "\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(k: Any) -> str:
    s = str(k)
    return s if _BARE.fullmatch(s) else _toml_str(s)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) \
            + " }"
    raise ConfigError(f"cannot write {_fmt(v)} as TOML")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """TOML text of a mapping of scalars, lists and (nested) tables."""
    lines: list[str] = []

    def emit(table: Mapping[str, Any], prefix: str) -> None:
        subs = []
        for k, v in table.items():
            if isinstance(v, Mapping):
                subs.append((k, v))
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            lines.append("")
            lines.append(f"[{name}]")
            emit(v, name)

    emit(data, "")
    return "\n".join(lines).strip() + "\n"
