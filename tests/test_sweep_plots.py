"""What a study shows (medvs/study/plots.py) and its page (medvs report of a sweep folder).

The plots are checked on a runs table made here, whose medians and failures are known, through
the figures themselves (medvs.figures.mpl.captured_figures): what is drawn, not the pixels.
"""
import base64
import json
import re

import numpy as np
import pandas as pd
import pytest

from medvs.cli import main
from medvs.errors import ConfigError
from medvs.figures.mpl import captured_figures
from medvs.study import load_study
from medvs.study.plots import default_metric, write_study_plots

LAMBDAS = [0.5, 1.0, 2.0, 4.0]  # a geometric grid: a log axis
DELAYS = [0, 1, 3]  # not geometric (and a 0): a linear axis
SEEDS = 5


def _study(**extra):
    return load_study({"scenario": "scenarios/quickstart.yaml", "name": "demo", "seeds": SEEDS,
                       "controllers": ["p", "pi"], "metric": "final_pose_error_mm",
                       "parameters": {"controller.lambda": {"grid": LAMBDAS},
                                      "timing.delay_frames": {"grid": DELAYS}}, **extra})


def _error(lam, delay, controller, seed):
    """A made-up metric: smaller for a larger gain, pi twice p, a spread over the seeds."""
    return (1 + 0.1 * seed) / lam * (2 if controller == "pi" else 1) * (1 + delay)


def _table():
    """Every run of the study: at delay 3 the gains ≥ 2 diverge, and at (4, 1) the seeds 0 and 1 of pi do."""
    rows = []
    for lam in LAMBDAS:
        for d in DELAYS:
            for c in ("p", "pi"):
                for s in range(SEEDS):
                    bad = d == 3 and lam >= 2 or (lam, d, c) == (4.0, 1, "pi") and s < 2
                    rows.append({"controller": c, "seed": s, "status": "diverged" if bad else "completed",
                                 "controller.lambda": lam, "timing.delay_frames": d,
                                 "final_pose_error_mm": 1e3 if bad else _error(lam, d, c, s)})
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    study, _, base = _study()
    out = tmp_path_factory.mktemp("sweep")
    with captured_figures() as figs:
        paths = write_study_plots(_table(), out, study, base)
    return out, {p.name: figs[p] for p in paths}


def test_the_plots_are_the_cdf_each_parameter_and_the_heat_map_listed_with_captions(drawn):
    out, figs = drawn
    assert list(figs) == ["cdf.png", "vs_controller_lambda.png", "vs_timing_delay_frames.png",
                          "heatmap_controller_lambda__timing_delay_frames.png"]
    made = json.loads((out / "plots" / "plots.json").read_text())
    assert made["metric"] == "final_pose_error_mm"
    assert [f["file"] for f in made["figures"]] == list(figs) and all(f["caption"] for f in made["figures"])
    for name, f in figs.items():  # a student reads what each axis is: labels with units, a title
        assert "(mm)" in " ".join(ax.get_xlabel() + ax.get_ylabel() for ax in f.axes), name
        assert any(ax.get_xlabel() for ax in f.axes) and (f._suptitle or f.axes[0].get_title()), name


def test_the_cdf_counts_a_failed_run_at_infinity_and_names_it(drawn):
    _, figs = drawn
    ax = figs["cdf.png"].axes[0]
    table = _table()
    for line, c in zip([ln for ln in ax.get_lines() if ln.get_drawstyle().startswith("steps")], ("p", "pi")):
        rows = table[table.controller == c]
        n, failed = len(rows), int((rows.status == "diverged").sum())
        y = line.get_ydata()
        assert y[-1] == pytest.approx(1 - failed / n)  # the plateau: the runs that did not fail
        assert np.all(np.diff(y) >= 0) and y[0] == 0
        assert np.max(line.get_xdata()) < 1e3  # the failed runs' 1000 mm are not drawn as values
        assert f"{c}: {n} runs\n({failed} failed: {failed} diverged)" == line.get_label()
    assert ax.get_xscale() == "log"  # the errors span more than a decade
    assert "final_pose_error_mm (mm)" == ax.get_xlabel()
    # 12 points × 2 controllers: too many curves, so pooled per controller, and the title says so
    assert "per controller, pooled over 12 points of controller.lambda, timing.delay_frames" in ax.get_title().replace("\n", " ")


