#!/usr/bin/env bash
# Lab 2 — rejecting physiological motion (docs/labs/lab2_physiological_motion.md).
#
# Runs every case of the lab with `medvs` (must be on PATH) using only --set
# overrides of the shipped scenarios, then prints the results tables in
# Markdown. Usage, from anywhere:
#
#   bash docs/labs/lab2_run.sh               # results in results/lab2/, tables on stdout
#   OUT=/tmp/lab2 bash docs/labs/lab2_run.sh
#
# Environment: OUT (results folder, default results/lab2), SCN (folder of the
# shipped scenarios, default the repository's scenarios/). About 80 simulated runs and
# 10 analyses,
# 5-6 minutes on two cores (the beating-heart comparisons take ~15 s each).
# `medvs compare` already uses every core: nothing here runs in parallel.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
SCN=${SCN:-$here/../../scenarios}
OUT=${OUT:-results/lab2}
LAB=lab2_run.sh
. "$here/lab_common.sh"

# (a) The delay bound λTe < 2 sin(π/(2(2d+1))): 30 Hz, so λ < 60, 30, 18.54 1/s for d = 0, 1, 2.
#     10 % below and 10 % above, on the ramp (constant_velocity) and, for d = 1, on breathing.
for case in "0 54" "0 66" "1 27" "1 33" "2 16.7" "2 20.4"; do
    set -- $case
    run "bound_cv_d$1_l$2" constant_velocity --set timing.delay_frames=$1 --set controller.lambda=$2
    ana "an_bound_d$1_l$2" constant_velocity --controllers p --set timing.delay_frames=$1 --set controllers.p.lambda=$2
done
run bound_eb_d1_l27 endoscope_breathing --set controller.lambda=27
run bound_eb_d1_l33 endoscope_breathing --set controller.lambda=33

# (b) P vs PI on the ramp.
comp ramp            constant_velocity p,pi
comp ramp_p4         constant_velocity p  --set controllers.p.lambda=4
comp ramp_pff        constant_velocity p  --set controllers.p.feedforward=true
comp ramp_pi_ki05    constant_velocity pi --set controllers.pi.ki=0.5
comp ramp_pi_ki8     constant_velocity pi --set controllers.pi.ki=8

# (c) Repetitive vs P on breathing; wrong period, irregular period, period estimated online.
comp breath          endoscope_breathing p,pi,repetitive,predictive
comp breath_still    endoscope_breathing p,predictive --set "motion=[]"
comp breath_T38      endoscope_breathing p,repetitive,predictive \
    --set controllers.repetitive.period=3.8 --set controllers.predictive.period=3.8
ana an_breath_T38   endoscope_breathing --controllers p,repetitive,predictive \
    --set controllers.repetitive.period=3.8 --set controllers.predictive.period=3.8
comp breath_var05    endoscope_breathing p,repetitive,predictive --seeds 3 --set motion.0.period_variability=0.05
comp breath_var10    endoscope_breathing p,repetitive,predictive --seeds 3 --set motion.0.period_variability=0.1
comp breath_online   endoscope_breathing p,repetitive,predictive \
    --set controllers.repetitive.period=null --set controllers.predictive.period=null
comp breath_T3967    endoscope_breathing repetitive,predictive \
    --set controllers.repetitive.period=3.96667 --set controllers.predictive.period=3.96667

# The period the online estimate ends with is metrics.json's controller_info.period_s: one run
# of each law as the scenario's controller (the same laws as controllers.repetitive /
# controllers.predictive, with period: null).
run period_repetitive endoscope_breathing --set "controller={type: repetitive, lambda: 4.0, period: null}"
run period_predictive endoscope_breathing \
    --set "controller={type: predictive, lambda: 4.0, period: null, harmonics: 3, measurement_noise: 1.0e-7}"

# (d) The Q filter: q = 0.9 / 0.98 (default) / 0.99, and a constant Q (q_lowpass = 0).
QVARIANTS=(--set "controllers.rep_q90={type: repetitive, lambda: 4, period: 4, q: 0.9}"
           --set "controllers.rep_q99={type: repetitive, lambda: 4, period: 4, q: 0.99}"
           --set "controllers.rep_fir0={type: repetitive, lambda: 4, period: 4, q_lowpass: 0}")
ana an_qfilter      endoscope_breathing --controllers repetitive,rep_q90,rep_q99,rep_fir0 "${QVARIANTS[@]}"
ana an_fir0         endoscope_breathing --controllers p,repetitive,rep_fir0 "${QVARIANTS[@]}"
comp q_exact         endoscope_breathing repetitive,rep_q90,rep_q99,rep_fir0 "${QVARIANTS[@]}"
comp q_var05         endoscope_breathing repetitive,rep_q90,rep_q99,rep_fir0 --seeds 3 "${QVARIANTS[@]}" \
    --set motion.0.period_variability=0.05

# (e) Beating heart: P vs repetitive (heart period) vs predictive (heart + breathing).
comp heart           beating_heart p,repetitive,predictive
ana an_heart        beating_heart
comp heart_ideal     beating_heart p,repetitive,predictive --set robot.dynamics.type=none
ana an_heart_ideal  beating_heart --set robot.dynamics.type=none
comp heart_still     beating_heart p,predictive --set "motion=[]"
comp heart_noextra   beating_heart predictive --set "controllers.predictive.extra_periods=[]"
comp heart_var       beating_heart p,repetitive,predictive \
    --set motion.0.rate_variability=0.03 --set motion.0.breathing_rate_variability=0.1

