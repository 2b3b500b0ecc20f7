"""`splitcell paper`: the checks of the cost-saving choices (dt ladder, softened stiffness) and the
error against wall time, from synthetic run folders (CPU, no simulation). What is checked: runs
that differ from the reference only in run.dt_fraction or material.youngs_modulus are found (and
runs differing in anything else are not); differences, combined errors and verdicts against their
closed forms, including a dt ladder that differs beyond its errors ('sensitive', claim 'disagree');
the check runs stay out of the figure points; the error-against-time curve and the cost of
+-0.5 deg against the closed form; the committed campaign plans five variants x two seeds, each differing from the
reference in one key, and the default reference is the paper scenes' values; a seeded Monte Carlo
of check sets with no effect gives the stated chance 'sensitive' rate (pooled seed variance,
Student-t threshold)."""

import copy
import json
import math
from pathlib import Path

import pytest
import yaml
from scipy.stats import norm
from scipy.stats import t as student_t

from plotcheck import assert_drawn
from splitcell import paper
from splitcell.cli import main
from test_paper import _claim, _q, write_run

ROOT = Path(__file__).resolve().parents[1]
SCENE = {"name": "rice34", "description": "x", "assumptions": ["a"], "device": "auto",
         "material": {"density": 1450.0, "youngs_modulus": 5.0e6, "friction": 0.5},
         "particles": {"shape": "rice", "diameter": 0.002, "aspect_ratio": 3.4}, "fill": {"seed": 1},
         "drive": {"omega": 4.2}, "run": {"duration": {"strain": 8.0}, "dt_fraction": 0.1, "skin": 0.2}}


def check_run(root: Path, name: str, *, dtf=0.1, E=5.0e6, theta=(15.0, 14.0), err=(0.1, 0.15), M=(0.078, 0.001), seed=1,
              strain=8.0, wall=100.0, steps=20000, dt=1e-4, total=150.0, tau=0.5, span=10.0, **scene_changes):
    """A run folder with a resolved scene.yaml (as a campaign writes it), layer errors, M_inf with its
    plateau record and tau_int, and a summary with the timings."""
    d = write_run(root, name, seed=seed, theta=theta, wall=wall, steps=steps, dt=dt, t_window=(1.0, 2.0),
                  torque={"M_inf_Nm": _q(*M, "N m"), "samples": {"rows": 400, "plateau_rows": 200},
                          "tau_int": {"samples": 4.0, "strain": {"value": 0.1, "strain_per_row": 0.025}}})
    res = json.loads((d / "results.json").read_text())
    for layer, e in zip(("surface", "bulk"), err):
        res[layer]["theta_av_deg"]["error"] = e
        res[layer]["theta_av_deg"]["tau_int"] = {"samples": 5.0, "strain": {"value": tau, "error": 0.1}}
    res["steady_window"]["strain_span"] = _q(span)
    (d / "results.json").write_text(json.dumps(res))
    summ = json.loads((d / "summary.json").read_text())
    summ.update(timings_s={"total_s": total}, max_overlap_ratio=0.03)
    (d / "summary.json").write_text(json.dumps(summ))
    sc = copy.deepcopy(SCENE)
    sc["run"]["dt_fraction"], sc["material"]["youngs_modulus"], sc["fill"]["seed"] = dtf, E, seed
    sc["run"]["duration"]["strain"] = strain
    for k, v in scene_changes.items():
        sec, key = k.split("__")
        sc.setdefault(sec, {})[key] = v
    (d / "scene.yaml").write_text(yaml.safe_dump(sc))
    return d


def check_pair(root: Path, name: str, **kw):
    """check_run for seeds 1 and 2 with the same values (NAME_s1, NAME_s2): a pooled seed sd of 0, so
    each variant's mean carries its own error / sqrt(2) and the check has seed dof (one per variant)."""
    return [check_run(root, f"{name}_s{s}", seed=s, **kw) for s in (1, 2)]


def _checks(root):
    runs = paper.find_runs([root])
    return runs, paper.check_table(paper.find_checks(runs))