def test_the_cdf_draws_one_curve_per_point_when_they_are_few(tmp_path):
    """Two gains pooled in one curve read as one bimodal spread: few points get a curve each, named by its values."""
    study, _, base = _study(parameters={"controller.lambda": {"grid": [0.5, 1.0]}})
    table = _table()
    table = table[(table["timing.delay_frames"] == 0) & table["controller.lambda"].isin([0.5, 1.0])]
    with captured_figures() as figs:
        write_study_plots(table, tmp_path, study, base)
    ax = figs[tmp_path / "plots" / "cdf.png"].axes[0]
    steps = [ln for ln in ax.get_lines() if ln.get_drawstyle().startswith("steps")]
    assert [ln.get_label() for ln in steps] == [f"{c}, controller.lambda = {lam:g}: {SEEDS} runs"
                                                for lam in (0.5, 1.0) for c in ("p", "pi")]
    for line, (lam, c) in zip(steps, [(lam, c) for lam in (0.5, 1.0) for c in ("p", "pi")]):
        assert sorted(line.get_xdata()[1:]) == pytest.approx(sorted(_error(lam, 0, c, s) for s in range(SEEDS)))
    assert "per controller and point" in ax.get_title().replace("\n", " ")


def test_a_metric_no_run_has_is_said_on_every_figure_not_drawn_as_an_empty_axis(tmp_path):
    study, _, base = _study(metric="convergence_time_s")
    table = _table()
    table["convergence_time_s"] = pd.array([pd.NA] * len(table), dtype="Float64")  # no run converged, as in runs.parquet
    with captured_figures() as figs:
        paths = write_study_plots(table, tmp_path, study, base)
    for p in paths:
        texts = [t.get_text() for f in (figs[p],) for ax in f.axes for t in ax.texts] + [figs[p]._suptitle.get_text()
                                                                                         if figs[p]._suptitle else ""]
        assert any("no run has a value of convergence_time_s" in t for t in texts), p.name
    captions = json.loads((tmp_path / "plots" / "plots.json").read_text())["figures"]
    assert all("No run has a value of convergence_time_s" in f["caption"] for f in captions)
    assert list(figs[tmp_path / "plots" / "vs_controller_lambda.png"].axes[0].get_yticks()) == []  # not −0.04…0.04
    assert list(figs[tmp_path / "plots" / "cdf.png"].axes[0].get_xticks()) == []


def test_a_feature_error_is_labelled_with_the_unit_of_the_scenario_features(tmp_path):
    """The quickstart's point features are normalised image coordinates: no unit (not "SI units")."""
    study, _, base = _study(metric="final_feature_error")
    table = _table().assign(final_feature_error=lambda t: t["final_pose_error_mm"] * 1e-3)
    with captured_figures() as figs:
        write_study_plots(table, tmp_path, study, base)
    assert figs[tmp_path / "plots" / "cdf.png"].axes[0].get_xlabel() == "final_feature_error (no unit)"
    assert figs[tmp_path / "plots" / "vs_controller_lambda.png"].axes[0].get_ylabel() == "final_feature_error (no unit)"


def test_the_metric_against_a_parameter_is_the_median_with_the_failed_fraction_below(drawn):
    _, figs = drawn
    top, bottom = figs["vs_controller_lambda.png"].axes
    assert top.get_xscale() == "log" and bottom.get_xlabel() == "controller.lambda (1/s)"
    p = next(ln for ln in top.get_lines() if ln.get_label() == "p: median")
    table = _table()
    ok = table[(table.controller == "p") & (table.status != "diverged")]
    assert list(p.get_xdata()) == LAMBDAS
    np.testing.assert_allclose(p.get_ydata(), ok.groupby("controller.lambda")["final_pose_error_mm"].median())
    assert top.get_ylabel() == "final_pose_error_mm (mm)" and bottom.get_ylabel() == "failed runs (%)"
    fails = next(ln for ln in bottom.get_lines() if ln.get_label() == "pi")
    # pi at λ = 4: delay 3 (5 runs) and seeds 0, 1 at delay 1, of 15 runs
    np.testing.assert_allclose(fails.get_ydata(), [0, 0, 100 / 3, 700 / 15])
    delay_axes = figs["vs_timing_delay_frames.png"].axes
    assert delay_axes[-1].get_xscale() == "linear"
    assert [t.get_text() for t in delay_axes[-1].get_xticklabels()] == ["0", "1", "3"]


