"""Paper-style figures of the report, each written as PNG with its data beside it (CSV).

Conventions (as in the paper's Figs. 6–10): z vertical; DEM as symbols with error bars
(standard errors from block averaging), BVP solid, FiPy dashed, algebraic dotted. Units
d = ρ_p = g = 1. Every function takes plain arrays/dicts and returns the list of files written.
"""

from __future__ import annotations

import functools
import hashlib
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from continuum import constitutive as c
from continuum.fileio import atomic_write_bytes, atomic_write_text

ROUTE_STYLE = {
    "bvp": dict(ls="-", color="C0", label="EKT, BVP"),
    "fipy": dict(ls="--", color="C1", label="EKT, FiPy relaxation"),
    "algebraic": dict(ls=":", color="C2", label="algebraic (eqs. 43–50)"),
    "bvp_measured_base": dict(ls="-", color="C3", label="EKT, BVP, measured base"),
    "mu_i": dict(ls=(0, (5, 1, 1, 1)), color="C4", label="baseline μ(I)"),
    "ngf": dict(ls=(0, (3, 1, 1, 1, 1, 1)), color="C6", label="baseline NGF"),
}


def route_style(name: str) -> dict[str, Any]:
    """Line style of a route, or of a route variant "ROUTE (DEM top|base|top+base)" (thinner, own colour)."""
    if name in ROUTE_STYLE:
        return dict(ROUTE_STYLE[name])
    base, _, variant = name.partition(" (")
    if base in ROUTE_STYLE and variant:
        colour = {"DEM top)": "C3", "DEM base)": "C8", "DEM top+base)": "C9", "full_pressure top)": "C5",
                  "full_pressure top, trapped-base psi)": "C4"}.get(variant, "C7")
        return {**ROUTE_STYLE[base], "color": colour, "lw": 1.0, "label": f"{ROUTE_STYLE[base]['label']} ({variant}"}
    return dict(ls="-.", color="C7", label=name)
DEM_STYLE = dict(fmt="o", ms=3.5, mfc="none", color="k", ecolor="0.5", elinewidth=0.8, capsize=0)
#: The fields each route predicts (every field unless listed): the baselines have no temperature.
ROUTE_FIELDS = {"mu_i": ("nu", "u"), "ngf": ("nu", "u")}
FIELDS = (("nu", "nu", r"$\nu$"), ("T", "T", r"$T/(gd)$"), ("u", "vx", r"$u/(gd)^{1/2}$"))

#: Style of every figure, applied per figure (no global matplotlib state is changed).
RC = {"font.size": 9, "axes.linewidth": 0.8, "figure.dpi": 110, "savefig.bbox": "tight"}


def _styled(fn):
    """Run a figure function under `RC`. Figures are `matplotlib.figure.Figure` objects drawn by
    the Agg canvas that ``savefig`` picks for PNG: no pyplot, no backend switch on import."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(RC):
            return fn(*args, **kwargs)
    return wrapper


def _subplots(*args, **kwargs):
    figsize = kwargs.pop("figsize", None)
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _fingerprint(fig, csv_text: str) -> str:
    """What a figure's pixels depend on: its data (the CSV beside it), every text on it, the
    axes' limits and scales, the figure's size, and this module's code and style."""
    from matplotlib.text import Text

    parts = [csv_text, _CODE, repr(sorted(RC.items())), repr(tuple(fig.get_size_inches()))]
    parts += [t.get_text() for t in fig.findobj(Text)]
    parts += [repr((a.get_xlim(), a.get_ylim(), a.get_xscale(), a.get_yscale())) for a in fig.axes]
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()


_CODE = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