def test_insensitive_ladder_and_stiffness(tmp_path):
    """Two seeds per variant (equal values: pooled seed sd 0): each mean's error is its own / sqrt(2),
    the difference's the two combined, judged at the Student-t threshold of the 4 pooled dof."""
    check_pair(tmp_path, "ref")
    check_pair(tmp_path, "dt005", dtf=0.05, theta=(15.1, 13.9))
    check_pair(tmp_path, "dt02", dtf=0.2, theta=(14.9, 14.2), M=(0.079, 0.001))
    check_pair(tmp_path, "soft", E=1.25e6, theta=(15.2, 14.1))
    check_run(tmp_path, "other_rate", dtf=0.2, drive__omega=0.52)  # differs in the rate too: no check
    runs, checks = _checks(tmp_path)
    (g,) = checks
    assert g["reference"]["runs"] == ["ref_s1", "ref_s2"] and len(g["comparisons"]) == 3
    by = {c["variant"]: c for c in g["comparisons"]}
    c = by["dt_fraction 0.2, E 5 MPa"]
    assert c["check"] == "dt" and c["keys"] == ["run.dt_fraction"] and c["runs"] == ["dt02_s1", "dt02_s2"]
    q = c["quantities"]["theta_bulk"]
    e = math.hypot(0.15, 0.15) / math.sqrt(2)
    assert q["difference"] == pytest.approx(0.2) and q["error"] == pytest.approx(e) and q["dof"] == 4
    assert q["z"] == pytest.approx(0.2 / e) and q["threshold"] == pytest.approx(student_t.isf(norm.sf(2.0), 4))
    assert q["verdict"] == "insensitive"
    assert c["quantities"]["M_inf"]["difference"] == pytest.approx(0.001) and c["quantities"]["M_inf"]["verdict"] == "insensitive"
    assert by["dt_fraction 0.1, E 1.25 MPa"]["check"] == "stiffness"
    rows = paper.claims(runs, paper.point_table(runs))
    r = _claim(rows, "theta_insensitive_dt")
    assert r["verdict"] == "agree" and r["statistic"]["comparisons"] == 4 and r["n_runs"] == 6  # 2 dt x (surface, bulk); ref + 2, 2 seeds
    assert r["ours"] == pytest.approx(0.2) and r["ours_error"] == pytest.approx(e)  # the largest |z|
    assert _claim(rows, "theta_insensitive_stiffness")["verdict"] == "agree"


def test_sensitive_ladder_fails(tmp_path):
    """dt_fraction 0.2 shifts the bulk theta_av by 1 deg at errors of 0.15 over two seeds each: 6.7
    combined sigma, past the Student-t threshold at 3 dof (3.3) -> sensitive."""
    check_pair(tmp_path, "ref")
    check_pair(tmp_path, "dt005", dtf=0.05)
    check_pair(tmp_path, "dt02", dtf=0.2, theta=(15.0, 15.0))
    runs, checks = _checks(tmp_path)
    c = next(c for c in checks[0]["comparisons"] if c["runs"] == ["dt02_s1", "dt02_s2"])
    q = c["quantities"]["theta_bulk"]
    z = 1.0 / (math.hypot(0.15, 0.15) / math.sqrt(2))
    assert q["z"] == pytest.approx(z) and q["dof"] == 3 and q["verdict"] == "sensitive"
    assert c["quantities"]["theta_surface"]["verdict"] == "insensitive"
    rows = paper.claims(runs, paper.point_table(runs))
    r = _claim(rows, "theta_insensitive_dt")
    assert r["verdict"] == "disagree" and r["ours"] == pytest.approx(1.0) and r["note"]
    assert r["statistic"]["p"] == pytest.approx(2 * student_t.sf(z, 3))
    s = _claim(rows, "theta_insensitive_stiffness")  # no E variant among the runs
    assert s["verdict"] == "not measured" and s["ours"] is None and "youngs_modulus" in s["note"]
    # a wider tolerance passes what 2 sigma does not: 5 normal sigma at 3 dof is a t of about 60 > 6.7
    r5 = _claim(paper.claims(runs, [], checks=paper.check_table(paper.find_checks(runs), 5.0), check_sigmas=5.0), "theta_insensitive_dt")
    assert r5["verdict"] == "agree"