def test_the_heat_map_annotates_each_cell_with_its_median_and_marks_the_failed_cells(drawn):
    _, figs = drawn
    axes = [ax for ax in figs["heatmap_controller_lambda__timing_delay_frames.png"].axes if ax.get_images()]
    assert [ax.get_title() for ax in axes] == ["p (10 failed: 10 diverged)", "pi (12 failed: 12 diverged)"]
    p, pi = axes
    grid = p.get_images()[0].get_array()
    assert grid.shape == (len(DELAYS), len(LAMBDAS))  # delay up, gain across
    assert grid[0, 0] == pytest.approx(np.median([_error(0.5, 0, "p", s) for s in range(SEEDS)]))
    assert np.ma.is_masked(grid[2, 3]) and np.ma.is_masked(grid[2, 2]) and not np.ma.is_masked(grid[2, 1])
    texts = {(round(t.get_position()[0]), round(t.get_position()[1])): t.get_text() for t in pi.texts}
    assert texts[(3, 2)] == "diverged" and texts[(3, 1)].endswith("\n2/5 failed")
    assert float(texts[(3, 1)].split("\n")[0]) == pytest.approx(
        np.median([_error(4.0, 1, "pi", s) for s in range(2, SEEDS)]), rel=1e-2)
    hatched = [r for r in pi.patches if r.get_hatch()]
    assert sorted((r.get_x() + 0.5, r.get_y() + 0.5) for r in hatched) == [(2, 2), (3, 2)]


def test_the_metric_is_checked_against_the_known_names_and_defaults_by_the_scenario():
    with pytest.raises(ConfigError, match=r"<dict>: metric: .*did you mean 'final_pose_error_mm'"):
        _study(metric="final_pose_eror_mm")
    with pytest.raises(ConfigError) as bad:  # the closest few and how many there are, not a list cut mid-word
        _study(metric="max_retrack")
    text = str(bad.value)
    assert "one of the 28 scalar metrics" in text and "did you mean 'max_retreat_mm'" in text and "…" not in text
    _, _, base = _study()
    assert default_metric(base) == "final_feature_error"  # a positioning task that stops when converged
    breathing = load_study({"scenario": "scenarios/endoscope_breathing.yaml"})[2]
    assert default_metric(breathing) == "tracking_rms_error_mm"  # a moving target


def test_sweep_report_shows_the_summary_the_plots_and_the_runs_as_downloads(tmp_path, capsys):
    study = tmp_path / "s.yaml"
    study.write_text("scenario: {}\nparameters:\n  controller.lambda: {{grid: [0.5, 1.0]}}\n"
                     "  run.duration: {{values: [1.0]}}\nseeds: 2\n".format(
                         (__import__("pathlib").Path("scenarios/quickstart.yaml")).resolve()))
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--report"]) == 0
    assert "report.html" in capsys.readouterr().out
    page = (out / "report.html").read_text()
    plots = json.loads((out / "plots" / "plots.json").read_text())["figures"]
    assert page.count("<img") == len(plots) == 2  # the CDF and the metric against λ: one parameter varies
    assert "with run.duration = 1 in every run" in page
    assert "lower panel" not in page and "no run failed" in page  # no failure: no lower panel to point at
    assert "metric: final_feature_error" in page and "metric: &#x27;&#x27;" not in page and "metric: ''" not in page
    links = dict(re.findall(r'<a download="([^"]+)" href="data:[^;]+;base64,([^"]*)"', page))
    assert sorted(links) == ["runs.csv", "runs.parquet", "summary.parquet"]
    csv = base64.b64decode(links["runs.csv"]).decode()
    assert csv.splitlines()[0].startswith("run,run_id,point,controller,seed,status") and len(csv.splitlines()) == 5
    assert base64.b64decode(links["runs.parquet"]) == (out / "runs.parquet").read_bytes()
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0 and (out / "report.html").read_text().count("<img") == 2
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--no-plots", "-q"]) == 0
    assert not (out / "plots").exists()


def test_breathing_gain_delay_the_p_law_is_stable_below_the_delayed_integrator_bound(tmp_path):
    """studies/breathing_gain_delay.yaml, shortened: P alone, 8 s, the claims of docs/studies/breathing_gain_delay.md.

    The loop of one channel is e[k+1] = e[k] − λ Te e[k − D]: stable iff λ Te < 2 sin(π / (2(2D + 1)))
    (medvs analyze prints this bound). Its steady error under the breathing falls as |S(jω)| =
    ω / √(ω² + λ²) at the motion's harmonics (0.25 and 0.5 Hz), so doubling λ from 4 to 8 divides it
    by 1.69 to 1.90 (by 2 when ω ≪ λ).
    """
    import medvs

    study = load_study("studies/breathing_gain_delay.yaml")[0].model_dump(exclude_defaults=True)
    study.update(scenario="scenarios/endoscope_breathing.yaml", controllers=["p"], seeds=1)
    study["parameters"].update({"controller.lambda": {"grid": [4, 8, 16, 32]},
                                "timing.delay_frames": {"grid": [0, 2, 4]},
                                "run.duration": {"values": [8.0]}, "run.steady_after": {"values": [4.0]}})
    runs = medvs.sweep(study, out=tmp_path / "s", workers=2, plots=False)
    Te = 1 / 30
    for r in runs.to_dict("records"):
        lam, d = r["controller.lambda"], r["timing.delay_frames"]
        bound = 2 * np.sin(np.pi / (2 * (2 * d + 1))) / Te
        assert (r["status"] != "completed") == (lam > bound), (lam, d, bound, r["status"])
    e = runs[runs["timing.delay_frames"] == 0].set_index("controller.lambda")["tracking_rms_error_mm"]
    assert 1.6 < e[4] / e[8] < 2.0