def _save(fig, path: Path, data: pd.DataFrame) -> list[Path]:
    """Write the figure (PNG) and its data (CSV). The PNG is rendered only when its fingerprint
    (`_fingerprint`, kept in ``<name>.png.key``) changed: a rerun of one scene redraws only
    the figures whose content changed, the others keep their files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    csv = path.with_suffix(".csv")
    text = data.to_csv(index=False)
    key_file = path.with_name(path.name + ".key")
    key = _fingerprint(fig, text)
    fresh = path.exists() and key_file.exists() and key_file.read_text().strip() == key
    if not fresh:
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        atomic_write_bytes(path, buf.getvalue())
        atomic_write_text(key_file, key + "\n")
    if not (csv.exists() and csv.read_text() == text):
        atomic_write_text(csv, text)
    return [path, csv]


@_styled
def plot_profiles(
    path: Path, title: str, dem: Mapping[str, Any] | None, routes: Mapping[str, Mapping[str, Any] | None],
    z_b: float = 1.5, notes: Mapping[str, str] | None = None, dem_label: str = "DEM",
    dem_others: Mapping[str, Mapping[str, Any]] | None = None, statuses: Mapping[str, str] | None = None,
) -> list[Path]:
    """ν(z), T(z), u(z): DEM symbols (±1 s.e.), continuum routes as lines (paper Figs. 6, 7, 10).

    ``dem_others``: further DEM series (e.g. a second engine), drawn with other symbols.
    """
    fig, axes = _subplots(1, 3, figsize=(8.4, 3.6), sharey=True)
    rows = []
    not_drawn: dict[str, str] = {}
    series = [(dem_label, dem, DEM_STYLE)] + [
        (lab, d, {**DEM_STYLE, "fmt": "s^Dv"[k % 4], "color": f"C{5 + k}", "ecolor": f"C{5 + k}"})
        for k, (lab, d) in enumerate((dem_others or {}).items())]
    for ax, (key, dem_key, label) in zip(axes, FIELDS):
        for lab, d, style in series:
            if d is None or dem_key not in d:
                continue
            z = np.asarray(d["z"], float)
            y = np.asarray(d[dem_key], float)
            se = np.asarray(d.get(f"{dem_key}_se", np.zeros_like(y)), float)
            keep = np.isfinite(y) & (np.asarray(d["nu"], float) > 0.02)
            step = max(1, int(keep.sum() // 60))  # ~60 symbols per panel, like the paper
            idx = np.nonzero(keep)[0][::step]
            ax.errorbar(y[idx], z[idx], xerr=np.nan_to_num(se[idx]), label=lab, **style)
            rows += [dict(source=lab, field=key, z=zz, value=v, se=s) for zz, v, s in zip(z[keep], y[keep], se[keep])]
        for name, prof in routes.items():
            if prof is None or "z" not in prof or len(prof["z"]) == 0:
                continue
            verdict = (statuses or {}).get(name, "ok")
            if verdict != "ok":  # not a steady solution: named in the caption, not drawn
                not_drawn.setdefault(name, verdict)
                continue
            if key not in ROUTE_FIELDS.get(name.split(" ")[0], (key,)):
                continue  # a field the route does not predict (the baselines have no T)
            st = route_style(name)
            ax.plot(prof[key], prof["z"], **{"lw": 1.3, **st})
            rows += [dict(source=name, field=key, z=zz, value=v, se=np.nan) for zz, v in zip(prof["z"], prof[key])]
        ax.axhline(z_b, color="0.8", lw=0.6, zorder=0)
        ax.set_xlabel(label)
    axes[0].set_ylabel(r"$z/d$")
    axes[0].set_xlim(left=0)
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for h_, l_ in zip(*ax.get_legend_handles_labels()):
            if l_ not in labels:
                handles.append(h_)
                labels.append(l_)
    # one shared legend below the panels (off the data, the panels keep their width), then what
    # is not drawn: routes without a steady state and missing inputs
    ncol = 4
    fig.legend(handles, labels, loc="upper center", ncol=ncol, frameon=False, fontsize=7,
               bbox_to_anchor=(0.5, 0.0))
    below = -0.06 * (1 + (len(labels) + ncol - 1) // ncol)
    caption = []
    if not_drawn:
        caption.append("not drawn (no steady state): " + ", ".join(f"{k} [{v}]" for k, v in not_drawn.items()))
    if notes:
        caption.append("; ".join(f"{k}: {v}" for k, v in notes.items()))
    if caption:
        fig.text(0.01, below - 0.02, "\n".join(caption), fontsize=7, color="0.3", wrap=True, va="top")
    fig.suptitle(title, y=1.0, fontsize=10)
    return _save(fig, path, pd.DataFrame(rows, columns=["source", "field", "z", "value", "se"]))


@_styled
def plot_pressure_ratio(
    path: Path, en: float, by_width: Mapping[float, Mapping[str, Any]], z_b: float = 1.5, base_layer: float = 3.0,
    nu_c: float = c.NU_C,
) -> list[Path]:
    """p/(ρ_p T) against ν from DEM at several CG widths with f1(ν) of eq. 21 (paper Fig. 5)."""
    fig, ax = _subplots(figsize=(4.2, 3.4))
    rows = []
    nu_line = np.linspace(0.02, 0.585, 300)
    ax.plot(nu_line, c.f1(nu_line, en, nu_c), "k-", lw=1.2, label=r"$f_1(\nu)$, eq. 21")
    marks = ["o", "s", "^", "D"]
    for k, (w, prof) in enumerate(sorted(by_width.items(), reverse=True)):
        z = np.asarray(prof["z"], float)
        nu = np.asarray(prof["nu"], float)
        T = np.asarray(prof["T"], float)
        p = np.asarray(prof["p"], float)
        ok = (nu > 0.05) & (T > 0) & np.isfinite(p)
        base = ok & (z < z_b + base_layer)
        core = ok & ~base
        mk = marks[k % len(marks)]
        ax.plot(nu[core], p[core] / T[core], mk, ms=3.5, mfc="none", color=f"C{k}", label=f"DEM, w = {w:g} d")
        ax.plot(nu[base], p[base] / T[base], mk, ms=3.5, color=f"C{k}", label=f"DEM, w = {w:g} d, z < {z_b + base_layer:g} d")
        rows += [dict(w=w, z=zz, nu=a, p_over_T=b, base_region=bool(zz < z_b + base_layer))
                 for zz, a, b in zip(z[ok], nu[ok], p[ok] / T[ok])]
    ax.set_yscale("log")
    ax.set_xlabel(r"$\nu$")
    ax.set_ylabel(r"$p/(\rho_p T)$")
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path, pd.DataFrame(rows, columns=["w", "z", "nu", "p_over_T", "base_region"]))


#: One colour per e_n in the constitutive-law figures.
EN_COLOUR = {0.5: "C0", 0.6: "C2", 0.7: "C3"}


@_styled
def plot_constitutive(path: Path, scenes: Mapping[str, Mapping[str, Any]], laws: Sequence[str],
                      labels: Mapping[str, str], every: int = 6) -> list[Path]:
    """DEM / law ratios against ν (paper Fig. 5 style), one panel per law: DEM symbols with error
    bars (every ``every``-th point of the w = 1 d profile, core filled, base and top layers open),
    one colour per e_n, the law (ratio 1) as a line. ``scenes``: {id: {"en", "points"}}."""
    n = len(laws)
    fig, axes = _subplots(1, n, figsize=(2.6 * n, 2.9), sharey=False)
    axes = np.atleast_1d(axes)
    rows = []
    seen = set()
    for ax, law in zip(axes, laws):
        ax.axhline(1.0, color="k", lw=1.0)
        for sid, d in scenes.items():
            pts = d["points"]
            col = EN_COLOUR.get(round(float(d["en"]), 1), "C7")
            for region, filled in (("core", True), ("base", False), ("top", False)):
                m = (pts["region"] == region).to_numpy() & np.isfinite(pts[f"ratio_{law}"].to_numpy(float))
                idx = np.nonzero(m)[0][::every]
                if not len(idx):
                    continue
                lab = f"e_n = {d['en']:g}" if (d["en"], filled) not in seen and filled else None
                seen.add((d["en"], filled)) if filled else None
                ax.errorbar(pts["nu"].to_numpy()[idx], pts[f"ratio_{law}"].to_numpy()[idx],
                            yerr=np.nan_to_num(pts[f"ratio_{law}_se"].to_numpy()[idx]), fmt="o", ms=3,
                            mfc=col if filled else "none", color=col, ecolor=col, elinewidth=0.6, capsize=0,
                            label=lab)
                rows += [dict(scenario=sid, en=d["en"], law=law, region=region, z=z, nu=a, ratio=r, ratio_se=e)
                         for z, a, r, e in zip(pts["z"].to_numpy()[idx], pts["nu"].to_numpy()[idx],
                                               pts[f"ratio_{law}"].to_numpy()[idx],
                                               pts[f"ratio_{law}_se"].to_numpy()[idx])]
        ax.set_xlabel(r"$\nu$")
        ax.set_title(labels.get(law, law), fontsize=7)
    axes[0].set_ylabel("DEM / law")
    handles, labs = axes[0].get_legend_handles_labels()
    if handles:  # one shared legend below the panels, off the data
        fig.legend(handles, labs, loc="lower center", ncol=len(handles), frameon=False, fontsize=7,
                   bbox_to_anchor=(0.5, -0.08))
    return _save(fig, path, pd.DataFrame(rows, columns=["scenario", "en", "law", "region", "z", "nu", "ratio",
                                                        "ratio_se"]))


@_styled
def plot_stress_ratio(path: Path, series: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Spanwise-averaged s/p against z with sidewalls, with the fitted line of eq. 51 (paper Fig. 9).

    Each series: ``label``, ``z``, ``s_over_p``, optional ``se``, and the fit ``theta_deg``,
    ``h``, ``l_y``, ``mu_w``.
    """
    fig, ax = _subplots(figsize=(4.2, 3.6))
    rows = []
    for k, s in enumerate(series):
        z, r = np.asarray(s["z"], float), np.asarray(s["s_over_p"], float)
        se = np.asarray(s.get("se", np.zeros_like(r)), float)
        ax.errorbar(r, z, xerr=np.nan_to_num(se), fmt="os^Dv<>"[k % 7], ms=3, mfc="none", color=f"C{k}",
                    elinewidth=0.6, label=s["label"])
        if math.isfinite(s.get("mu_w", float("nan"))):
            zz = np.linspace(z.min(), s["h"], 50)
            ax.plot(np.tan(np.radians(s["theta_deg"])) - s["mu_w"] / s["l_y"] * (s["h"] - zz), zz, "-",
                    color=f"C{k}", lw=1)
        rows += [dict(series=s["label"], z=a, s_over_p=b, se=e) for a, b, e in zip(z, r, se)]
    ax.set_xlabel(r"$s/p$" if not any("σ_zz" in s["label"] for s in series) else r"$s/p$, $s/\sigma_{zz}$")
    ax.set_ylabel(r"$z/d$")
    ax.legend(fontsize=7, frameon=False)
    return _save(fig, path, pd.DataFrame(rows, columns=["series", "z", "s_over_p", "se"]))


