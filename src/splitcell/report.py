"""Short human-readable tables of results.json (the printed end of `run` and `analyze`)."""

from __future__ import annotations

from .cells import CELLS


def _fmt(q) -> str:
    if not isinstance(q, dict) or "value" not in q:
        return str(q)
    v, e, u = q.get("value"), q.get("error"), q.get("unit", "")
    if u == "1":  # dimensionless: no unit printed ("2.693e+09 sphere-steps", not "2.693e+09 1 sphere-steps")
        u = ""
    if v is None:
        return q.get("note", "not measured")
    if isinstance(v, (list, tuple)):
        return f"{len(v)} values {u}"
    err = f" +- {e:.2g}" if isinstance(e, (int, float)) and e is not None else ""
    return f"{v:.4g}{err} {u}".rstrip()


ROWS = [
    ("shear_zone", "R_c_m", "shear zone centre R_c"),
    ("shear_zone", "W_m", "shear zone width W"),
    ("shear_zone", "gamma_dot_max_surface_per_s", "peak surface shear rate"),
    ("shear_zone", "packing_fraction_bulk", "bulk packing fraction"),
    ("surface", "theta_av_deg", "surface theta_av"),
    ("surface", "S", "surface S"),
    ("surface", "D", "surface D"),
    ("bulk", "theta_av_deg", "bulk theta_av"),
    ("bulk", "S", "bulk S"),
    ("bulk", "D", "bulk D"),
    ("orientation.surface_optical", "theta_av_deg", "surface theta_av (optical)"),
    ("orientation.bulk_xray", "theta_av_deg", "bulk theta_av (X-ray)"),
    ("torque", "M_inf_Nm", "stationary torque M_inf (raw)"),
    ("torque", "M_inf_corrected_Nm", "M_inf of M - dL_z/dt"),
    ("torque", "gamma_trans", "transient strain gamma_trans"),
    ("torque", "M_max_over_M_inf", "M_max / M_inf (fitted)"),
    ("torque", "M_max_measured", "M_max / M_inf (measured)"),
    ("strain", "nominal_reached", "nominal strain reached"),
]
ROWS[-1:-1] = [row for cell in CELLS.values() for row in cell.report_rows]  # each cell's own sections


def format_results(res: dict) -> str:
    lines = [f"results of {res.get('scene', '?')} ({res.get('device', '?')})"]
    for section, key, label in ROWS:
        sec = res
        for part in section.split("."):
            sec = sec.get(part) if isinstance(sec, dict) else None
        q = sec.get(key) if isinstance(sec, dict) else None
        if q is not None:
            lines.append(f"  {label:32s} {_fmt(q)}")
    bands = res.get("bands", {}).get("bands") if isinstance(res.get("bands"), dict) else None
    if bands:
        lines.append(f"  {len(bands)} surface bands: r (m), gamma_dot (1/s), I, theta_av (deg), S, tracer samples")
        for b in bands:
            tr = b.get("tracers") or {}
            cells = [_fmt(b.get(k)).split(" ")[0] for k in ("r_m", "gamma_dot_per_s", "I")]
            cells += [
                "n/f" if not tr.get(k) or tr[k].get("value") is None else f"{tr[k]['value']:.4g}" for k in ("theta_av_deg", "S")
            ]
            lines.append("    " + "  ".join(f"{c:>9s}" for c in cells) + f"  {tr.get('samples', '-')}")
    tq = res.get("torque") if isinstance(res.get("torque"), dict) else {}
    if tq.get("headline"):
        lines.append(f"  torque fit on the {tq['headline']} curve" + ("" if tq["headline"] == "corrected" else " (no angular_momentum_z: raw only)")
                     + ("" if (tq.get(tq["headline"]) or {}).get("plateau", {}).get("found", True) else "; NO plateau found by the drift test"))
    cost = res.get("cost", {})
    if cost:
        lines.append(f"  cost: {_fmt(cost.get('wall_s'))} wall, {_fmt(cost.get('sphere_steps'))} sphere-steps")
    return "\n".join(lines)