def test_one_seed_per_variant_gives_no_verdict(tmp_path):
    """One fill per variant (pooled seed dof 0): the runs' own errors leave out the fill-to-fill
    scatter, so no difference is judged, however large its z: every quantity 'no verdict', the claim
    inconclusive with the z and what is needed; a second seed of one variant gives the check dof."""
    check_run(tmp_path, "ref")
    check_run(tmp_path, "dt02", dtf=0.2, theta=(15.0, 15.0))  # bulk +1 deg at own errors 0.15: z 4.7
    runs, checks = _checks(tmp_path)
    (c,) = checks[0]["comparisons"]
    assert all(q["verdict"] == paper.NO_SCATTER for q in c["quantities"].values() if "z" in q)
    qb = c["quantities"]["theta_bulk"]
    assert qb["z"] == pytest.approx(1.0 / math.hypot(0.15, 0.15)) and qb["dof"] == 0
    assert qb["threshold"] is None and qb["p"] is None and qb["bound"] is None  # nothing judged on the own errors
    r = _claim(paper.claims(runs, paper.point_table(runs)), "theta_insensitive_dt")
    assert r["verdict"] == paper.INCONCLUSIVE and "one seed per variant" in r["note"] and "4.71" in r["note"]
    assert r["statistic"]["comparisons"] == 0 and r["statistic"]["without_verdict"] == 2 and r["statistic"]["p"] is None
    # a second seed of the variant: 1 pooled dof, threshold t_1 for 4.55% = 13.97; the bulk z with the
    # variant's mean error 0.15 / sqrt(2) and the reference's own 0.15: 1 / 0.184 = 5.4 < 13.97: insensitive
    check_run(tmp_path, "dt02_s2", dtf=0.2, theta=(15.0, 15.0), seed=2)
    runs, checks = _checks(tmp_path)
    qb = checks[0]["comparisons"][0]["quantities"]["theta_bulk"]
    assert qb["dof"] == 1 and qb["threshold"] == pytest.approx(student_t.isf(norm.sf(2.0), 1)) == pytest.approx(13.97, abs=0.01)
    assert qb["z"] == pytest.approx(1.0 / math.hypot(0.15, 0.15 / math.sqrt(2))) and qb["verdict"] == "insensitive"
    assert _claim(paper.claims(runs, paper.point_table(runs)), "theta_insensitive_dt")["verdict"] == "agree"


def test_check_claim_with_judged_and_unjudged_differences(tmp_path):
    """Two check groups of one kind: at 4.2 rad/s two seeds per variant (insensitive), at 0.52 rad/s
    one seed per variant with a 4 deg shift (z ~19 on the own errors, not judged). The claim is not
    "agree": inconclusive, the unjudged named in the note; a judged sensitive one makes it "disagree"."""
    check_pair(tmp_path / "a", "ref")
    check_pair(tmp_path / "a", "dt02", dtf=0.2, theta=(15.1, 14.1))
    check_run(tmp_path / "b", "ref52", drive__omega=0.52)
    check_run(tmp_path / "b", "dt02_52", dtf=0.2, theta=(19.0, 18.0), drive__omega=0.52)
    runs, checks = _checks(tmp_path)
    assert len(checks) == 2
    r = _claim(paper.claims(runs, []), "theta_insensitive_dt")
    assert r["verdict"] == paper.INCONCLUSIVE and r["statistic"]["comparisons"] == 2 and r["statistic"]["without_verdict"] == 2
    assert "2 of 4 difference(s) without a verdict" in r["note"] and "2 judged, 2 without a verdict" in r["ours_label"]
    check_pair(tmp_path / "c", "ref", drive__omega=1.0)
    check_pair(tmp_path / "c", "dt02", dtf=0.2, theta=(15.0, 16.0), drive__omega=1.0)  # judged: bulk +2 deg, z 13 > t_2 4.5
    runs, checks = _checks(tmp_path)
    r = _claim(paper.claims(runs, []), "theta_insensitive_dt")
    assert r["verdict"] == "disagree" and r["ours"] == pytest.approx(2.0) and r["statistic"]["dof"] == 2


