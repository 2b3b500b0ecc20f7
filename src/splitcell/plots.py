"""PNG plots of analysis results (matplotlib, Agg canvas; pyplot is never imported).

Every function takes the results dict written by analysis.analyze_run (results.json) and a
path, draws only what is present, and returns the written path (None when there is nothing to
draw). Units: r in m (plotted in mm), shear rates in 1/s, angles in deg.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def _fig(w: float = 6.4, h: float = 4.2, nrows: int = 1, ncols: int = 1):
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _arr(x) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in (x or [])], float)


def _val(q) -> float:
    v = (q or {}).get("value") if isinstance(q, dict) else None
    return np.nan if v is None else float(v)


def _err(q) -> float:
    v = (q or {}).get("error") if isinstance(q, dict) else None
    return np.nan if v is None else float(v)


def _erf(r, rc, w):
    from scipy.special import erf

    return 0.5 + 0.5 * erf((rc - r) / w)


def plot_shear_zone(res: dict, path: Path) -> str | None:
    """omega(r)/Omega at the surface and at several depths with their erf fits (left) and the
    surface shear rate (fit and finite differences) with the 10% borders (right)."""
    sz = res.get("shear_zone") or {}
    sp = sz.get("surface_profile")
    if not sp:
        return None
    fig, ax = _fig(11, 4.2, 1, 2)
    a, b = ax[0]
    r = _arr(sp["r_m"])
    rr = np.linspace(0, np.nanmax(r) if len(r) else 1.0, 300)
    a.errorbar(1e3 * r, _arr(sp["omega_over_Omega"]), _arr(sp["error"]), fmt="o", ms=3, color="k", label="surface")
    rc, w = _val(sz.get("R_c_m")), _val(sz.get("W_m"))
    if np.isfinite(rc) and np.isfinite(w):
        a.plot(1e3 * rr, _erf(rr, rc, w), "k-", label=f"fit R_c={1e3 * rc:.1f} mm, W={1e3 * w:.1f} mm")
    depths = sz.get("depths") or []
    pick = depths[:: max(1, math.ceil(len(depths) / 5))]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for c, dp in zip(colors, pick):
        rd = _arr(dp["r_m"])
        a.errorbar(1e3 * rd, _arr(dp["omega_over_Omega"]), _arr(dp["error"]), fmt="s", ms=2.5, color=c, alpha=0.7,
                   label=f"depth {1e3 * dp['depth_m']:.0f} mm")
        rcd, wd = _val(dp.get("R_c_m")), _val(dp.get("W_m"))
        if np.isfinite(rcd) and np.isfinite(wd):
            a.plot(1e3 * rr, _erf(rr, rcd, wd), "-", color=c, lw=1)
    for key, ls in (("borders_fit", "--"), ("borders_fd", ":")):
        bd = sz.get(key) or {}
        for side in ("inner_m", "outer_m"):
            v = _val(bd.get(side))
            if np.isfinite(v):
                a.axvline(1e3 * v, color="grey", ls=ls, lw=1)
                b.axvline(1e3 * v, color="grey", ls=ls, lw=1)
    a.set_xlabel("r (mm)")
    a.set_ylabel(r"$\omega/\Omega$")
    a.set_title("angular velocity profile (dashed: 10% borders of the fit, dotted: of the data)", fontsize=8)
    a.legend(fontsize=6)
    fd = sz.get("shear_rate_fd") or {}
    if fd.get("r_m"):
        b.plot(1e3 * _arr(fd["r_m"]), _arr(fd["gamma_dot_per_s"]), "o", ms=3, color="k", label="finite differences")
    om = abs(res.get("run", {}).get("omega_rad_s") or 1.0)
    if np.isfinite(rc) and np.isfinite(w):
        b.plot(1e3 * rr, om * rr / (math.sqrt(math.pi) * w) * np.exp(-(((rr - rc) / w) ** 2)), "k-", label="erf fit")
    b.set_xlabel("r (mm)")
    b.set_ylabel(r"$\dot\gamma = -r\,d\omega/dr$ (1/s)")
    b.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    return str(path)


def log_axis(axis, lo: float, hi: float) -> None:
    """A log axis (the x or y Axis object) whose tick labels do not overlap: labels only on the
    major ticks, 1-2-5 per decade over up to 2 decades, every decade up to 6, every few beyond,
    plain numbers (%g); minor ticks unlabelled (issue 18 item 5)."""
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

    decades = math.log10(hi / lo) if lo > 0 and hi > lo else 1.0
    if decades <= 2.0:
        subs = (1.0, 2.0, 5.0)
    else:
        subs = (1.0,)
    numdecs = max(1, int(math.ceil(decades / 6.0)))
    axis.set_major_locator(LogLocator(base=10.0 ** numdecs if decades > 6 else 10.0, subs=subs))
    axis.set_major_formatter(FormatStrFormatter("%g"))
    axis.set_minor_locator(LogLocator(base=10.0, subs=np.arange(2, 10) * 1.0))
    axis.set_minor_formatter(NullFormatter())


def _bands_fig(res: dict):
    bl = (res.get("bands") or {}).get("bands") or []
    pts = []
    for b in bl:
        t = b.get("tracers") or {}
        g = _val(b.get("gamma_dot_per_s"))
        if np.isfinite(g) and g > 0:
            pts.append((g, _err(b.get("gamma_dot_per_s")), _val(t.get("theta_av_deg")), _err(t.get("theta_av_deg")), _val(t.get("S")), _err(t.get("S"))))
    if not pts:
        return None
    p = np.array(pts, float)
    fig, ax = _fig(9, 3.8, 1, 2)
    lo, hi = float(np.min(p[:, 0])), float(np.max(p[:, 0]))
    for a, col, lab in ((ax[0][0], 2, r"$\theta_{av}$ (deg)"), (ax[0][1], 4, "S")):
        a.errorbar(p[:, 0], p[:, col], yerr=p[:, col + 1], xerr=p[:, 1], fmt="o", ms=4, color="k", capsize=2)
        a.set_xscale("log")
        a.set_xlim(lo / 1.3, hi * 1.3)
        log_axis(a.xaxis, lo / 1.3, hi * 1.3)
        a.set_xlabel(r"$\dot\gamma$ (1/s)")
        a.set_ylabel(lab)
    ax[0][0].axhline(0, color="grey", lw=0.5)
    return fig


def plot_bands(res: dict, path: Path) -> str | None:
    """theta_av and S of the tracers against the band shear rate (log x), as the paper's Fig. 2."""
    fig = _bands_fig(res)
    if fig is None:
        return None
    fig.savefig(path, dpi=120)
    return str(path)