@_styled
def plot_existence(path: Path, table: Sequence[Mapping[str, Any]], dem_points: Sequence[Mapping[str, Any]] = ()) -> list[Path]:
    """θ_max(e_n) per route against the DEM's steady range (paper claim 1 and 6).

    ``table`` rows: route, en, theta_max (None if no solution at any angle tried), limit.
    ``dem_points`` rows: en, theta, status ("ok" = steady DEM flow).
    """
    fig, ax = _subplots(figsize=(4.2, 3.4))
    df = pd.DataFrame(list(table), columns=["route", "en", "theta_max", "limit", "theta_lo"])
    for name, g in df.groupby("route"):
        st = route_style(name)
        g = g.sort_values("en")
        y = pd.to_numeric(g["theta_max"], errors="coerce")
        ax.plot(g["en"], y, marker="o", ms=4, **st)
        none = g[y.isna()]
        if len(none):
            lo = pd.to_numeric(none["theta_lo"], errors="coerce").fillna(20.0)
            ax.plot(none["en"], lo, "v", color=st["color"], ms=6, mfc="none", label=f"{st['label']}: none ≥ this θ")
    dem = pd.DataFrame(list(dem_points), columns=["en", "theta", "status"])
    for status, mk, lab in (("ok", "s", "DEM steady"), ("not_steady", "x", "DEM not steady")):
        d = dem[dem["status"] == status]
        if len(d):
            ax.plot(d["en"], d["theta"], mk, color="k", ms=6, mfc="none", label=lab)
    ax.set_xlabel(r"$e_n$")
    ax.set_ylabel(r"$\theta_{max}$ (deg)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, frameon=False)
    data = pd.concat([df.assign(kind="theta_max"), dem.assign(kind="dem")], ignore_index=True)
    return _save(fig, path, data)


@_styled
def plot_cost(path: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Error against wall time, log–log, per route and fidelity knob (accuracy vs cost)."""
    df = pd.DataFrame(list(rows), columns=["route", "knob", "value", "wall_s", "error", "error_kind"])
    fig, ax = _subplots(figsize=(4.4, 3.4))
    for k, ((route, knob), g) in enumerate(df.groupby(["route", "knob"])):
        g = g[(pd.to_numeric(g["error"], errors="coerce") > 0) & (pd.to_numeric(g["wall_s"], errors="coerce") > 0)]
        if g.empty:
            continue
        ax.loglog(g["wall_s"], g["error"], "-o", ms=3.5, color=f"C{k}", label=f"{route} ({knob})")
        for _, r in g.iterrows():
            ax.annotate(f"{r['value']}", (r["wall_s"], r["error"]), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("error against the finest level")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, frameon=False)
    return _save(fig, path, df)


@_styled
def plot_ladder(path: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """DEM fidelity ladder: |level − paper level| of each quantity, relative to the paper value,
    with its error bar, against the level's wall time and particle-steps (two panels, log–log),
    counted with the runs each level's run continues (``wall_s_chain``, ``particle_steps_chain``)."""
    df = pd.DataFrame(list(rows), columns=["scenario", "engine", "level", "quantity", "value", "se", "paper",
                                           "paper_se", "difference", "sigma", "rel_difference", "wall_s",
                                           "particle_steps", "wall_s_chain", "particle_steps_chain", "status"])
    fig, axes = _subplots(1, 2, figsize=(8.4, 3.4), sharey=True)
    d = df[df["level"] != "paper"].copy()
    d["abs_rel"] = pd.to_numeric(d["rel_difference"], errors="coerce").abs()
    d["rel_sigma"] = pd.to_numeric(d["sigma"], errors="coerce") / pd.to_numeric(d["paper"], errors="coerce").abs()
    for ax, xcol, xlab in zip(axes, ("wall_s_chain", "particle_steps_chain"),
                              ("wall time of the level's run (s)", "particle-steps")):
        for k, ((sid, eng, q), g) in enumerate(d.groupby(["scenario", "engine", "quantity"])):
            g = g[(pd.to_numeric(g[xcol], errors="coerce") > 0) & (g["abs_rel"] > 0)].sort_values(xcol)
            if g.empty:
                continue
            ax.errorbar(g[xcol], g["abs_rel"], yerr=np.nan_to_num(g["rel_sigma"].to_numpy()), fmt="-o", ms=3.5,
                        color=f"C{k % 10}", elinewidth=0.7, capsize=2, label=f"{q} ({sid}, {eng})")
            for _, r in g.iterrows():
                ax.annotate(str(r["level"]), (r[xcol], r["abs_rel"]), fontsize=6, xytext=(2, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # two decades: minor labels collide
        ax.set_xlabel(xlab)
    axes[0].set_ylabel("|value − paper level| / |paper level|")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=6, frameon=False)
    return _save(fig, path, df)


@_styled
def plot_layering(path: Path, series: Mapping[str, Mapping[str, Any]]) -> list[Path]:
    """Layering order ψ_z (`harness.dem.order`) and kinetic energy of DEM runs against time.

    ``series``: label → {"t": times of the ψ_z checks, "psi": ψ_z, "t_ke", "ke": the energy
    series}. The threshold of the ``ordered`` verdict is drawn dotted."""
    from harness.dem.order import ORDERED_PSI

    fig, (a1, a2) = _subplots(2, 1, figsize=(5.6, 4.6), sharex=True)
    rows = []
    for k, (lab, s) in enumerate(series.items()):
        col = f"C{k % 10}"
        a1.plot(s["t"], s["psi"], "o-", ms=3, lw=0.8, color=col, label=lab)
        a2.plot(s["t_ke"], s["ke"], "-", lw=0.8, color=col, label=lab)
        rows += [{"run": lab, "t": t, "psi": p} for t, p in zip(s["t"], s["psi"])]
    a1.axhline(ORDERED_PSI, ls=":", color="0.4", lw=0.8)
    a1.set_ylabel(r"layering order $\psi_z$")
    a1.set_ylim(0, 1)
    a2.set_ylabel("kinetic energy")
    a2.set_yscale("log")
    a2.set_xlabel(r"$t/(d/g)^{1/2}$")
    a1.legend(fontsize=6, frameon=False)
    return _save(fig, path, pd.DataFrame(rows, columns=["run", "t", "psi"]))


@_styled
def plot_headline(path: Path, panels: Sequence[tuple[str, Mapping[str, Any] | None, Mapping[str, Mapping[str, Any]]]],
                  z_b: float = 1.5) -> list[Path]:
    """The paper's Fig. 6 as the report's first figure: one row per scene (``panels``: title, DEM
    profile, {route: steady profile}), columns ν, T, u against z; DEM symbols with error bars, each
    route's line in its style, one legend below, off the data."""
    n = max(1, len(panels))
    fig, axes = _subplots(n, 3, figsize=(8.4, 2.7 * n), sharey="row", squeeze=False)
    rows, seen = [], {}
    for r, (title, dem, routes) in enumerate(panels):
        for c, (key, dem_key, label) in enumerate(FIELDS):
            ax = axes[r, c]
            if dem is not None and dem_key in dem:
                z, y = np.asarray(dem["z"], float), np.asarray(dem[dem_key], float)
                se = np.asarray(dem.get(f"{dem_key}_se", np.zeros_like(y)), float)
                keep = np.isfinite(y) & (np.asarray(dem["nu"], float) > 0.02)
                idx = np.nonzero(keep)[0][::max(1, int(keep.sum() // 40))]
                h = ax.errorbar(y[idx], z[idx], xerr=np.nan_to_num(se[idx]), **DEM_STYLE)
                seen.setdefault("DEM", h)
                rows += [dict(scene=title, source="DEM", field=key, z=zz, value=v, se=s)
                         for zz, v, s in zip(z[keep], y[keep], se[keep])]
            for name, prof in routes.items():
                if key not in ROUTE_FIELDS.get(name.split(" ")[0], (key,)):
                    continue
                st = route_style(name)
                (h,) = ax.plot(prof[key], prof["z"], **{"lw": 1.3, **st})
                seen.setdefault(st["label"], h)
                rows += [dict(scene=title, source=name, field=key, z=zz, value=v, se=np.nan)
                         for zz, v in zip(prof["z"], prof[key])]
            ax.axhline(z_b, color="0.8", lw=0.6, zorder=0)
            ax.set_xlim(left=0)
            if r == n - 1:
                ax.set_xlabel(label)
        axes[r, 0].set_ylabel(r"$z/d$")
        axes[r, 0].set_title(title, fontsize=8, loc="left")
    fig.subplots_adjust(hspace=0.4)
    fig.legend(list(seen.values()), list(seen), loc="upper center", ncol=3, frameon=False, fontsize=7,
               bbox_to_anchor=(0.5, 0.0))
    return _save(fig, path, pd.DataFrame(rows, columns=["scene", "source", "field", "z", "value", "se"]))