def test_cli_line_counts_the_unjudged(tmp_path, capsys):
    check_run(tmp_path, "ref")
    check_run(tmp_path, "dt02", dtf=0.2)
    assert main(["paper", str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "0 insensitive, 0 sensitive, 5 without a verdict (one seed per variant)" in out


def test_check_claim_counts_run_folders_not_ids(tmp_path):
    """Two campaigns' folders with the same run names: four runs, not two."""
    for sub, seed in (("a", 1), ("b", 2)):
        check_run(tmp_path / sub, "ref", seed=seed)
        check_run(tmp_path / sub, "dt02", dtf=0.2, seed=seed)
    runs, checks = _checks(tmp_path)
    assert len(runs) == 4 and len(checks) == 1 and checks[0]["reference"]["runs"] == ["ref", "ref"]
    assert _claim(paper.claims(runs, [], checks=checks), "theta_insensitive_dt")["n_runs"] == 4


def test_no_reference_and_other_reference(tmp_path):
    check_run(tmp_path, "a", dtf=0.05)
    check_run(tmp_path, "b", dtf=0.2)
    runs, checks = _checks(tmp_path)
    assert checks[0]["reference"] is None and "--check-reference" in checks[0]["note"] and not checks[0]["comparisons"]
    assert _claim(paper.claims(runs, []), "theta_insensitive_dt")["verdict"] == "not measured"
    (g,) = paper.check_table(paper.find_checks(runs, {"run.dt_fraction": 0.2, "material.youngs_modulus": 5e6}))
    assert g["reference"]["runs"] == ["b"] and g["comparisons"][0]["runs"] == ["a"]
    # a custom reference no run has: the note and the claims name the values used, not the built-in ones
    other = {"run.dt_fraction": 0.3}
    (g,) = paper.check_table(paper.find_checks(runs, other), reference=other)
    assert g["reference"] is None and "run.dt_fraction = 0.3," in g["note"] and "= 0.1" not in g["note"]
    r = _claim(paper.claims(runs, [], check_reference=other), "theta_insensitive_dt")
    assert r["verdict"] == "not measured" and "run.dt_fraction = 0.3)" in r["paper"] and "--check-reference" in r["paper"]


def test_check_runs_stay_out_of_the_figures(tmp_path):
    """Figure runs (strain 15, seeds 1-3) and the strain-8 checks of the same point: the figure point
    holds the three figure runs only (no duplicate seed 1); alone, the checks' reference is the point."""
    for s in (1, 2, 3):
        check_run(tmp_path / "figs", f"fig{s}", seed=s, strain=15.0, theta=(16.0, 15.0))
    check_run(tmp_path / "checks", "ref")
    check_run(tmp_path / "checks", "dt02", dtf=0.2)
    runs = paper.find_runs([tmp_path])
    groups = paper.find_checks(runs)
    assert len(groups) == 1 and {r.id for r in groups[0].runs} == {"ref", "dt02"}  # the strain differs: fig* not grouped
    fig, only = paper.split_checks(runs, groups)
    assert sorted(r.id for r in fig) == ["fig1", "fig2", "fig3"] and len(only) == 2
    (p,) = paper.point_table(fig)
    assert "warning" not in p and p["bulk_theta"]["value"] == pytest.approx(15.0)
    runs = paper.find_runs([tmp_path / "checks"])
    fig, only = paper.split_checks(runs, paper.find_checks(runs))
    assert [r.id for r in fig] == ["ref"] and len(only) == 1


def test_error_against_time_closed_form(tmp_path):
    # window 1 s (steady window t 1..2), 20000 steps of 1e-4 s in 100 s: c = 50 wall s per simulated s;
    # time to result 150 s: fixed 100 s. bulk theta_av 0.15 deg at tau 0.5 in a window of strain 10 (20 tau)
    d = check_run(tmp_path, "r", err=(0.1, 1.0))
    (run,) = paper.find_runs([tmp_path])
    c = paper.error_curve([run], "bulk", "theta", target=0.5)
    assert c["status"] == "ok" and c["fixed_wall_s"] == pytest.approx(100.0) and c["window_wall_s"] == pytest.approx(50.0)
    assert c["runs"][0]["window_over_tau"] == pytest.approx(20.0) and c["valid_from_factor"] == pytest.approx(0.5)
    f = c["curve"]["window_factor"]
    for fi, w, e in zip(f, c["curve"]["wall_s"], c["curve"]["error"]):
        assert w == pytest.approx(100.0 + 50.0 * fi) and e == pytest.approx(1.0 / math.sqrt(fi))
    assert c["target"]["window_factor"] == pytest.approx(4.0) and c["target"]["wall_s"] == pytest.approx(300.0)
    assert c["target"]["met"] is False and c["target"]["set_by"] == "the target"
    s = paper.error_curve([run], "surface", "theta", target=0.5)  # 0.1 deg: the target is met; the cost is that of 10 tau
    assert s["target"]["met"] is True and s["target"]["wall_s"] == pytest.approx(100.0 + 0.5 * 50.0) and "tau_int" in s["target"]["set_by"]
    # M_inf: plateau 200 rows x 0.025 strain = strain 5, at the steady window's 10 strain / 1 s: 0.5 s; tau 0.1 -> 50 tau
    m = paper.error_curve([run], None, "M_inf")
    assert m["runs"][0]["window_s"] == pytest.approx(0.5) and m["runs"][0]["window_over_tau"] == pytest.approx(50.0)
    assert m["fixed_wall_s"] == pytest.approx(150.0 - 25.0) and "target" not in m
    # two seeds: the walls add, the error is the combined one
    check_run(tmp_path, "r2", seed=2, err=(0.1, 1.0))
    c2 = paper.error_curve(paper.find_runs([tmp_path]), "bulk", "theta", target=0.5)
    assert c2["error_now"] == pytest.approx(1.0 / math.sqrt(2)) and c2["wall_s_now"] == pytest.approx(300.0)
    assert c2["target"]["wall_s"] == pytest.approx(200.0 + 2.0 * 100.0)  # f = (0.707/0.5)^2 = 2
    assert d.is_dir()


def test_time_to_result_is_never_less_than_the_loops_wall_time(tmp_path):
    """A run resumed by an older splitcell: timings_s.total_s (its last invocation, 60 s) < wall_s
    (the loop of all of them, 100 s): the cost is wall_s, and its source says so."""
    check_run(tmp_path, "r", err=(0.1, 1.0), total=60.0)
    (run,) = paper.find_runs([tmp_path])
    assert run.time_to_result[0] == pytest.approx(100.0) and "wall_s" in run.time_to_result[1]
    c = paper.error_curve([run], "bulk", "theta", target=0.5)
    assert c["runs"][0]["time_to_result_s"] == pytest.approx(100.0) and "total_s" in c["runs"][0]["time_to_result_source"]
    assert c["wall_s_now"] == pytest.approx(100.0) and c["fixed_wall_s"] == pytest.approx(50.0)
    assert paper._cost_row(run)["time_to_result_s"] == pytest.approx(100.0)


def test_paper_command_writes_checks(tmp_path, capsys):
    runs = tmp_path / "runs"
    check_pair(runs, "ref")
    check_pair(runs, "dt02", dtf=0.2, theta=(15.0, 15.0))
    check_pair(runs, "soft", E=1.25e6)
    out = tmp_path / "o"
    assert main(["paper", str(runs), "--out", str(out)]) == 0
    assert "1 sensitive" in capsys.readouterr().out
    ch = json.loads((out / "checks.json").read_text())
    assert ch["meta"]["sigmas"] == 2.0 and len(ch["groups"][0]["comparisons"]) == 2
    ev = json.loads((out / "error_vs_time.json").read_text())
    labels = [s["label"] for s in ev["series"]]
    assert any("(reference)" in x for x in labels) and len(labels) == 3  # the three variants; no figure point besides the reference
    readme = (out / "README.md").read_text()
    assert "## Checks of the cost-saving choices" in readme and "**sensitive**" in readme and "cpu (test)" in readme
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert _claim(claims, "theta_insensitive_dt")["verdict"] == "disagree"
    assert _claim(claims, "theta_insensitive_stiffness")["verdict"] == "agree"
    assert_drawn(out / "error_vs_time.png", (13, 7.6), paper.DPI, colours=("C0", "C1", "C2"))
    # bad reference: a clear refusal, exit 2
    assert main(["paper", str(runs), "--out", str(out), "--check-reference", "run.dt_fraction"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
    assert main(["paper", str(runs), "--out", str(out), "--check-reference", "run.skin=0.2"]) == 2
    assert "not a checked key" in capsys.readouterr().err
    for bad in ("nan", "inf", "-1"):  # nan and inf passed the old v <= 0 test
        assert main(["paper", str(runs), "--out", str(out), "--check-sigmas", bad]) == 2
        err = capsys.readouterr().err
        assert f"--check-sigmas {bad}: must be a finite number > 0 (standard errors)" in err and "Traceback" not in err
    assert main(["paper", str(runs), "--out", str(out), "--check-reference", "run.dt_fraction=nan"]) == 2
    assert "must be a finite number > 0" in capsys.readouterr().err


def test_paper_checks_campaign_plans():
    """campaigns/paper_checks.yaml: five variants of rice34 at 4.2 rad/s, each with seeds 1 and 2 (10 runs),
    each differing from the reference (the scenes' dt_fraction 0.1, E 5 MPa, compaction dt null) in one
    key only, found as one check group whose every variant (the reference too) holds both seeds."""
    from splitcell.campaign import plan

    pl = plan(ROOT / "campaigns" / "paper_checks.yaml")
    assert len(pl.runs) == 10
    scenes = [yaml.safe_load(r.yaml_text) for r in pl.runs]
    assert len({paper.check_scene_key(s) for s in scenes}) == 1  # the same scene and protocol apart from the keys and seed
    vals = sorted((s["run"]["dt_fraction"], s["material"]["youngs_modulus"], s["preparation"]["compaction_dt_fraction"] or 0.0,
                   s["fill"]["seed"]) for s in scenes)
    assert vals == [(*v, seed) for v in [(0.05, 5e6, 0.0), (0.1, 2.5e6, 0.0), (0.1, 5e6, 0.0), (0.1, 5e6, 0.2), (0.2, 5e6, 0.0)]
                    for seed in (1, 2)]
    assert all(s["fill"]["compaction_dt_fraction"] == s["preparation"]["compaction_dt_fraction"] for s in scenes)
    assert {s["drive"]["omega"] for s in scenes} == {4.2}
    assert all(s["measurements"]["torque_reference"] is None for s in scenes)
    runs = [paper.Run(Path(r.id), r.id, {}, {}, {}, "rice", "rice", 3.4, 4.2, s["fill"]["seed"], s) for r, s in zip(pl.runs, scenes)]
    (g,) = paper.check_table(paper.find_checks(runs))
    assert sorted(c["check"] for c in g["comparisons"]) == ["compaction_dt", "dt", "dt", "stiffness"]
    seed_of = {r.id: r.seed for r in runs}
    assert sorted(seed_of[i] for i in g["reference"]["runs"]) == [1, 2]
    assert all(sorted(seed_of[i] for i in c["runs"]) == [1, 2] for c in g["comparisons"])


def test_two_seeds_per_variant(tmp_path):
    """Two seeds per variant (the campaign's seeds: [1, 2]): each variant's seeds are combined, and
    the reference's, before the difference (paper.pooled_means: the seed sd pooled over both variants,
    2 dof, or the own error where larger, / sqrt(2)), judged against the Student-t quantile at 2 dof;
    the reference's two seeds stay one figure point with no duplicate-seed warning."""
    for seed, (ref, var) in ((1, (14.0, 14.5)), (2, (14.6, 14.7))):
        check_run(tmp_path, f"ref_s{seed}", seed=seed, theta=(15.0, ref))
        check_run(tmp_path, f"dt02_s{seed}", dtf=0.2, seed=seed, theta=(15.0, var))
    runs, checks = _checks(tmp_path)
    (g,) = checks
    assert sorted(g["reference"]["runs"]) == ["ref_s1", "ref_s2"]
    (c,) = g["comparisons"]
    assert sorted(c["runs"]) == ["dt02_s1", "dt02_s2"] and c["check"] == "dt"
    q = c["quantities"]["theta_bulk"]
    # reference 14.3 (seeds 14.0, 14.6), variant 14.6 (14.5, 14.7): pooled sd^2 = (0.18 + 0.02) / 2 = 0.1 (> 0.15^2)
    e_ref = e_var = math.sqrt(0.1) / math.sqrt(2)
    assert q["reference"]["value"] == pytest.approx(14.3) and q["reference"]["error"] == pytest.approx(e_ref)
    assert q["variant"]["value"] == pytest.approx(14.6) and q["variant"]["error"] == pytest.approx(e_var)
    assert q["reference"]["n_runs"] == q["variant"]["n_runs"] == 2
    assert q["difference"] == pytest.approx(0.3) and q["error"] == pytest.approx(math.hypot(e_ref, e_var))
    assert q["dof"] == 2 and q["threshold"] == pytest.approx(4.527, abs=1e-3) and q["verdict"] == "insensitive"
    assert checks[0]["pooled"]["theta_bulk"]["pooled_seed_sd"] == pytest.approx(math.sqrt(0.1))
    figs, _ = paper.split_checks(runs, paper.find_checks(runs))
    (pt,) = paper.point_table(figs)
    assert sorted(pt["seeds"]) == [1, 2] and "warning" not in pt
    r = _claim(paper.claims(runs, paper.point_table(figs)), "theta_insensitive_dt")
    assert r["n_runs"] == 4 and r["statistic"]["comparisons"] == 2 and r["verdict"] == "agree"


def test_default_reference_is_the_paper_scenes():
    for f in sorted((ROOT / "scenes" / "paper").glob("*.yaml")):
        sc = yaml.safe_load(f.read_text())
        assert float(sc["run"]["dt_fraction"]) == paper.CHECK_REFERENCE["run.dt_fraction"], f
        assert float(sc["material"]["youngs_modulus"]) == paper.CHECK_REFERENCE["material.youngs_modulus"], f
        assert (sc.get("preparation") or {}).get("compaction_dt_fraction") is None  # the compaction at the run's dt
        assert (sc.get("fill") or {}).get("compaction_dt_fraction") is None
        assert paper.CHECK_REFERENCE["fill.compaction_dt_fraction"] is None


def test_compaction_dt_check(tmp_path):
    """compaction_dt_fraction (issue 19): a run with 0.2 (the resolved scene gives it in the
    preparation block and in fill), and one that sets it in fill alone (preparation null: the
    value the compaction uses is fill's), against the reference, whose scene has it null, are
    checks 'compaction_dt' of their own (the preparation copy is not a difference of the scene); a reference
    whose scene predates the key (absent) counts as null; the dt ladder's runs (null) stay 'dt'
    checks of one key. Claim row theta_insensitive_compaction_dt: 'disagree' past 2 sigma."""
    iso = {"preparation__orientation": "isotropic"}
    check_run(tmp_path, "ref", **iso)  # an older scene: the keys absent
    check_run(tmp_path, "dt02", dtf=0.2, preparation__compaction_dt_fraction=None, fill__compaction_dt_fraction=None, **iso)
    check_run(tmp_path, "cdt02", theta=(15.1, 17.0), preparation__compaction_dt_fraction=0.2, fill__compaction_dt_fraction=0.2, **iso)
    check_run(tmp_path, "cdt02f", theta=(15.1, 17.0), preparation__compaction_dt_fraction=None, fill__compaction_dt_fraction=0.2,
              seed=7, **iso)
    runs, checks = _checks(tmp_path)
    (g,) = checks
    assert g["reference"]["runs"] == ["ref"] and g["reference"]["compaction_dt_fraction"] is None
    by = {c["runs"][0]: c for c in g["comparisons"]}
    c = by["cdt02"]
    assert c["check"] == "compaction_dt" and c["keys"] == ["fill.compaction_dt_fraction"]
    assert c["values"] == {"fill.compaction_dt_fraction": 0.2} and c["variant"].endswith("compaction dt_fraction 0.2")
    assert "cdt02f" in c["runs"]  # the fill-only run is the same variant (another seed), not pooled with the reference
    assert by["dt02"]["check"] == "dt" and by["dt02"]["keys"] == ["run.dt_fraction"]
    q = c["quantities"]["theta_bulk"]
    # the variant's two seeds agree exactly (pooled seed sd 0, 1 dof): its error is their own 0.15 / sqrt(2), the
    # threshold the Student-t quantile at 1 dof for a two-sided 4.55% (13.97: one dof of seed scatter says little)
    assert q["difference"] == pytest.approx(3.0) and q["z"] == pytest.approx(3.0 / math.hypot(0.15, 0.15 / math.sqrt(2)))
    assert q["dof"] == 1 and q["threshold"] == pytest.approx(13.97, abs=0.01) and q["verdict"] == "sensitive"
    rows = paper.claims(runs, paper.point_table(runs))
    r = _claim(rows, "theta_insensitive_compaction_dt")
    assert r["verdict"] == "disagree" and r["statistic"]["comparisons"] == 2 and "null (the run's dt)" in r["paper"]
    assert _claim(rows, "theta_insensitive_dt")["verdict"] == "agree"
    md = "\n".join(paper.checks_markdown(checks, {"check_sigmas": 2.0}))
    assert "fill.compaction_dt_fraction = null (the run's dt)" in md and "| cdt02 | 0.1 | 5e+06 | 0.2 |" in md


def _mc_check_sets(n_sets, seed_sd, own, seeds=2, rng_seed=20261215):
    """n_sets synthetic check sets of campaigns/paper_checks.yaml's shape (the reference and four
    variants: dt_fraction 0.05 and 0.2, E 2.5 MPa, compaction dt_fraction 0.2), `seeds` runs each,
    no effect of any variant: every theta_av = 15 deg + N(0, seed_sd), each run's own error `own`."""
    import numpy as np

    rng = np.random.default_rng(rng_seed)
    variants = [(0.1, 5.0e6, None), (0.05, 5.0e6, None), (0.2, 5.0e6, None), (0.1, 2.5e6, None), (0.1, 5.0e6, 0.2)]
    for _ in range(n_sets):
        vs = {}
        for v in variants:
            rs = []
            for s in range(1, seeds + 1):
                th = 15.0 + rng.normal(0.0, seed_sd, 2)
                res = {"surface": {"theta_av_deg": _q(float(th[0]), own)}, "bulk": {"theta_av_deg": _q(float(th[1]), own)}}
                scene = {"run": {"dt_fraction": v[0]}, "material": {"youngs_modulus": v[1]}, "fill": {"compaction_dt_fraction": v[2]}}
                rs.append(paper.Run(Path("mc"), f"v{v}_s{s}", res, {}, {}, "rice", "rice", 3.4, 4.2, s, scene))
            vs[v] = rs
        yield paper.CheckGroup([r for rs in vs.values() for r in rs], vs, variants[0])


def test_chance_sensitive_rate_is_the_stated_one():
    """Monte Carlo of the checks with no effect (2000 check sets, N = 2 seeds per variant, seed sd =
    2x a run's own error, as measured in the Couette ladders): the false 'sensitive' rate per
    difference is the stated two-sided 4.55% (2 normal sigma) within 3 binomial sigma, and the chance
    'disagree' of theta_insensitive_dt (4 differences) at most 1 - 0.9545^4 (17%). With the seed
    standard error of two seeds floored at own / sqrt(2) (paper.combine) this test measured 12.3% and 39%."""
    from scipy.stats import norm

    n, alpha = 2000, 2 * norm.sf(2.0)
    sens = disagree = 0
    for g in _mc_check_sets(n, seed_sd=0.3, own=0.15):
        (row,) = paper.check_table([g])
        c = next(c for c in row["comparisons"] if c["variant"] == "dt_fraction 0.2, E 5 MPa")
        sens += sum(c["quantities"][q]["verdict"] == "sensitive" for q in ("theta_surface", "theta_bulk"))  # independent layers
        disagree += paper._check_claim([row], "dt", "run.dt_fraction", 2.0)["verdict"] == "disagree"
    rate, sigma = sens / (2 * n), math.sqrt(alpha * (1 - alpha) / (2 * n))
    assert abs(rate - alpha) <= 3 * sigma, (rate, alpha, sigma)
    p4 = 1 - (1 - alpha) ** 4
    assert disagree / n <= p4 + 3 * math.sqrt(p4 * (1 - p4) / n), (disagree / n, p4)