def test_us_scanning_stiffness_settles_in_the_ticks_of_the_force_loop_with_a_floor_set_by_the_believed_k(tmp_path):
    """studies/us_scanning_stiffness.yaml, 6 of its 8 stiffnesses, 1 s (docs/studies/us_scanning_stiffness.md).

    The force row alone is e[n+1] = (1 − a) e[n] with a = λ1 Te k / k̂: the contact is kept iff |1 − a| < 1,
    and ‖e‖ enters its 2 % band after ⌈ln(0.02 ‖e₀‖ / |e₀|) / ln|1 − a|⌉ ticks where nothing else moves the
    force. The probe's turning (the confidence task, in the null space) rolls its convex face at an
    indentation rate r the law does not model; the loop holds it at a force error k̂ r / λ1, which grows
    with the believed stiffness k̂ and not with the true k. The image features follow their own tasks.
    """
    import math

    from medvs.bench import US2D_PLAIN

    import medvs

    study = load_study("studies/us_scanning_stiffness.yaml")[0].model_dump(exclude_defaults=True)
    study.update(scenario="scenarios/us_force_scanning.yaml")
    study["parameters"].update({"features.0.stiffness": {"grid": [60, 150, 250, 1000, 1500, 3000]},
                                "run.duration": {"values": [1.0]}})
    # The study's B-mode, without issue 19's artefacts (the closed form's premise: the turning's floor
    # well inside the 2 % band), for the single runs too.
    plain = {key: value["values"][0] for key, value in study["parameters"].items() if key.startswith("devices.probe.")}
    assert plain == {f"devices.probe.{name}": value for name, value in US2D_PLAIN.items()}
    runs = medvs.sweep(study, out=tmp_path / "s", workers=2, plots=False)
    assert len(runs) == 12
    k = {"scan_soft": 1000.0, "scan_stiff": 12000.0}
    Te, lam, depth = 0.01, 20.0, 0.01e-3
    for r in runs.to_dict("records"):
        a = lam * Te * k[r["phantom"]] / r["features.0.stiffness"]
        if abs(1 - a) > 1:
            assert r["status"] in ("contact_lost", "diverged", "force_limit"), r
            continue
        assert r["status"] == "completed", r
        e0 = 2.0 - k[r["phantom"]] * depth
        n = math.ceil(math.log(0.02 * r["initial_feature_error"] / e0) / math.log(abs(1 - a)))
        if r["phantom"] == "scan_soft":
            # The floor f (≤ 0.017 N) delays the band's entry to where |e₀|(1 − a)ⁿ = band − f: up to 4 ticks
            # at k̂ = 1500 (1 − a = 0.87), none where a is large.
            band = 0.02 * r["initial_feature_error"]
            n_floor = math.ceil(math.log((band - 0.017) / abs(e0)) / math.log(abs(1 - a)))
            assert n * Te - Te - 1e-9 <= r["settling_time_s"] <= n_floor * Te + Te + 1e-9, (r, n, n_floor)
        else:  # the floor, 9 and 18 mN, is a quarter and a half of the band (0.038 N): it delays
            assert n * Te - Te - 1e-9 <= r["settling_time_s"] <= n * Te + 0.1, (r, n)

    def log(phantom, stiffness, **extra):
        return medvs.load("scenarios/us_force_scanning.yaml", set={
            "phantom": phantom, "features.0.stiffness": stiffness, "start.cMo.t_mm.1": -depth * 1e3,
            "run.duration": 1.2, **plain, **extra}).run().log

    def floor_of(log):
        return np.abs(log.e[log.t >= 0.6, 0]).max()

    logs = {key: log(*key) for key in (("scan_soft", 250.0), ("scan_soft", 1500.0), ("scan_stiff", 1500.0))}
    floor = {key: floor_of(x) for key, x in logs.items()}
    # The turning makes the floor: without the confidence task's (λ2 → 0), once the vessel task's first turn
    # has passed, the force error is the closed form's.
    still = log("scan_soft", 1500.0, **{"controller.lambda_2": 1e-6})
    closed = still.e[0, 0] * (1 - lam * Te * k["scan_soft"] / 1500.0) ** np.arange(still.n)
    assert np.abs(still.e[:, 0] - closed)[still.t >= 0.6].max() < 0.05 * floor["scan_soft", 1500.0]
    assert 6 / 1.5 < floor["scan_soft", 1500.0] / floor["scan_soft", 250.0] < 6 * 1.5  # ∝ k̂ (6×)
    assert 1 / 1.5 < floor["scan_stiff", 1500.0] / floor["scan_soft", 1500.0] < 1.5  # not ∝ k (12×)
    ref = logs["scan_soft", 1500.0].e
    for key, x in logs.items():
        late = x.t >= 0.5
        assert np.degrees(np.abs(x.e[x.t >= 0.1, 1])).max() < 0.02, key  # the vessel on the axis
        assert np.degrees(x.e[0, 2]) > 1.9 and -1.0 < np.degrees(x.e[late, 2]).max() < 0.0, key
        assert np.degrees(np.abs(x.e[late, 2] - ref[late, 2])).max() < 0.5, key  # one path, whatever k̂