def _torque_fig(res: dict):
    tq = res.get("torque") or {}
    cv = tq.get("curve")
    if not cv:
        return None
    g = _arr(cv["strain"])
    raw = _arr(cv.get("M_Nm")) if cv.get("M_Nm") else _arr(cv["M_tilde"])
    unit = "N m" if cv.get("M_Nm") else "1"
    cor = _arr(cv["M_corrected_Nm"]) if cv.get("M_corrected_Nm") else None
    head = tq.get("headline", "raw")
    fig, ax = _fig(11, 4.0, 1, 2)
    a, b = ax[0]
    a.plot(g, raw, "-", color="tab:grey", lw=1, label="raw disc torque M")
    m_inf = _val(tq.get("M_inf_Nm"))
    if np.isfinite(m_inf) and unit == "N m":
        a.axhline(m_inf, color="tab:grey", ls="--", lw=0.8)
    if cor is not None:
        a.plot(g, cor, "-", color="tab:blue", lw=1, label=r"corrected $M - dL_z/dt$ (on the walls)")
        mc = _val(tq.get("M_inf_corrected_Nm"))
        if np.isfinite(mc):
            a.axhline(mc, color="tab:blue", ls="--", lw=0.8, label=r"$M_\infty$ (plateau)")
    else:
        a.text(0.98, 0.02, "no angular_momentum_z: raw torque only", transform=a.transAxes, ha="right", va="bottom", fontsize=7)
    a.set_xlabel(f"strain ({tq.get('strain')})")
    a.set_ylabel(f"torque ({unit})")
    a.legend(fontsize=7)
    # the headline's excess over the reference (or over 1), log scale, with the fit and the measured M_max
    mt = _arr(cv["M_tilde_corrected"]) if head == "corrected" and cv.get("M_tilde_corrected") else _arr(cv["M_tilde"])
    rk = "reference_M_tilde_corrected" if head == "corrected" and cv.get("reference_M_tilde_corrected") else "reference_M_tilde"
    ref = _arr(cv.get(rk)) if cv.get(rk) else None
    y = mt - ref if ref is not None else mt - 1.0
    ok = np.isfinite(y) & (y > 0)
    b.semilogy(g[ok], y[ok], ".", ms=3, color="tab:blue" if head == "corrected" else "k",
               label=f"{head} excess" + (" over the reference" if ref is not None else " over 1"))
    mm, gt = _val(tq.get("M_max_over_M_inf")), _val(tq.get("gamma_trans"))
    if np.isfinite(mm) and np.isfinite(gt) and mm > 1:
        gg = np.linspace(0, np.nanmax(g), 200)
        b.semilogy(gg, (mm - 1) * np.exp(-gg / gt), "r-", lw=1.5,
                   label=rf"fit $\gamma_{{trans}}$={gt:.3g}$\pm${_err(tq.get('gamma_trans')):.2g}, $\widetilde M_{{max}}$={mm:.3g}$\pm${_err(tq.get('M_max_over_M_inf')):.2g}")
    mq = tq.get("M_max_measured") or {}
    mv, me, at = _val(mq), _err(mq), mq.get("at_strain") if isinstance(mq, dict) else None
    if np.isfinite(mv) and mv > 1 and at is not None:
        b.errorbar([at], [mv - 1], yerr=[[min(me, 0.9 * (mv - 1)) if np.isfinite(me) else 0], [me if np.isfinite(me) else 0]],
                   fmt="D", ms=7, color="tab:orange", mec="k", capsize=3, label=rf"measured $\widetilde M_{{max}}$={mv:.3g}$\pm${me:.2g}")
    x_hi = float(np.nanmax(g)) if len(g) else 1.0
    if np.isfinite(gt) and gt > 0:  # the transient and a little plateau: 8 gamma_trans (the noise floor beyond says nothing more)
        x_hi = min(x_hi, 8.0 * gt)
        b.set_xlim(0.0, x_hi)
    vis = ok & (g <= x_hi)
    if np.any(vis):
        b.set_ylim(0.5 * np.nanmin(y[vis]), 2.0 * max(np.nanmax(y[vis]), mm - 1 if np.isfinite(mm) else 0))
    b.set_xlabel(f"strain ({tq.get('strain')})")
    b.set_ylabel(r"$\widetilde M - \widetilde M_{ref}$" if ref is not None else r"$\widetilde M - 1$")
    b.legend(fontsize=7)
    return fig


