"""Mutation check: targeted one-line breaks of the physics and the measurement path, each of which
the test suite must catch.

Each mutation replaces one exact string (it must occur once) in a temporary copy of the tree
(src/, kernels/, tests/, scenes/, campaigns/, benchmarks/, pyproject.toml; the copy's kernels/ is linked into
its src/splitcell/ so that `import splitcell.kernels` loads the mutated kernels, and PYTHONPATH
puts the copy's src/ first), then runs only the tests mapped to it (files or test ids, `pytest -x`), so a full
check costs minutes rather than the whole suite per mutation. A mutation is "caught" when pytest
fails (exit status 1), "survived" when it passes (exit status 0), "error" otherwise (collection
or usage errors: looked at by hand). The copy is imported, not the installed tree: each run
first prints where splitcell and splitcell.kernels come from and the record checks it.

    python benchmarks/mutations.py                  # all, JSON to benchmarks/results/mutations.json
    python benchmarks/mutations.py --only e_in_sign tangential_damping
    python benchmarks/mutations.py --list
    python benchmarks/mutations.py --baseline       # the unmutated copy passes every mapped test

Writes the record (mutation, file, the line before and after, mapped tests, outcome, the failing
tests, seconds) as JSON and prints a Markdown table (docs/mutations.md holds the last one).
Mutations of kernels/ recompile one Warp module (10-30 s on 2 CPU cores) into the user's kernel
cache under a new hash; the unmutated modules stay cached.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (id, file, old, new, test files, what it breaks)
MUTATIONS = [
    ("e_in_sign", "src/splitcell/frames.py", "    out[:, 1] = (0.0 + a0 * -cx) + a1 * -cy", "    out[:, 1] = (0.0 + a0 * cx) + a1 * cy",
     ["tests/test_frames.py::test_order_and_tracers_recover_theta_S_and_sign[10.0-2.0]"], "split-bottom frame: e_in points away from the axis (theta_av sign)"),
    ("omega_sign_ignored", "src/splitcell/measure.py", "self.omega_sign = 1.0 if scene.drive.omega >= 0 else -1.0",
     "self.omega_sign = 1.0", ["tests/test_frames.py::test_order_and_tracers_recover_theta_S_and_sign[10.0--2.0]"], "split-bottom frame: e_flow = e_phi even for Omega < 0"),
    ("omega_of_grain_sign", "src/splitcell/measure.py", "(x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])",
     "(x[:, 1] * v[:, 0] - x[:, 0] * v[:, 1])", ["tests/test_frames.py::test_rigid_rotation_omega_equals_Omega[1.5]"], "omega = v_phi / r with the wrong sign"),
    ("inplane_angle_sign", "src/splitcell/frames.py", "th = np.degrees(np.arctan2(li * flip, lf * flip))",
     "th = np.degrees(np.arctan2(-li * flip, lf * flip))", ["tests/test_frames.py::test_order_and_tracers_recover_theta_S_and_sign[10.0-2.0]"], "tracer in-plane angle sign"),
    ("director_angle_sign", "src/splitcell/order.py", "theta = float(wrap_deg(math.degrees(math.atan2(n[1], n[0]))))",
     "theta = float(wrap_deg(math.degrees(math.atan2(-n[1], n[0]))))", ["tests/test_analysis.py::test_order_tensor_recovers_S_D_and_signed_angle"],
     "order tensor: theta_av of the director with the wrong sign"),
    ("gamma_dot_max_formula", "src/splitcell/cells/split_bottom_analysis.py", "lambda p: abs(om) * p[0] / (math.sqrt(math.pi) * p[1])",
     "lambda p: abs(om) * p[0] / (math.pi * p[1])", ["tests/test_frames.py::test_sampler_fields_recover_the_erf_profile[2.0]"], "surface shear rate of the erf fit"),
    ("couette_gradient_sign", "src/splitcell/cells/couette.py", "ell = np.column_stack([axes[:, 0], axes[:, 2], axes[:, 1]])",
     "ell = np.column_stack([axes[:, 0], -axes[:, 2], axes[:, 1]])", ["tests/test_couette_analysis.py"],
     "Couette frame: the gradient axis flipped (theta_av sign)"),
    ("couette_vx_sign", "src/splitcell/cells/couette.py", '"vx_sum": binned(v[ok, 0])', '"vx_sum": binned(-v[ok, 0])',
     ["tests/test_couette_analysis.py"], "Couette velocity profile sign (shear rate)"),
    ("couette_inertial_number", "src/splitcell/cells/couette_analysis.py", "self.profile.shear_rate * d * math.sqrt(rho / s_m),",
     "self.profile.shear_rate * d * math.sqrt(rho / P),", ["tests/test_couette_analysis.py"],
     "I from the target pressure instead of the measured normal stress"),
    ("couette_mu", "src/splitcell/cells/couette_analysis.py", 'out["mu_wall"] = _q(*ratio_of_means(tau, sig, brows),',
     'out["mu_wall"] = _q(*ratio_of_means(tau, np.full_like(sig, run.P), brows),',
     ["tests/test_couette_analysis.py"], "mu from the target pressure instead of the measured normal stress"),
    ("couette_plate_direction", "kernels/integrate.py", "                sgn = float(-1.0)\n", "                sgn = float(1.0)\n",
     ["tests/test_couette.py::test_tiny_couette_grains_tilt_toward_the_extensional_axis"], "bottom plate moves with the top plate (no shear)"),
    ("spring_rotation_dropped", "kernels/contact_law.py", "    xi = rotate_spring(xi_old, n) + v_t * dt",
     "    xi = xi_old + v_t * dt", ["tests/test_tangential.py::test_spring_turns_with_a_rolling_pair"], "tangential spring not rotated onto the new tangent plane"),
    ("spring_rotation_shrinks", "kernels/contact_law.py", "        return t * (mag / tl)", "        return t",
     ["tests/test_tangential.py::test_spring_turns_with_a_rolling_pair"], "spring projected without keeping its length"),
    ("tangential_damping_factor", "kernels/contact_law.py", "eta_t = p.alpha * wp.sqrt(2.0 / 3.0 * s_t * m_eff)",
     "eta_t = p.alpha * wp.sqrt(1.0 * s_t * m_eff)", ["tests/test_tangential.py::test_stuck_sphere_tangential_oscillation"], "tangential damping factor 2/3 -> 1"),
    ("mindlin_stiffness", "kernels/contact_law.py", "    s_t = 8.0 * p.g_star * sd", "    s_t = 6.0 * p.g_star * sd",
     ["tests/test_tangential.py::test_stuck_sphere_tangential_oscillation"], "Mindlin stiffness 8 G* sqrt(R* delta) -> 6 G* ..."),
    ("coulomb_limit", "kernels/contact_law.py", "    ft_max = p.mu * fn", "    ft_max = 1.2 * p.mu * fn",
     ["tests/test_contact_physics.py::test_tangential_spring_mindlin_and_coulomb"], "Coulomb limit 20% high"),
    ("normal_dashpot_sign", "kernels/contact_law.py", "    fn = k_n * delta * wp.sqrt(delta) - eta_n * v_n",
     "    fn = k_n * delta * wp.sqrt(delta) + eta_n * v_n", ["tests/test_contact_physics.py::test_pair_restitution"], "normal dashpot adds energy"),
    ("hertz_stiffness", "kernels/contact_law.py", "    k_n = 4.0 / 3.0 * p.e_star * wp.sqrt(r_eff)\n    v_n = wp.dot(v_rel, n)",
     "    k_n = 1.0 * p.e_star * wp.sqrt(r_eff)\n    v_n = wp.dot(v_rel, n)", ["tests/test_contact_physics.py::test_kernel_hertz_force_table"], "Hertz stiffness 4/3 E* sqrt(R*) -> E* sqrt(R*)"),
    ("wall_velocity_dropped", "kernels/walls.py", "            v_rel = v[i] + wp.cross(w[i], ci) - v_wall",
     "            v_rel = v[i] + wp.cross(w[i], ci)", ["tests/test_contact_physics.py::test_disc_torque_sliding_sphere"], "the turning disc's surface velocity ignored"),
    ("wall_lever_arm_sign", "kernels/walls.py", "            ci = -(ri - delta) * n", "            ci = (ri - delta) * n",
     ["tests/test_tangential.py::test_stuck_sphere_tangential_oscillation"], "wall contact point on the far side of the sphere"),
    ("pair_lever_arm_sign", "kernels/spheres.py", "ci = -(ri - 0.5 * delta) * n  # lever arm", "ci = (ri - 0.5 * delta) * n  # lever arm",
     ["tests/test_tangential.py"], "pair contact point on the far side of the sphere"),
    ("pair_torque_sign", "kernels/spheres.py", "            t += wp.cross(ci, fc)", "            t -= wp.cross(ci, fc)",
     ["tests/test_contact_physics.py::test_oblique_collision_conserves_momentum"], "contact torque with the wrong sign"),
    ("gravity_sign", "kernels/integrate.py", "vn = v[i] + (force[i] * inv_mass[i] + gravity) * dt",
     "vn = v[i] + (force[i] * inv_mass[i] - gravity) * dt", ["tests/test_contact_physics.py::test_static_overlap_under_gravity"], "gravity points up"),
    ("glued_disc_velocity", "kernels/integrate.py", "v[i] = wp.vec3(-disc_omega * pn[1], disc_omega * pn[0], 0.0)",
     "v[i] = wp.vec3(disc_omega * pn[1], -disc_omega * pn[0], 0.0)", ["tests/test_negative_omega.py"],
     "glued disc grains carry the opposite surface velocity"),
    ("disc_angle_sign", "src/splitcell/drive.py", "            a = self.omega * s\n", "            a = abs(self.omega) * s\n",
     ["tests/test_negative_omega.py"], "the disc turns the same way for Omega < 0"),
    ("disc_angle_ramp", "src/splitcell/drive.py", "                a = 0.5 * self.omega * self.ramp + self.omega * (s - self.ramp)",
     "                a = abs(self.omega) * self.ramp + self.omega * (s - self.ramp)", ["tests/test_negative_omega.py"],
     "the ramp's angle wrong (abs(Omega) ramp instead of Omega ramp / 2)"),
    ("static_refusal_tail", "src/splitcell/stability.py", "FORCE_TAIL = 5.0", "FORCE_TAIL = 1.0",
     ["tests/test_refusals.py::test_static_bed_weight_refused_and_the_named_modulus_is_enough"], "static check ignores the force tail (5 x the mean)"),
    ("energy_fix_unchecked", "src/splitcell/stability.py", "        if u2 <= lift2:\n            return ok",
     "        if True:\n            return ok", ["tests/test_refusals.py::test_initial_energy_refused_and_both_named_fixes_are_enough"], "the named overlap is not checked on the rebuilt layout"),
    ("fix_rounded_to_nearest", "src/splitcell/quantities.py", "    return _rounded(x, digits, math.ceil)",
     "    return _rounded(x, digits, round)", ["tests/test_refusals.py::test_couette_pressure_refused_and_the_named_modulus_is_enough", "tests/test_refusals.py::test_cloud_above_the_container_refused_and_the_named_height_is_enough"], "an 'at least' fix rounded to the nearest"),
    ("ratio_error_no_covariance", "src/splitcell/stats.py", "    resid = [(float(np.mean(num[b])) - R * float(np.mean(den[b]))) / C for b in blocks if len(b)]",
     "    resid = [float(np.mean(num[b])) / C for b in blocks if len(b)]", ["tests/test_stats.py"],
     "mu_wall error from the numerator alone (no propagation of the denominator, no covariance)"),
    ("inertial_correction_sign", "src/splitcell/cells/split_bottom_analysis.py",
     'out["corrected"] = _plateau_of(t, gamma, ic.corrected[sel], frac, "corrected", win)',
     'out["corrected"] = _plateau_of(t, gamma, (M_all + ic.dLdt)[sel], frac, "corrected", win)',
     ["tests/test_torque_analysis.py::test_spin_up_corrected_curve_is_the_wall_torque"],
     "torque on the walls taken as M + dL_z/dt (the inertial part added, not removed)"),
    ("plateau_from_drive_start", "src/splitcell/cells/split_bottom_analysis.py", "        p_from = float(plat.start)",
     "        p_from = float(gamma[0])", ["tests/test_torque_analysis.py"],
     "M_inf over the whole drive, the transient included, not over the drift-tested plateau"),
    ("picture_velocity_sign", "src/splitcell/cells/couette.py", "    u = np.clip(fr.grain_v[g[free], 0] / V, -1.0, 1.0)",
     "    u = np.clip(-fr.grain_v[g[free], 0] / V, -1.0, 1.0)", ["tests/test_couette.py::test_couette_picture_shows_the_shear"],
     "Couette picture coloured by -v_x (the shear drawn upside down)"),
    # session 6: the folded series row (kernels/observe.py), the isotropy bound and the compaction's rotation
    # (simulation.py), the checks of the cost-saving choices and the time to result (paper.py), the
    # ensemble's scene comparison and drive-start values (analysis.py), the step's host copy and the
    # resumed run's timings (runner.py)
    ("sphere_lz_spin_dropped", "kernels/observe.py",
     "    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0])) + wp.float64(0.4) * m * r * r * wp.float64(w[2])",
     "    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0]))",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "a sphere's L_z without its spin I w_z (orbital part only)"),
    ("clump_lz_spin_dropped", "kernels/observe.py",
     "    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0])) + wp.float64(l[2])",
     "    return m * (px * wp.float64(v[1]) - py * wp.float64(v[0]))",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "a clump's L_z without its spin angular momentum l_z"),
    ("sphere_lz_low_position_dropped", "kernels/observe.py",
     "    py = wp.float64(x[1]) + wp.float64(x_lo[1])\n    r = wp.float64(radius)",
     "    py = wp.float64(x[1])\n    r = wp.float64(radius)",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "a sphere's L_z lever arm without the low-order position part (y = hi only)"),
    ("clump_lz_low_position_dropped", "kernels/observe.py",
     "    px = wp.float64(x[0]) + wp.float64(x_lo[0])\n    py = wp.float64(x[1]) + wp.float64(x_lo[1])\n    return",
     "    px = wp.float64(x[0])\n    py = wp.float64(x[1]) + wp.float64(x_lo[1])\n    return",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "a clump's L_z lever arm without the low-order position part (x = hi only)"),
    ("series_overlap_summed", "kernels/observe.py", "        wp.atomic_max(out, OVERLAP, wp.float64(ov))",
     "        wp.atomic_add(out, OVERLAP, wp.float64(ov))",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "the largest overlap slot: the threads' maxima summed, not maxed"),
    ("series_overlap_last_not_max", "kernels/observe.py", "            ov = wp.max(ov, max_overlap[i])",
     "            ov = max_overlap[i]", ["tests/test_host_loop.py"],
     "a thread's largest overlap: the last sphere of its stride, not the largest (GPU scenes: n > threads)"),
    ("series_builds_per_thread", "kernels/observe.py",
     "        if t == 0:\n            out[BUILDS] = wp.float64(build_counter[0])",
     "        wp.atomic_add(out, BUILDS, wp.float64(build_counter[0]))",
     ["tests/test_host_loop.py::test_series_row_folds_lz_overlap_and_builds_into_one_reduction"],
     "the neighbour-build count added once per thread"),
    ("isotropy_bound_over_n", "src/splitcell/simulation.py", "        bound = float(tolerance) + 3.0 / math.sqrt(max(n, 1))",
     "        bound = float(tolerance) + 3.0 / max(n, 1)",
     ["tests/test_compaction_rotation.py::test_isotropy_check_bound_against_analytic_orders"],
     "isotropy bound's sampling allowance 3/N instead of 3/sqrt(N)"),
    ("isotropy_comparison_sign", "src/splitcell/simulation.py", '"within": bool(departure <= bound)',
     '"within": bool(departure >= bound)',
     ["tests/test_compaction_rotation.py::test_isotropy_check_bound_against_analytic_orders"],
     "isotropy check: within when above the bound"),
    ("compaction_rotation_swapped", "src/splitcell/simulation.py",
     'if m.clump_count and scene.fill.compaction_rotation == "frozen":',
     'if m.clump_count and scene.fill.compaction_rotation != "frozen":',
     ["tests/test_compaction_rotation.py::test_compaction_rotation_frozen_stays_frozen_and_free_turns"],
     "compaction_rotation: frozen turns the clumps, free freezes them"),
    ("check_error_one_side", "src/splitcell/paper.py",
     'd, e, thr, dof = b.value - a.value, math.hypot(a.error, b.error), pool["threshold"], pool["dof"]',
     'd, e, thr, dof = b.value - a.value, b.error, pool["threshold"], pool["dof"]', ["tests/test_paper_checks.py"],
     "a check's combined error without the reference's error"),
    ("check_verdict_comparison", "src/splitcell/paper.py",
     'else ("insensitive" if abs(z) <= thr else "sensitive"))',
     'else ("insensitive" if abs(z) >= thr else "sensitive"))', ["tests/test_paper_checks.py"],
     "a check's verdict: insensitive when the difference exceeds k combined errors"),
    ("error_curve_no_tau_floor", "src/splitcell/paper.py", "        f_use = max(f_t, f_valid or 0.0)",
     "        f_use = f_t", ["tests/test_paper_checks.py", "tests/test_paper.py"],
     "the cost of +-target without the window of 10 tau_int"),
    ("time_to_result_min", "src/splitcell/paper.py", "        if wall is not None and wall > total:",
     "        if wall is not None and wall < total:", ["tests/test_paper_checks.py", "tests/test_paper.py"],
     "time to result: min(total_s, wall_s), not max"),
    ("ensemble_torque_reference_compared", "src/splitcell/analysis.py",
     '(sc.get("measurements") or {}).pop("torque_reference", None)',
     '(sc.get("measurements") or {}).get("torque_reference", None)',
     ["tests/test_torque_analysis.py::test_ensemble_of_three_seeds"],
     "ensemble: seeds with their own torque reference (a campaign's) refused as another point"),
    ("ensemble_drive_start_lz2_path", "src/splitcell/analysis.py",
     '("drive_start_lz2", ("drive_start", "order"), "lz2", "1"),',
     '("drive_start_lz2", ("drive_start",), "lz2", "1"),',
     ["tests/test_torque_analysis.py::test_ensemble_of_three_seeds"],
     "ensemble: the drive start's <l_z^2> looked up outside drive_start.order (silently missing)"),
    ("packing_evolution_zone_volume", "src/splitcell/cells/split_bottom_analysis.py",
     "        vz = float(np.sum(ring[:, None] * zsel))",
     "        vz = float(np.sum(ring[:, None] * sel))",
     ["tests/test_analysis.py::test_packing_evolution_follows_a_compacting_bed"],
     "the shear zone's packing divided by the whole bulk region's volume"),
    ("packing_evolution_nominal_axis", "src/splitcell/cells/split_bottom_analysis.py",
     "    g_s = sz.gamma_dot_max * run.t_eff(t) if local else run.nominal_strain(t)",
     "    g_s = run.nominal_strain(t)",
     ["tests/test_analysis.py::test_packing_evolution_follows_a_compacting_bed"],
     "the packing evolution binned on the nominal strain while it says local"),
    ("set_override_ignored", "src/splitcell/scene.py",
     "            set_key(data, key, v)",
     "            pass",
     ["tests/test_scene.py::test_set_overrides_keys_and_names_its_problems"],
     "--set KEY=VALUE parsed but not applied"),
    ("grains_key_step_independent", "src/splitcell/runner.py", "        key = (id(self.sim.state), self.sim.state.step)",
     "        key = (id(self.sim.state),)", ["tests/test_host_loop.py::test_the_step_s_observers_share_one_host_copy"],
     "the step's shared host copy keyed without the step (a stale copy after a step)"),
    ("resume_total_last_invocation", "src/splitcell/runner.py",
     '"total_s": sum(whole.values()), "before_resume_s"', '"total_s": sum(ph.values()), "before_resume_s"',
     ["tests/test_faults.py::test_resume_adds_the_phases_the_checkpoint_carries", "tests/test_run.py::test_resume_equals_uninterrupted"],
     "a resumed run's total_s counts only its last invocation"),
    ("resume_phases_last_invocation", "src/splitcell/runner.py", "        whole = dict(before)\n",
     "        whole = {}\n", ["tests/test_faults.py::test_resume_adds_the_phases_the_checkpoint_carries", "tests/test_run.py::test_resume_equals_uninterrupted"],
     "a resumed run's phases (and total) without the invocations before the resume"),
    ("excess_bin_error_uncorrelated", "src/splitcell/paper.py",
     "        errs.append(sig / math.sqrt(len(yi)) if sig is not None else math.nan)",
     "        errs.append(sig / math.sqrt(2.0 * len(yi)) if sig is not None else math.nan)",
     ["tests/test_paper.py::test_excess_bins_read_back_the_model"],
     "the torque-excess bins' error too small by sqrt(2) (the figure's error bars)"),
    ("packing_evolution_no_tau", "src/splitcell/cells/split_bottom_analysis.py",
     "        f = math.sqrt(max(1.0, 2.0 * tau)) if tau is not None else 1.0",
     "        f = 1.0",
     ["tests/test_analysis.py::test_packing_evolution_errors_count_correlated_samples"],
     "packing_evolution's bin errors without the sqrt(2 tau_int) of correlated samples"),
    ("packing_evolution_half_tau", "src/splitcell/cells/split_bottom_analysis.py",
     "        f = math.sqrt(max(1.0, 2.0 * tau)) if tau is not None else 1.0",
     "        f = math.sqrt(max(1.0, tau)) if tau is not None else 1.0",
     ["tests/test_analysis.py::test_packing_evolution_errors_count_correlated_samples"],
     "packing_evolution's bin errors with sqrt(tau_int) for sqrt(2 tau_int): sqrt(2) too small"),
    ("resume_scene_not_compared", "src/splitcell/runner.py",
     "            if differ:",
     "            if False:",
     ["tests/test_run.py::test_resume_refuses_other_scene"],
     "--resume accepts a checkpoint made with another scene"),
    ("compaction_dt_ignored", "src/splitcell/simulation.py",
     "        sc.run.dt_fraction, sc.run.dt = cdt, None",
     "        pass",
     ["tests/test_compaction_rotation.py::test_compaction_dt_fraction_sets_the_compaction_and_tap_step_only"],
     "preparation.compaction_dt_fraction parsed and recorded but the compaction stepped at the run's dt"),
    ("alignment_bin_centre", "src/splitcell/transient.py",
     "        avg = np.exp(-lo / ga) * -np.expm1(-w / ga) * ga / w",
     "        avg = np.exp(-(lo + 0.5 * w) / ga)",
     ["tests/test_transient.py::test_alignment_fit_of_exact_bins_returns_the_model"],
     "the S relaxation taken at the bin centres, not averaged over the bins (S_0 biased)"),
    ("alignment_relative_sigma", "src/splitcell/stats.py",
     "sigma=sigma, absolute_sigma=True,", "sigma=sigma, absolute_sigma=False,",
     ["tests/test_transient.py::test_alignment_fit_errors_absolute_or_scaled"],
     "gamma_align's error scaled to the scatter even where the model fits (bin errors ignored)"),
    ("alignment_old_results_not_fitted", "src/splitcell/paper.py",
     "        fit = alignment_from_transient(oe)", "        fit = None",
     ["tests/test_paper.py::test_alignment_strain_prefers_the_measured_relaxation"],
     "band qualification: an older results.json's S bins not fitted (the torque gamma_trans used instead)"),
    ("rate_slope_span_ignored", "src/splitcell/paper.py",
     '    if span < MIN_RATE_DECADES and row["verdict"] == "agree":', '    if False:',
     ["tests/test_paper.py::test_band_rate_slope_short_span_inconclusive"],
     "the bands' rate slope: 'agree' over any span (a short lever arm read as rate independence)"),
    ("bootstrap_per_bin", "src/splitcell/order.py",
     '    S_boot = S_of(np.einsum("bg,kgij->bkij", w, per), w @ cnt.T)',
     '    w = np.stack([w[rng.permutation(len(w))] for _ in range(n_bins)], 1); S_boot = S_of(np.einsum("bkg,kgij->bkij", w, per), np.einsum("bkg,kg->bk", w, cnt))',
     ["tests/test_transient.py::test_binned_bootstrap_draws_the_grains_once_for_all_bins"],
     "the S bins resampled bin by bin (each bin its own grain draw): the correlation shared grains give is lost"),
    ("bootstrap_error_not_widened", "src/splitcell/transient.py",
     "    err = max(spreads)", "    err = min(spreads)",
     ["tests/test_transient.py::test_grain_bootstrap_error_covers_followed_grains"],
     "gamma_align's error the smaller of the fit's and the grain-bootstrap spread"),
    ("bootstrap_bounded_resamples_ignored", "src/splitcell/transient.py",
     "    if k < ALIGN_MIN_RESOLVED * n or n == 0:", "    if n == 0:",
     ["tests/test_transient.py::test_grain_bootstrap_counts_resamples_at_their_bounds"],
     "a gamma_align resolved in few grain resamples (the others beyond the strain covered) kept as measured"),
    ("bootstrap_not_retested", "src/splitcell/transient.py",
     "    ok, why, upper, lower = _judge_alignment(fit.gamma_align, err, covered, fit.first_bin_width, fit.first_bin_end, sigmas)",
     "    ok, why, upper, lower = _judge_alignment(fit.gamma_align, fit.gamma_align_err, covered, fit.first_bin_width, fit.first_bin_end, sigmas)",
     ["tests/test_transient.py::test_grain_bootstrap_widened_error_retested"],
     "the resolution test not applied again to the widened error (a gamma_align within 2 errors of 0 kept)"),
    ("ensemble_alignment_path", "src/splitcell/analysis.py",
     '    ("alignment_strain", ("orientation_evolution",), "alignment_strain", "1"),',
     '    ("alignment_strain", ("orientation",), "alignment_strain", "1"),',
     ["tests/test_torque_analysis.py::test_ensemble_combines_the_alignment_strain"],
     "ensemble: the alignment strain looked up outside orientation_evolution (silently missing)"),
]

COPY = ["src", "kernels", "tests", "scenes", "campaigns", "benchmarks", "pyproject.toml"]  # campaigns: tests read campaigns/*.yaml
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "results", "*.egg-info", ".pytest_cache")
PROBE = "import splitcell, splitcell.kernels as k; print('PROBE', splitcell.__file__, k.__file__)"


def make_copy(tmp: Path) -> Path:
    dst = tmp / "tree"
    dst.mkdir()
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=IGNORE)
        else:
            shutil.copy2(src, dst / name)
    (dst / "src" / "splitcell" / "kernels").symlink_to(dst / "kernels", target_is_directory=True)
    return dst


def baseline(python: str, timeout: float) -> dict:
    """The unmutated copy must pass every mapped test (else a "caught" could be the copy's fault)."""
    tests = []
    for m in MUTATIONS:
        for t in m[4]:
            if t not in tests and t.split("::")[0] not in tests:
                tests.append(t)
    files = {t for t in tests if "::" not in t}
    tests = [t for t in tests if "::" not in t or t.split("::")[0] not in files]
    rec = run_one(("baseline", MUTATIONS[0][1], "", "", tests, "nothing (the unmutated copy)"), python, timeout)
    rec["outcome"] = {"survived": "passed", "caught": "failed"}.get(rec["outcome"], rec["outcome"])
    return rec


def run_one(mut, python: str, timeout: float) -> dict:
    mid, rel, old, new, tests, what = mut
    rec = {"id": mid, "file": rel, "before": old.strip(), "after": new.strip(), "tests": tests, "breaks": what}
    with tempfile.TemporaryDirectory(prefix=f"mut_{mid}_") as tmp:
        tree = make_copy(Path(tmp))
        path = tree / rel
        text = path.read_text()
        n = text.count(old) if old else 1
        if n != 1:
            rec.update(outcome="error", message=f"the string occurs {n} times in {rel}")
            return rec
        if old:
            path.write_text(text.replace(old, new))
        env = dict(os.environ, PYTHONPATH=str(tree / "src"), PYTHONDONTWRITEBYTECODE="1")
        probe = subprocess.run([python, "-c", PROBE], cwd=tree, env=env, capture_output=True, text=True)
        line = [ln for ln in probe.stdout.splitlines() if ln.startswith("PROBE")]
        if not line or not all(p.startswith(str(tree)) for p in line[0].split()[1:]):
            rec.update(outcome="error", message=f"the copy is not what gets imported: {probe.stdout[-300:]} {probe.stderr[-300:]}")
            return rec
        t0 = time.perf_counter()
        try:
            out = subprocess.run([python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests], cwd=tree, env=env,
                                 capture_output=True, text=True, timeout=timeout)
            rc, log = out.returncode, out.stdout + out.stderr
        except subprocess.TimeoutExpired as exc:
            rc, log = -1, f"timeout after {timeout} s: {exc}"
        rec["seconds"] = round(time.perf_counter() - t0, 1)
        rec["returncode"] = rc
        rec["outcome"] = {0: "survived", 1: "caught"}.get(rc, "error")
        rec["failed"] = sorted(set(re.findall(r"^FAILED (\S+)", log, re.M) + re.findall(r"^ERROR (\S+)", log, re.M)))
        if rec["outcome"] != "caught":
            rec["log_tail"] = log[-1500:]
    return rec


def markdown(records: list[dict]) -> str:
    rows = ["| mutation | file | breaks | outcome | caught by | s |", "| --- | --- | --- | --- | --- | --- |"]
    for r in records:
        by = ", ".join(f"`{f}`" for f in r.get("failed", [])) or "-"
        rows.append(f"| `{r['id']}` | {r['file']} | {r['breaks']} | {r['outcome']} | {by} | {r.get('seconds', '-')} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help="mutation ids to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "mutations.json")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per mutation")
    ap.add_argument("--baseline", action="store_true",
                    help="only run the unmutated copy on every mapped test (all must pass); stored in the record")
    args = ap.parse_args(argv)
    if args.baseline:
        rec = baseline(sys.executable, args.timeout)
        print(f"baseline: {rec['outcome']} in {rec.get('seconds')} s ({len(rec['tests'])} test entries)")
        data = json.loads(args.out.read_text()) if args.out.exists() else {}
        data["baseline"] = rec
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1))
        return 0 if rec["outcome"] == "passed" else 1
    muts = [m for m in MUTATIONS if not args.only or m[0] in args.only]
    if args.list:
        for m in muts:
            print(f"{m[0]:28s} {m[1]:34s} {', '.join(m[4])}: {m[5]}")
        return 0
    records = []
    t0 = time.perf_counter()
    for m in muts:
        rec = run_one(m, sys.executable, args.timeout)
        records.append(rec)
        print(f"{rec['id']:28s} {rec['outcome']:9s} {rec.get('seconds', '-'):>6} s  {', '.join(rec.get('failed', []))[:120]}", flush=True)
    out = {
        "device": f"cpu ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)",
        "python": platform.python_version(), "total_s": round(time.perf_counter() - t0, 1),
        "caught": sum(r["outcome"] == "caught" for r in records), "count": len(records), "mutations": records,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.only and args.out.exists():  # merge a partial rerun into the record
        old = {r["id"]: r for r in json.loads(args.out.read_text()).get("mutations", [])}
        old.update({r["id"]: r for r in records})
        records = [old[m[0]] for m in MUTATIONS if m[0] in old]
        out.update(mutations=records, caught=sum(r["outcome"] == "caught" for r in records), count=len(records),
                   total_s=round(sum(r.get("seconds", 0) for r in records), 1))  # the sum of the (re)runs
    if args.out.exists() and "baseline" in json.loads(args.out.read_text()):
        out["baseline"] = json.loads(args.out.read_text())["baseline"]
    args.out.write_text(json.dumps(out, indent=1))
    print(markdown(records))
    return 0 if all(r["outcome"] == "caught" for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