def test_ibvs4_seeds_the_spread_over_the_seeds_is_the_noise_alone(tmp_path):
    """studies/ibvs4_seeds.yaml, 3 seeds (docs/studies/ibvs4_seeds.md): the start pose is the same in every
    run, so without pixel noise the seeds give the same run to the last bit, and with it they differ; the
    larger gain ends closer in every seed.

    At λ = 0.4 the noiseless final error ‖e₀‖ (about 0.015) is far above the noise's own norm, σ/f √8 with
    σ = 0.2 px and f = 300 px (0.0019): ‖e₀ + n‖ − ‖e₀‖ ≈ n · e₀/‖e₀‖, one Gaussian of std σ/f (the noise of
    the last frame, on e's direction; what the loop fed back of earlier frames is λ Te ≈ 3 % of it). Each
    seed's shift is then below 4 σ/f (a chance of 6e-5 to fail)."""
    import medvs

    study = load_study("studies/ibvs4_seeds.yaml")[0].model_dump(exclude_defaults=True)
    study.update(scenario="scenarios/ibvs_4points.yaml", seeds=3)
    study["parameters"]["device.pixel_noise"] = {"values": [0.0, 0.2]}
    runs = medvs.sweep(study, out=tmp_path / "s", workers=2, plots=False)
    e = runs.pivot_table(index=["device.pixel_noise", "seed"], columns="controller.lambda",
                         values="final_feature_error")
    assert e.loc[0.0].nunique().tolist() == [1, 1]  # one value per gain over the 3 seeds
    assert e.loc[0.2].nunique().tolist() == [3, 3]
    assert (e[0.8] < e[0.4]).all()
    shift = e.loc[0.2, 0.4] - e.loc[0.0, 0.4]
    assert np.abs(shift).max() < 4 * 0.2 / 300 and e.loc[0.0, 0.4].iloc[0] > 5 * 0.2 / 300 * np.sqrt(8)


def test_a_new_metric_resumes_the_same_study_and_a_log_uniform_draw_gets_a_log_axis(tmp_path):
    """The metric changes the plots, not the runs: --resume keeps every run and draws the new metric."""
    import medvs

    study = {"scenario": "scenarios/quickstart.yaml", "seeds": 1, "metric": "final_feature_error",
             "parameters": {"controller.lambda": {"loguniform": [0.2, 5.0], "n": 3}, "run.duration": {"values": [1.0]}}}
    medvs.sweep(study, out=tmp_path / "s", workers=1)
    with captured_figures() as figs:
        runs = medvs.sweep({**study, "metric": "rms_feature_error"}, out=tmp_path / "s", workers=1, resume=True)
    assert runs.attrs["ran"] == 0
    assert json.loads((tmp_path / "s" / "plots" / "plots.json").read_text())["metric"] == "rms_feature_error"
    ax = next(f for p, f in figs.items() if p.name == "vs_controller_lambda.png").axes[-1]
    assert ax.get_xscale() == "log"
    assert not {round(x, 6) for x in runs["controller.lambda"]} & {round(x, 6) for x in ax.get_xticks()}