def plot_torque(res: dict, path: Path) -> str | None:
    """The raw disc torque and the torque less dL_z/dt against strain with their plateaus (left),
    and the headline curve's excess torque on a log scale with the fitted line and the measured
    M~_max (right)."""
    fig = _torque_fig(res)
    if fig is None:
        return None
    fig.savefig(path, dpi=120)
    return str(path)


def plot_orientation_evolution(res: dict, path: Path) -> str | None:
    """Probability density of theta against strain (colour), theta_av(strain) on top, and
    S(strain) below, as the paper's Fig. 4."""
    oe = res.get("orientation_evolution") or {}
    if not oe.get("strain_edges"):
        return None
    se, te = _arr(oe["strain_edges"]), _arr(oe["theta_edges_deg"])
    dens = np.array([[np.nan if v is None else v for v in row] for row in oe["density_per_deg"]], float)
    fig, ax = _fig(6.4, 6.0, 2, 1)
    a, b = ax[0][0], ax[1][0]
    mesh = a.pcolormesh(se, te, np.ma.masked_invalid(dens.T), shading="flat", cmap="viridis")
    fig.colorbar(mesh, ax=a, label="probability density (1/deg)")
    sc = 0.5 * (se[1:] + se[:-1])
    th = np.array([_val(x) for x in oe["theta_av_deg"]])
    the = np.array([_err(x) for x in oe["theta_av_deg"]])
    a.errorbar(sc, th, the, fmt="o", ms=3, color="w", mec="k", capsize=2, label=r"$\theta_{av}$")
    a.set_ylabel(r"$\theta$ (deg)")
    a.set_ylim(-90, 90)
    a.legend(fontsize=7, loc="lower right")
    s = np.array([_val(x) for x in oe["S"]])
    s_e = np.array([_err(x) for x in oe["S"]])
    b.errorbar(sc, s, s_e, fmt="o-", ms=3, color="k", capsize=2)
    b.set_xlabel(f"strain ({oe.get('strain')})")
    b.set_ylabel("S")
    b.set_xlim(se[0], se[-1])
    fig.savefig(path, dpi=120)
    return str(path)