# ---------------------------------------------------------------------------
# Tables (standard-library Python: metrics.json, comparison.csv and the printed analyses).
python3 - "$OUT" <<'PY'
import csv, json, math, re, sys
from pathlib import Path

out = Path(sys.argv[1])


def f(x, digits=3):
    if x in (None, ""):
        return "—"
    x = float(x)
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.{digits}g}"


def analysis_rows(name):
    """Rows of a printed analysis table: controller -> list of cells."""
    p = out / f"{name}.txt"
    rows = {}
    if not p.exists():
        return rows
    lines = p.read_text().splitlines()
    for i, line in enumerate(lines):
        if line.strip().startswith("controller"):
            for body in lines[i + 2:]:
                if not body.startswith("  ") or body.strip().startswith("sensitivity plot"):
                    break
                cells = re.split(r"\s{2,}", body.strip())
                rows.setdefault(cells[0], cells[1:])
            break
    return rows


print("### (a) The delay bound\n")
print("| scenario | d | bound λ < 2 sin(π/(2(2d+1)))/Te (1/s) | λ (1/s) | λTe | status | steady RMS ‖e‖ | modulus margin (analyze) | max \\|pole\\| (analyze) |")
print("|---|---|---|---|---|---|---|---|---|")
for d, lam in ((0, 54), (0, 66), (1, 27), (1, 33), (2, 16.7), (2, 20.4)):
    m = json.loads((out / f"bound_cv_d{d}_l{lam}" / "metrics.json").read_text())
    bound = 2 * math.sin(math.pi / (2 * (2 * d + 1))) * 30
    a = analysis_rows(f"an_bound_d{d}_l{lam}").get("p", ["—"] * 6)
    print(f"| constant_velocity | {d} | {bound:.4g} | {lam} | {lam / 30:.3g} | {m['status']} ({m['status_detail']}) | "
          f"{f(m.get('tracking_rms_error'))} | {a[2]} | {a[4]} |")
for lam in (27, 33):
    m = json.loads((out / f"bound_eb_d1_l{lam}" / "metrics.json").read_text())
    print(f"| endoscope_breathing | 1 | 30 | {lam} | {lam / 30:.3g} | {m['status']} ({m['status_detail']}) | "
          f"{f(m.get('tracking_rms_error'))} | — | — |")


def comparison(title, cases):
    print(f"\n### {title}\n")
    print("| case | controller | RMS ‖e‖ (± std over seeds) | max ‖e‖ | RMS 3D (mm) | settling (s) | effort RMS | status |")
    print("|---|---|---|---|---|---|---|---|")
    for label, name in cases:
        p = out / name / "comparison.csv"
        if not p.exists():
            print(f"| {label} | (missing) |||||||")
            continue
        for r in csv.DictReader(open(p)):
            rms = f(r["rms_error"]) + (f" ± {f(r['rms_error_std'], 2)}" if int(r["runs"]) > 1 else "")
            print(f"| {label} | {r['controller']} | {rms} | {f(r['max_error'])} | {f(r['rms_error_mm'])} | "
                  f"{f(r['settling_time_s'])} | {f(r['control_effort_rms'])} | {r['statuses']} |")


comparison("(b) P vs PI on the ramp (constant_velocity)", [
    ("shipped (P λ = 2, PI λ = 2, ki = 2)", "ramp"), ("P, λ = 4", "ramp_p4"),
    ("P + feedforward", "ramp_pff"), ("PI, ki = 0.5", "ramp_pi_ki05"), ("PI, ki = 8", "ramp_pi_ki8")])
comparison("(c) Breathing (endoscope_breathing)", [
    ("shipped (T = 4 s, known)", "breath"), ("no motion (noise floor)", "breath_still"),
    ("controllers told T = 3.8 s", "breath_T38"), ("period variability 5 %, 3 seeds", "breath_var05"),
    ("period variability 10 %, 3 seeds", "breath_var10"), ("period estimated online", "breath_online"),
    ("controllers told T = 3.96667 s (119 ticks)", "breath_T3967")])
for law in ("repetitive", "predictive"):
    p = out / f"period_{law}" / "metrics.json"
    if p.exists():
        T = json.loads(p.read_text())["controller_info"].get("period_s")
        print(f"\nOnline estimate ({law}, `controller_info.period_s` of metrics.json): "
              f"{f(T, 4)} s = {f(T * 30, 4)} ticks (true: 4 s = 120 ticks)")
comparison("(d) The Q filter (endoscope_breathing)", [
    ("exact period", "q_exact"), ("period variability 5 %, 3 seeds", "q_var05")])
comparison("(e) Beating heart (beating_heart)", [
    ("shipped (robot 30 Hz second order)", "heart"), ("ideal robot (dynamics none)", "heart_ideal"),
    ("no motion (noise floor)", "heart_still"), ("predictor without the breathing", "heart_noextra"),
    ("heart rate ±3 %, breathing ±10 %", "heart_var")])

print("\n### Analyses (`medvs analyze` output)\n")
for name in ("an_breath_T38", "an_qfilter", "an_fir0", "an_heart", "an_heart_ideal"):
    p = out / f"{name}.txt"
    print(f"`{name}`:\n\n```")
    print(p.read_text().rstrip() if p.exists() else "(missing)")
    print("```\n")
PY
