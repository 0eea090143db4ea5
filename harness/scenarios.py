"""DEM scenarios: TOML under ``validation/scenarios/``, loaded into frozen `Scenario` objects.

Units d = ρ_p = g = 1 (lengths in d, stiffness in m g/d with m = π/6 the particle mass).
A scenario is a case of the paper (Gollin, Berzi & Bowman 2017, Sec. 2.1 and 4): e_n, θ, μ, the
basal tile l_x × l_y, the number of flowing and glued base spheres, and the optional flat
frictional sidewalls. The paper's 27 cases are one matrix file (``paper_matrix.toml``: e_n × θ ×
three geometries, `expand_matrix`); a directory may also hold single-scenario files (id = file
name). Loading is strict: an unknown key or a value out of range raises a ValueError naming
the file, the field and the allowed range.

The scenario's `Scenario.effects` list is the single switchboard for what a scene contains:
the YADE script generator (``yade_scripts``) and the continuum model (`Scenario.model`) both
read it, so DEM and EKT always see the same physics.

>>> s = Scenario(id="demo", en=0.5, theta=26.0)
>>> round(s.holdup, 3), s.effects()
(9.163, ['bumpy_base', 'friction', 'stresses'])
>>> Scenario(id="demo", en=0.5, theta=95.0)
Traceback (most recent call last):
...
ValueError: scenario 'demo': theta (inclination, degrees) must satisfy 0 < theta < 90; got 95.0
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from . import layout

#: Volume (= mass, ρ_p = 1) of one sphere of diameter d = 1.
PARTICLE_VOLUME = math.pi / 6.0
#: Spacing (d) of the loose initial lattice the flowing spheres are placed on before settling.
INITIAL_SPACING = 1.1
#: Largest basal area fraction of glued spheres that the overlap relaxation can place (random
#: packings of discs jam near 0.82; the paper's base is at 0.707).
MAX_BASE_AREA_FRACTION = 0.80

#: Where EKT's base bumpiness comes from (`Scenario.base_gap`): the scene's generated layer, or
#: the scenario's stated gap (the paper's printed ψ).
PSI_SOURCES = ("measured", "printed")

SCENARIO_DIR = layout.SCENARIO_DIR
#: Scene variants: named side questions on a paper scene (`variants`).
VARIANT_DIR = SCENARIO_DIR / "variants"
#: Environment variable naming directories of a researcher's own scenes (`scenario_dirs`).
USER_SCENARIOS_ENV = "EKT_SCENARIOS"
#: The paper's cases (Gollin, Berzi & Bowman 2017, Sec. 2.1 and 4): the scenes its claims are about.
PAPER_MATRIX = SCENARIO_DIR / "paper_matrix.toml"

_ID_RE = re.compile(r"^[a-z0-9][a-z0-9._-]*$")

# Allowed keys per TOML table; anything else is an error.
_TOP_KEYS = {"id", "description", "en", "theta", "mu", "kn", "seed", "geometry", "sidewalls", "output"}
_GEOMETRY_KEYS = {"lx", "ly", "lz", "n_flowing", "n_base", "edge_gap"}
_SIDEWALL_KEYS = {"mu_wall", "mu_w_effective"}
_OUTPUT_KEYS = {"stresses"}


#: The scene fields that change what a DEM engine simulates: not the id or description, not the
#: continuum-only ``edge_gap`` (the printed-ψ variant) and ``mu_w_effective``, not the output switch.
DEM_FIELDS = ("en", "theta", "mu", "kn", "lx", "ly", "lz", "n_flowing", "n_base", "sidewalls", "mu_wall", "seed")


@dataclass(frozen=True)
class Scenario:
    """One DEM chute-flow case (units d = ρ_p = g = 1).

    - ``en``: normal restitution of particle–particle collisions, 0 < e_n ≤ 1 (eq. 2).
    - ``theta``: inclination in degrees, 0 < θ < 90.
    - ``mu``: particle–particle Coulomb friction (0.45 in the paper); μ = 0 switches off
      tangential springs and rotational dynamics.
    - ``kn``: pair normal stiffness k_n in m g/d (paper: 2·10⁵, Sec. 2.1).
    - ``lx``, ``ly``: basal tile (d); x down-slope (periodic), y spanwise (periodic, or the
      channel width between the sidewalls). ``lz``: height of the simulation cell (d).
    - ``n_flowing``, ``n_base``: numbers of flowing and of glued (fixed) base spheres.
    - ``edge_gap``: the paper's mean edge gap l of the glued spheres (d), used for Richman's
      bumpiness sin ψ = (d + l)/(2d) in the continuum model.
    - ``sidewalls``: flat frictional walls at y = 0 and y = l_y with particle–wall friction
      ``mu_wall`` (0.35) and the fitted effective friction ``mu_w_effective`` (0.15, eq. 51).
    - ``stresses``: write contact forces to the snapshots (needed for stress profiles).
    """

    id: str
    en: float
    theta: float
    mu: float = 0.45
    kn: float = 2.0e5
    lx: float = 20.0
    ly: float = 10.0
    lz: float = 60.0
    n_flowing: int = 3500
    n_base: int = 130
    edge_gap: float = 0.4
    sidewalls: bool = False
    mu_wall: float = 0.35
    mu_w_effective: float = 0.15
    stresses: bool = True
    seed: int = 1
    description: str = ""
    source: str = field(default="", compare=False, hash=False)

    def __post_init__(self) -> None:
        where = f"scenario {self.id!r}" + (f" ({self.source})" if self.source else "")

        def bad(msg: str) -> ValueError:
            return ValueError(f"{where}: {msg}")

        if not isinstance(self.id, str) or not _ID_RE.match(self.id):
            raise bad(f"id must match {_ID_RE.pattern} (lower-case letters, digits, '.', '-', '_'); got {self.id!r}")
        if not isinstance(self.description, str):
            raise bad(f"description must be a string; got {self.description!r}")
        _check_range(bad, "en (restitution)", self.en, 0.0, 1.0, lo_open=True)
        _check_range(bad, "theta (inclination, degrees)", self.theta, 0.0, 90.0, lo_open=True, hi_open=True)
        _check_range(bad, "mu (particle friction)", self.mu, 0.0, 10.0)
        _check_range(bad, "kn (pair normal stiffness, m g/d)", self.kn, 1.0, 1.0e8)
        _check_range(bad, "geometry.lx (d)", self.lx, 2.0, 1000.0)
        _check_range(bad, "geometry.ly (d)", self.ly, 2.0, 1000.0)
        _check_range(bad, "geometry.lz (d)", self.lz, 5.0, 10000.0)
        _check_int(bad, "geometry.n_flowing", self.n_flowing, 1, 10**7)
        _check_int(bad, "geometry.n_base", self.n_base, 0, 10**7)
        _check_range(bad, "geometry.edge_gap (d)", self.edge_gap, 0.0, 0.732)
        _check_range(bad, "sidewalls.mu_wall", self.mu_wall, 0.0, 10.0)
        _check_range(bad, "sidewalls.mu_w_effective", self.mu_w_effective, 0.0, 2.0)
        _check_int(bad, "seed", self.seed, 0, 2**31 - 1)
        if not isinstance(self.sidewalls, bool) or not isinstance(self.stresses, bool):
            raise bad("sidewalls and output.stresses must be true or false")
        cap = self.flowing_capacity()
        if self.n_flowing > cap:
            raise bad(
                f"geometry.n_flowing = {self.n_flowing} does not fit: at most {cap} spheres fit on the "
                f"initial lattice (spacing {INITIAL_SPACING} d) of a {self.lx:g} x {self.ly:g} x {self.lz:g} d "
                "cell; enlarge geometry.lz or reduce n_flowing"
            )
        frac = self.base_area_fraction
        if frac > MAX_BASE_AREA_FRACTION:
            nmax = int(MAX_BASE_AREA_FRACTION * self.lx * self.ly / (math.pi / 4.0))
            raise bad(
                f"geometry.n_base = {self.n_base} does not fit: basal area fraction {frac:.3f} > "
                f"{MAX_BASE_AREA_FRACTION} (allowed 0 <= n_base <= {nmax} on {self.lx:g} x {self.ly:g} d)"
            )

    # ------------------------------------------------------------------ derived quantities
    @property
    def holdup(self) -> float:
        """Mass hold-up per unit basal area M = N π/6 / (l_x l_y), in ρ_p d (Sec. 4.1)."""
        return self.n_flowing * PARTICLE_VOLUME / (self.lx * self.ly)

    @property
    def base_area_fraction(self) -> float:
        """Fraction of the basal area covered by the glued spheres' equatorial discs."""
        return self.n_base * (math.pi / 4.0) / (self.lx * self.ly)

    def flowing_capacity(self) -> int:
        """How many flowing spheres fit on the loose initial lattice of the cell."""
        nx = int(math.floor(self.lx / INITIAL_SPACING))
        ny = int(math.floor((self.ly - (0.2 if self.sidewalls else 0.0)) / INITIAL_SPACING))
        # Lattice layers from z = 2.6 (cell frame, floor bottom at 0) up to 1 d below the top of the
        # cell, or below the wall tops at 0.45 lz with sidewalls (see yade_scripts.generate).
        top = 0.45 * self.lz if self.sidewalls else self.lz
        nz = int(math.floor((top - 1.0 - 2.6) / INITIAL_SPACING)) + 1
        return max(nx, 0) * max(ny, 0) * max(nz, 0)

    def effects(self) -> list[str]:
        """The effects the scene calls for, beyond a periodic box of frictionless spheres.

        ``bumpy_base`` (glued spheres), ``sidewalls`` (wall bodies and their material),
        ``friction`` (tangential springs/dashpots and rotational dynamics, μ > 0),
        ``stresses`` (contact-force output in snapshots).
        """
        out = []
        if self.n_base > 0:
            out.append("bumpy_base")
        if self.sidewalls:
            out.append("sidewalls")
        if self.mu > 0.0:
            out.append("friction")
        if self.stresses:
            out.append("stresses")
        return out

    def base_gap(self, psi: str = "measured") -> float:
        """The mean edge gap l (d) EKT's base conditions use: ``"measured"`` (default), that of
        the scene's own generated glued layer (`harness.base_layer`: the base the DEM runs on, so
        both sides describe one base); ``"printed"``, the scenario's stated ``edge_gap`` (the
        paper's 0.4 d, ψ = 0.78), a named model variant. A scene with fewer than three glued
        spheres has no measurable gap and uses the stated one."""
        if psi not in PSI_SOURCES:
            raise ValueError(f"scenario {self.id!r}: psi must be one of {', '.join(PSI_SOURCES)}; got {psi!r}")
        if psi == "printed" or self.n_base < 3:
            return self.edge_gap
        from harness import base_layer

        gap = base_layer.measured_gap(self)
        return gap if math.isfinite(gap) else self.edge_gap

    def model(self, psi: str = "measured", **changes: Any):
        """The `continuum.model.EKTModel` of the same flow (en, θ, μ, M, sidewalls, l_y, z_b = 1.5),
        with the base's bumpiness from `base_gap` (``psi``: "measured" or "printed").

        ``changes`` are passed to the model (e.g. variants such as ``richman_P``).
        """
        from continuum.model import EKTModel

        eff = self.effects()
        kw: dict[str, Any] = dict(
            en=self.en,
            theta_deg=self.theta,
            mu=self.mu if "friction" in eff else 0.0,
            holdup=self.holdup,
            z_b=1.5,
            edge_gap=self.base_gap(psi),
            sidewalls="sidewalls" in eff,
            mu_w=self.mu_w_effective,
            l_y=self.ly,
        )
        kw.update(changes)
        return EKTModel(**kw)

    def with_(self, **changes: Any) -> "Scenario":
        """A copy with fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("source")
        return d

    def dem_mismatch(self, ran: dict[str, Any]) -> list[str]:
        """Where the scene a DEM run simulated (``ran``: its provenance's ``effective_scenario``)
        differs from this one, as ``"field: ran vs this"`` over `DEM_FIELDS` (``mu_wall`` only
        between sidewalls). Empty: the run is a run of this scene. Compare a scene as a fidelity
        level runs it (`harness.dem.fidelity.Fidelity.apply`) with a run at that level.

        >>> a = Scenario(id="a", en=0.7, theta=26.0, n_base=130)
        >>> a.dem_mismatch({**a.to_dict(), "id": "b", "description": "x", "edge_gap": 0.2})
        []
        >>> a.dem_mismatch({**a.to_dict(), "n_base": 180})
        ['n_base: 180 vs 130']
        """
        out = []
        for k in DEM_FIELDS:
            if k == "mu_wall" and not self.sidewalls:
                continue
            mine, theirs = getattr(self, k), ran.get(k)
            same = (theirs is not None and (math.isclose(float(theirs), float(mine), rel_tol=1e-9, abs_tol=1e-12)
                    if isinstance(mine, float) else theirs == mine))
            if not same:
                out.append(f"{k}: {theirs!r} vs {mine!r}")
        return out

    def digest(self) -> str:
        """sha256 of the canonical JSON of the physical content (id, description excluded)."""
        d = self.to_dict()
        d.pop("description")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()

    def summary(self) -> dict[str, Any]:
        """The JSON row of ``harness scenarios --json``."""
        return {
            "id": self.id,
            "en": self.en,
            "theta": self.theta,
            "mu": self.mu,
            "sidewalls": self.sidewalls,
            "lx": self.lx,
            "ly": self.ly,
            "n_flowing": self.n_flowing,
            "n_base": self.n_base,
            "holdup": round(self.holdup, 4),
            "effects": self.effects(),
            "description": self.description,
            "file": self.source,
        }


# ---------------------------------------------------------------------- validation helpers
def _check_range(bad, name, v, lo, hi, lo_open=False, hi_open=False) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise bad(f"{name} must be a finite number; got {v!r}")
    ok_lo = v > lo if lo_open else v >= lo
    ok_hi = v < hi if hi_open else v <= hi
    if not (ok_lo and ok_hi):
        sym = "theta" if name.startswith("theta") else name.split(" ")[0].split(".")[-1]
        op_lo = "<" if lo_open else "<="
        op_hi = "<" if hi_open else "<="
        raise bad(f"{name} must satisfy {lo:g} {op_lo} {sym} {op_hi} {hi:g}; got {v!r}")


def _check_int(bad, name, v, lo, hi) -> None:
    if isinstance(v, bool) or not isinstance(v, int):
        raise bad(f"{name} must be an integer; got {v!r}")
    if not (lo <= v <= hi):
        raise bad(f"{name} must satisfy {lo} <= {name.split('.')[-1]} <= {hi}; got {v!r}")


def did_you_mean(name: str, known) -> str:
    """`` (did you mean 'x'?)`` for the nearest of ``known`` (difflib, cutoff 0.6), else ``""``."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _reject_unknown(where: str, table: str, got: dict, allowed: set[str]) -> None:
    unknown = sorted(set(got) - allowed)
    if unknown:
        key = f"{table}.{unknown[0]}" if table else unknown[0]
        raise ValueError(
            f"{where}: unknown key {key!r}{did_you_mean(unknown[0], allowed)}; allowed keys"
            f"{' in [' + table + ']' if table else ''}: {', '.join(sorted(allowed))}"
        )


# ---------------------------------------------------------------------- loading
def from_dict(data: dict[str, Any], source: str = "") -> Scenario:
    """Build a Scenario from the nested TOML dictionary, rejecting unknown keys."""
    where = source or "scenario"
    _reject_unknown(where, "", data, _TOP_KEYS)
    for tbl in ("geometry", "sidewalls", "output"):
        if tbl in data and not isinstance(data[tbl], dict):
            raise ValueError(f"{where}: [{tbl}] must be a table")
    geo = data.get("geometry", {})
    _reject_unknown(where, "geometry", geo, _GEOMETRY_KEYS)
    walls = data.get("sidewalls")
    if walls is not None:
        _reject_unknown(where, "sidewalls", walls, _SIDEWALL_KEYS)
    out = data.get("output", {})
    _reject_unknown(where, "output", out, _OUTPUT_KEYS)
    for req in ("id", "en", "theta"):
        if req not in data:
            raise ValueError(f"{where}: missing required key {req!r}")
    kw: dict[str, Any] = {k: data[k] for k in ("id", "description", "en", "theta", "mu", "kn", "seed") if k in data}
    kw.update(geo)
    if walls is not None:
        kw["sidewalls"] = True
        kw.update(walls)
    kw.update(out)
    return Scenario(source=source, **kw)


#: Keys of a scenario-matrix file (see `expand_matrix`).
_MATRIX_FILE_KEYS = {"matrix", "base", "family"}
_FAMILY_KEYS = {"suffix", "description", "geometry", "sidewalls", "output"}


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def expand_matrix(data: dict[str, Any], source: str = "") -> list[Scenario]:
    """The scenarios of a matrix file: every combination of the ``[matrix]`` axes (lists of
    values of top-level scenario keys, e.g. ``en``, ``theta``) with every ``[[family]]`` (a
    geometry/sidewall variant with an id ``suffix``), over the common ``[base]`` keys.
    ``[matrix].id`` and each family's ``description`` are format strings of the axis values and
    the suffix (``"en{en}-th{theta:g}{suffix}"``). Each expanded scenario is validated like a
    single file (unknown keys, ranges); duplicate ids are an error.

    >>> data = {"matrix": {"id": "en{en}-th{theta:g}{suffix}", "en": [0.5, 0.7], "theta": [26.0]},
    ...         "base": {"mu": 0.45, "geometry": {"lz": 120.0}},
    ...         "family": [{"suffix": ""}, {"suffix": "-walls", "sidewalls": {}}]}
    >>> [s.id for s in expand_matrix(data)]
    ['en0.5-th26', 'en0.5-th26-walls', 'en0.7-th26', 'en0.7-th26-walls']
    """
    import itertools

    where = source or "scenario matrix"
    _reject_unknown(where, "", data, _MATRIX_FILE_KEYS)
    matrix, base, families = data.get("matrix"), data.get("base", {}), data.get("family", [{}])
    if not isinstance(matrix, dict) or not isinstance(matrix.get("id"), str):
        raise ValueError(f"{where}: [matrix] must be a table with an id template string, e.g. 'en{{en}}-th{{theta:g}}'")
    axes = {k: v for k, v in matrix.items() if k != "id"}
    _reject_unknown(where, "matrix", axes, _TOP_KEYS - {"id", "description", "geometry", "sidewalls", "output"})
    for k, v in axes.items():
        if not isinstance(v, list) or not v:
            raise ValueError(f"{where}: matrix.{k} must be a non-empty list of values; got {v!r}")
    if not isinstance(base, dict) or not isinstance(families, list) or not all(isinstance(f, dict) for f in families):
        raise ValueError(f"{where}: [base] must be a table and [[family]] an array of tables")
    out, seen = [], set()
    for values in itertools.product(*axes.values()):
        point = dict(zip(axes, values))
        for fam in families:
            _reject_unknown(where, "family", fam, _FAMILY_KEYS)
            fields = {**point, "suffix": fam.get("suffix", "")}
            try:
                sid = matrix["id"].format(**fields)
                desc = fam.get("description", base.get("description", "")).format(**fields)
            except (KeyError, ValueError, IndexError) as exc:
                raise ValueError(f"{where}: bad id/description template ({exc})") from None
            d = _merge(base, {k: v for k, v in fam.items() if k not in ("suffix", "description")})
            d.update(point, id=sid, description=desc)
            if sid in seen:
                raise ValueError(f"{where}: the matrix expands to the id {sid!r} twice")
            seen.add(sid)
            out.append(from_dict(d, source=f"{source}#{sid}" if source else sid))
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None


def load(path: str | Path) -> Scenario:
    """Load and validate one scenario TOML file; its ``id`` must equal the file name stem."""
    path = Path(path)
    data = _read_toml(path)
    if "matrix" in data:
        raise ValueError(f"{path}: a scenario-matrix file holds several scenarios; use load_file or load_all")
    sc = from_dict(data, source=str(path))
    if sc.id != path.stem:
        raise ValueError(f"{path}: id {sc.id!r} must equal the file name stem {path.stem!r}")
    return sc


def load_file(path: str | Path) -> list[Scenario]:
    """The scenarios of one TOML file: a matrix file (``[matrix]``) or a single scenario."""
    path = Path(path)
    data = _read_toml(path)
    return expand_matrix(data, str(path)) if "matrix" in data else [load(path)]


def scenario_dirs() -> list[Path]:
    """Where scenes are read from, in order: the project's `SCENARIO_DIR`, then each directory of
    the environment variable `USER_SCENARIOS_ENV` (``os.pathsep``-separated): a researcher's own
    scenes, kept outside the project, listed, run, validated and reported like the paper's."""
    extra = [Path(p).expanduser() for p in os.environ.get(USER_SCENARIOS_ENV, "").split(os.pathsep) if p.strip()]
    return [SCENARIO_DIR, *extra]


def load_all(directory: str | Path | None = None, errors: list[str] | None = None) -> list[Scenario]:
    """All scenarios of a directory (default: every one of `scenario_dirs`): its matrix files
    expanded and its single-scenario files, sorted by id; an id defined twice is an error.

    With ``errors`` (a list), a file that does not load is skipped and its one-line message
    appended there, so one bad file does not block every other scene; without it the first bad
    file raises."""
    dirs = [Path(directory)] if directory else scenario_dirs()
    for d in dirs:
        if not d.is_dir():
            raise FileNotFoundError(f"scenario directory not found: {d}")
    out: dict[str, Scenario] = {}
    for d in dirs:
        for p in sorted(d.glob("*.toml")):
            try:
                scs = load_file(p)
                for sc in scs:
                    if sc.id in out:
                        raise ValueError(f"{p}: scenario id {sc.id!r} is also defined in {out[sc.id].source}")
            except ValueError as exc:
                if errors is None:
                    raise
                msg = str(exc)
                errors.append(msg if str(p) in msg else f"{p}: {msg}")
                continue
            out.update({sc.id: sc for sc in scs})
    return sorted(out.values(), key=lambda s: s.id)


def variants() -> list[Scenario]:
    """The scene variants (`VARIANT_DIR`): named side questions on a paper scene (another base,
    another channel width), run and reported beside the paper's scenes, never in their claims."""
    return load_all(VARIANT_DIR) if VARIANT_DIR.is_dir() else []


def variants_of(parent_ids, variants_dir: str | Path | None = None) -> list[tuple[Scenario, str]]:
    """(scene variant, parent id) of every variant in ``variants_dir`` (default `VARIANT_DIR`)
    whose id extends one of ``parent_ids`` by ``-suffix`` (``en0.7-th24-base180`` varies
    ``en0.7-th24``; the parent is the longest such id)."""
    d = Path(VARIANT_DIR if variants_dir is None else variants_dir)
    if not d.is_dir():
        return []
    out = []
    for sc in load_all(d):
        parents = [p for p in parent_ids if sc.id.startswith(p + "-")]
        if parents:
            out.append((sc, max(parents, key=len)))
    return out


def get(scenario_id: str, directory: str | Path | None = None) -> Scenario:
    """The scenario with this id: a scene of `scenario_dirs` (or of ``directory``), a scene
    variant, or a path to a single-scenario .toml file. An unknown id names the nearest known
    one; a known id whose file does not load raises that file's message."""
    p = Path(scenario_id)
    if p.suffix == ".toml" and p.exists():
        return load(p)
    errors: list[str] = []
    scs = {s.id: s for s in load_all(directory, errors)}
    if directory is None:
        for v in variants():
            scs.setdefault(v.id, v)
    if scenario_id in scs:
        return scs[scenario_id]
    for e in errors:  # the scene is there but its file is invalid: say so, not "unknown"
        if f"{scenario_id}.toml" in e or f"scenario {scenario_id!r}" in e:
            raise ValueError(e)
    raise ValueError(f"unknown scenario {scenario_id!r}{did_you_mean(scenario_id, scs)}; "
                     f"`harness scenarios` lists them (known: {', '.join(scs)})")


#: A minimal scene file (`harness scenarios --template`): every key, with its meaning and range.
TEMPLATE = """\
# A scene of your own: save as <id>.toml in a directory named by EKT_SCENARIOS (or give the
# file's path to harness run / validate). Units d = rho_p = g = 1. Strict: an unknown key or a
# value out of range is an error naming the field and the allowed range.
id = "en0.8-th25"          # must equal the file name stem; lower case, digits, . _ -
description = "e_n = 0.8, theta = 25 deg, no sidewalls"
en = 0.8                   # normal restitution, 0 < e_n <= 1
theta = 25.0               # inclination (degrees), 0 < theta < 90
mu = 0.45                  # particle friction (0 switches tangential forces and rotation off)
kn = 2.0e5                 # normal stiffness, m g / d (the paper's)
seed = 1                   # base layout, initial lattice jitter and velocities

[geometry]
lx = 20.0                  # down-slope period (d)
ly = 10.0                  # spanwise period, or the channel width with [sidewalls] (d)
lz = 60.0                  # cell height (d), far above the free surface
n_flowing = 3500           # flowing spheres (hold-up M = n_flowing (pi/6) / (lx ly))
n_base = 130               # glued base spheres; 130 on 20 x 10 d give the paper's mean edge gap ~0.4 d
edge_gap = 0.4             # stated mean edge gap (d): the printed-psi variant; EKT uses the measured one

[output]
stresses = true            # contact forces in the snapshots (stress, energy-flux profiles)

# Uncomment for flat frictional sidewalls at y = 0 and y = ly:
# [sidewalls]
# mu_wall = 0.35           # particle-wall friction
# mu_w_effective = 0.15    # effective wall friction for the continuum model (eq. 51)
"""


def paper_scenes() -> dict[str, Scenario]:
    """The paper's scenes by id: the expansion of `PAPER_MATRIX` (nine e_n × θ cases per geometry
    family). Every other scene (a user's file, a scene variant) is *beyond the paper*: it may be
    run, validated and reported like these, but the paper's claims are judged on these alone.

    >>> ids = paper_scenes()
    >>> len([i for i, s in ids.items() if not s.sidewalls]), "en0.7-th26" in ids
    (9, True)
    """
    return {s.id: s for s in load_file(PAPER_MATRIX)}


__all__ = ["Scenario", "paper_scenes", "PAPER_MATRIX", "scenario_dirs", "variants", "variants_of", "TEMPLATE", "USER_SCENARIOS_ENV",
           "did_you_mean", "load", "load_file", "load_all", "get", "from_dict", "expand_matrix", "SCENARIO_DIR",
           "PARTICLE_VOLUME"]