def plot_packing(res: dict, path: Path) -> str | None:
    """shear_zone.packing_evolution: the bulk's and the shear zone's packing fraction against
    strain (mean +- standard error per strain bin), with the drive start's and the steady
    window's bulk values as lines: does the bed compact or dilate under shear?"""
    sz = res.get("shear_zone") or {}
    pe = sz.get("packing_evolution") or {}
    if not pe.get("strain_edges"):
        return None
    se = _arr(pe["strain_edges"])
    sc = 0.5 * (se[1:] + se[:-1])
    fig, ax = _fig(6.4, 4.0)
    a = ax[0][0]
    for key, colour, label in (("bulk", "k", "bulk"), ("zone", "tab:red", r"shear zone, $|r - R_c| < W$")):
        vals = pe.get(key)
        if isinstance(vals, list) and vals:
            a.errorbar(sc, [_val(q) for q in vals], [_err(q) for q in vals], fmt="o-", ms=3, color=colour, capsize=2, label=label)
    ds = ((res.get("drive_start") or {}).get("packing_fraction_bulk") or {}).get("value")
    if ds is not None:
        a.axhline(ds, color="tab:blue", ls="--", lw=1.5, label="bulk at the drive start")
    st = _val(sz.get("packing_fraction_bulk"))
    if np.isfinite(st):
        a.axhline(st, color="tab:grey", ls=":", lw=1.5, label="bulk, steady window")
    a.set_xlabel(f"strain ({pe.get('strain')})")
    a.set_ylabel("packing fraction")
    a.set_xlim(se[0], se[-1])
    a.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    return str(path)


def plot_all(res: dict, out_dir: str | Path) -> list[str]:
    """Write every plot the results support into out_dir; return the written paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fun in (("shear_zone.png", plot_shear_zone), ("bands.png", plot_bands), ("torque.png", plot_torque),
                      ("orientation_evolution.png", plot_orientation_evolution), ("packing.png", plot_packing)):
        p = fun(res, out / name)
        if p:
            written.append(p)
    return written


def plot_comparison(rows: list[dict], out_dir: str | Path) -> dict:
    """theta_av against L/d and theta_av against S (surface, bulk, band mean) of several runs:
    theta_vs_aspect.png and theta_vs_S.png in out_dir; returns their paths."""
    out = Path(out_dir)
    series = (("surface", "o", "tab:blue"), ("bulk", "s", "tab:red"), ("bands", "^", "tab:green"))

    def col(name):
        return np.array([np.nan if r.get(name) is None else float(r[name]) for r in rows], float)

    files = {}
    fig, ax = _fig(5.5, 4.0)
    a = ax[0][0]
    x = col("aspect_ratio")
    for k, (name, mk, c) in enumerate(series):
        a.errorbar(x + 0.03 * (k - 1), col(f"{name}_theta_av_deg"), col(f"{name}_theta_av_err"), fmt=mk, color=c, capsize=2, label=name)
    a.set_xlabel("L/d")
    a.set_ylabel(r"$\theta_{av}$ (deg)")
    a.legend(fontsize=7)
    fig.savefig(out / "theta_vs_aspect.png", dpi=120)
    files["theta_vs_aspect"] = str(out / "theta_vs_aspect.png")
    fig, ax = _fig(5.5, 4.0)
    a = ax[0][0]
    for name, mk, c in series:
        a.errorbar(col(f"{name}_S"), col(f"{name}_theta_av_deg"), col(f"{name}_theta_av_err"), col(f"{name}_S_err"), fmt=mk, color=c, capsize=2, label=name)
    a.set_xlabel("S")
    a.set_ylabel(r"$\theta_{av}$ (deg)")
    a.legend(fontsize=7)
    fig.savefig(out / "theta_vs_S.png", dpi=120)
    files["theta_vs_S"] = str(out / "theta_vs_S.png")
    return files


def plot_ensemble_torque(ens: dict, path: Path) -> str | None:
    """The seed-ensemble mean torque curve with its standard error band (analysis.ensemble_runs)."""
    tc = ens.get("torque_curve") or {}
    if not tc.get("strain"):
        return None
    g, m, e = _arr(tc["strain"]), _arr(tc["mean"]), _arr(tc["se"])
    fig, ax = _fig(6.4, 4.0)
    a = ax[0][0]
    a.fill_between(g, m - e, m + e, color="tab:blue", alpha=0.3, lw=0, label="standard error over seeds")
    a.plot(g, m, "-", color="tab:blue", lw=1.2, label=f"mean of N = {ens.get('n')} seeds ({tc.get('curve')})")
    a.axhline(1, color="grey", lw=0.5)
    a.set_xlabel(f"strain ({tc.get('strain_axis')})")
    a.set_ylabel(r"$\widetilde M$")
    a.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    return str(path)
