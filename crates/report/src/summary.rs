//! `summary.md`: every sentence that states a result or a number is made from this run's numbers (and the
//! scenarios' settings); what does not depend on them is headings and definitions.

use std::fmt::Write;
use std::path::Path;

use serde::Serialize;
use softsmart_data::{MetricsSettings, ReadOptions, compute_metrics, read_authors_log};
use softsmart_model::paper::{DETECTION_THRESHOLD_NM, TABLE_SMART, TABLE_SMC, TableRow};
use softsmart_sim::LoadedScenario;
use statrs::statistics::Statistics;

use crate::Reproduction;
use crate::runs::{RunRecord, metric_value};

/// The authors' stiff-obstacle logs by our metric rules (mean of their three trials each).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct AuthorsTable {
    /// SMC (`0531/smc_contact`): NCAP, MPO.
    pub smc: (f64, f64),
    /// SMART (`0531/nssmc_contact`).
    pub smart: (f64, f64),
}

/// Reads `data/0531/{smc,nssmc}_contact/trial_{1,2,3}.txt`; the reason when it cannot.
pub fn authors_table(data: &Path) -> Result<AuthorsTable, String> {
    let s = MetricsSettings::default();
    let set = |name: &str| -> Result<(f64, f64), String> {
        let mut v = Vec::new();
        for n in 1..=3 {
            let p = data.join(format!("0531/{name}/trial_{n}.txt"));
            let log = read_authors_log(&p, &ReadOptions::default()).map_err(|e| e.to_string())?;
            let tr = log.to_trace().ok_or_else(|| format!("{}: not a closed-loop log", p.display()))?;
            let m = compute_metrics(&tr, &s);
            v.push((m.ncap.ok_or("no contact found")?, m.mpo_rad.ok_or("no release found")?));
        }
        Ok((v.iter().map(|x| x.0).mean(), v.iter().map(|x| x.1).mean()))
    };
    Ok(AuthorsTable { smc: set("smc_contact")?, smart: set("nssmc_contact")? })
}

fn of<'a>(runs: &'a [RunRecord], sc: &'a str, c: &'a str) -> impl Iterator<Item = &'a RunRecord> + 'a {
    runs.iter().filter(move |r| r.scenario == sc && r.controller == c)
}

fn mean(runs: &[RunRecord], sc: &str, c: &str, metric: &str) -> Option<f64> {
    let v: Vec<f64> = of(runs, sc, c).filter_map(|r| metric_value(&r.metrics, metric)).collect();
    (!v.is_empty()).then(|| v.iter().mean())
}

fn f1(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.1}"))
}

fn f4(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.4}"))
}

/// mean ± sample sd (statrs), or the value alone for one run.
fn stats(runs: &[RunRecord], sc: &str, c: &str, metric: &str) -> String {
    let v: Vec<f64> = of(runs, sc, c).filter_map(|r| metric_value(&r.metrics, metric)).collect();
    match v.len() {
        0 => "–".into(),
        1 => format!("{:.4}", v[0]),
        _ => format!("{:.4} ± {:.4}", v.iter().mean(), v.iter().std_dev()),
    }
}

fn scenario<'a>(r: &'a Reproduction, sc: &str, c: &str) -> Option<&'a LoadedScenario> {
    crate::find_scenario(&r.scenarios, sc, c)
}

fn compare(ours: f64, theirs: f64) -> &'static str {
    if ours < theirs {
        "lower than"
    } else if ours > theirs {
        "higher than"
    } else {
        "equal to"
    }
}

fn paper_table(s: &mut String, r: &Reproduction) {
    let runs = &r.runs;
    let m = |c: &str, k: &str| mean(runs, "stiff", c, k);
    let n = of(runs, "stiff", "smart").count();
    let _ = writeln!(s, "## The paper's table beside ours (stiff obstacle, mean of {n} trials)\n");
    let _ =
        writeln!(s, "| metric | paper SMC | paper SMART | simulated SMC | simulated SMART |\n|---|---|---|---|---|");
    let row = |name: &str, p: fn(&TableRow) -> f64, k: &str| {
        format!("| {name} | {} | {} | {} | {} |\n", p(&TABLE_SMC), p(&TABLE_SMART), f4(m("smc", k)), f4(m("smart", k)))
    };
    s.push_str(&row("NCAP", |t| t.ncap, "ncap"));
    s.push_str(&row("MPO (rad)", |t| t.mpo_rad, "mpo_rad"));
    s.push('\n');
    match &r.authors {
        Ok(a) => {
            let _ = writeln!(
                s,
                "The authors' logs give {:.3} / {:.3} (NCAP) and {:.3} / {:.3} rad (MPO), SMC / SMART, by the same rules \
                 (`softsmart metrics`).",
                a.smc.0, a.smart.0, a.smc.1, a.smart.1
            );
        }
        Err(e) => {
            let _ = writeln!(s, "The authors' logs were not read ({e}): their table is not computed here.");
        }
    }
    if let (Some(ours), Some(sc)) = (m("smart", "ncap"), scenario(r, "stiff", "smart")) {
        let set = &sc.scenario.settings;
        let b = softsmart_control::settings::torque_budget(
            set.model.identified.alpha,
            softsmart_model::pressure_map(sc.scenario.plant.psi)[0],
            &set.limits,
        );
        let th = set.switching.tracking_to_compliance_tau;
        let _ = writeln!(
            s,
            "Our simulated SMART's NCAP ({ours:.4}) is {} the paper's ({}). Ours detects at Δ_th1 = {th:.3} N·m, {:.2} of \
             chamber 1's torque budget B = {b:.3} N·m; the paper's Δ_th1 is {DETECTION_THRESHOLD_NM} N·m, {:.2} of B.",
            compare(ours, TABLE_SMART.ncap),
            TABLE_SMART.ncap,
            th / b,
            DETECTION_THRESHOLD_NM / b
        );
    }
    s.push('\n');
}

fn eta_section(s: &mut String, r: &Reproduction) {
    let runs = &r.runs;
    let tv = |sc: &str| mean(runs, sc, "smart", "pressure_total_variation_mpa");
    let fd = |sc: &str| mean(runs, sc, "smart", "false_detections");
    let (Some(a10), Some(a100), Some(b10), Some(b100)) =
        (tv("sweep-eta-eq13-10"), tv("sweep-eta-eq13-100"), tv("sweep-eta-10"), tv("sweep-eta-100"))
    else {
        return;
    };
    let _ = writeln!(s, "\n## The η sweep with the paper's observer and with ours\n");
    let (r13, r9) = (a100 / a10, b100 / b10);
    let scale = scenario(r, "sweep-eta-10", "smart").map(|l| {
        let m = &l.scenario.settings.model;
        let th = l.scenario.plant.rest_angle();
        softsmart_model::inertia(&m.geometry, th, m.signed_offset(l.scenario.plant.psi, th)) / m.identified.alpha
    });
    let _ = writeln!(
        s,
        "With the paper's observer (eq. 13 fed the command) η scales the observer's integral action \
         (ż ∋ −k_w·b·u_s = k_w·η·sat(σ/μ)); with ours (eq. 9 fed the measured pressure) η enters only u_s, scaled by \
         M/α0 = {}. Going from η = 10 to η = 100 multiplies the pressure total variation by {r13:.2} with eq. 13 and by \
         {r9:.2} with ours; false detections per run go from {} to {} with eq. 13 and from {} to {} with ours.\n",
        scale.map_or("–".into(), |x| format!("{x:.1e} MPa·s²")),
        f1(fd("sweep-eta-eq13-10")),
        f1(fd("sweep-eta-eq13-100")),
        f1(fd("sweep-eta-10")),
        f1(fd("sweep-eta-100")),
    );
    let _ = writeln!(
        s,
        "| η | pressure TV, eq. 13 (MPa) | false detections, eq. 13 | pressure TV, ours (MPa) | false detections, ours |\n|---|---|---|---|---|"
    );
    for v in ["0.1", "10", "100"] {
        let (a, b) = (format!("sweep-eta-eq13-{v}"), format!("sweep-eta-{v}"));
        let _ = writeln!(s, "| {v} | {} | {} | {} | {} |", f4(tv(&a)), f1(fd(&a)), f4(tv(&b)), f1(fd(&b)));
    }
}

fn window_section(s: &mut String, r: &Reproduction) {
    if r.window.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## The grape: which crush forces separate SMC from SMART\n");
    let _ = writeln!(
        s,
        "Crushing off, trial 0, the grape scenarios at {} stiffnesses: a grape whose crush force lies in the window is \
         crushed by SMC and spared by SMART.\n",
        r.window.len()
    );
    let _ = writeln!(
        s,
        "| stiffness (N/m^e) | SMC peak (N) | SMART peak (N) | SMART detected | window (N) |\n|---|---|---|---|---|"
    );
    for w in &r.window {
        let win = w.window_n.map_or("none: SMART pressed as hard".into(), |(a, b)| format!("({a:.3}, {b:.3}]"));
        let _ = writeln!(
            s,
            "| {:.0} | {:.3} | {:.3} | {} | {win} |",
            w.stiffness, w.smc_peak_n, w.smart_peak_n, w.smart_detected
        );
    }
    let crush =
        scenario(r, "grape", "smc").and_then(|l| l.scenario.obstacles.first().map(|o| (o.stiffness, o.crush_force)));
    if let Some((k, Some(c))) = crush
        && let Some(w) = r.window.iter().find(|w| w.stiffness == k)
    {
        let inside = w.window_n.is_some_and(|(a, b)| c > a && c <= b);
        let _ = writeln!(
            s,
            "\nThe grape scenarios' crush force, {c} N, is {} the window at their stiffness, so in Fig. 8 {}.",
            if inside { "inside" } else { "outside" },
            if inside { "SMC crushes the grape and SMART does not" } else { "both or neither crush it" }
        );
    }
}

/// The summary in Markdown.
pub fn summary_md(r: &Reproduction) -> String {
    let runs = &r.runs;
    let mut s = String::from("# softsmart reproduce\n\n");
    let mut trials: Vec<u32> = r.scenarios.iter().map(|l| l.scenario.trials).collect();
    trials.sort_unstable();
    trials.dedup();
    let per = trials.iter().map(u32::to_string).collect::<Vec<_>>().join(" or ");
    let _ = writeln!(
        s,
        "{} simulated runs in {:.2} s: {} scenarios of {per} trials each (different noise seeds) and {} runs of the crush \
         window.\n",
        runs.len(),
        r.seconds,
        r.scenarios.len(),
        runs.len() - r.results.len()
    );
    paper_table(&mut s, r);
    let held = r.trends.iter().filter(|t| t.holds).count();
    let _ = writeln!(s, "## Findings of the paper (SPEC §8): {held} of {} hold\n", r.trends.len());
    let _ = writeln!(s, "| finding | holds | left (mean) | relation | right (mean) |\n|---|---|---|---|---|");
    for t in &r.trends {
        let _ = writeln!(
            s,
            "| {} | {} | {} = {:.4} | {} | {} = {:.4} |",
            t.name,
            if t.holds { "yes" } else { "**no**" },
            t.left.metric,
            t.left.value,
            t.relation.symbol(),
            t.right.metric,
            t.right.value
        );
    }
    let _ = writeln!(s, "\n| rule | holds | file | values per run |\n|---|---|---|---|");
    for c in &r.checks {
        let _ = writeln!(
            s,
            "| {}: {} | {} | {} | {:?} |",
            c.name,
            c.rule,
            if c.holds { "yes" } else { "**no**" },
            c.file,
            c.values
        );
    }
    eta_section(&mut s, r);
    window_section(&mut s, r);
    s.push_str("\n## All experiments (mean ± sd over trials)\n\n");
    s.push_str("| experiment | controller | NCAP | MPO (rad) | RMSE (rad) | peak force (N) | crushed | detection latency (s) | false detections | mode switches | pressure TV (MPa) | control energy (MPa²·s) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut keys: Vec<(String, &str)> = runs.iter().map(|r| (r.scenario.clone(), r.controller)).collect();
    keys.sort();
    keys.dedup();
    for (sc, c) in keys {
        let crushed: Vec<String> =
            of(runs, &sc, c).map(|r| r.metrics.crushed.map_or("–".into(), |b| b.to_string())).collect();
        let fd: Vec<u32> = of(runs, &sc, c).map(|r| r.metrics.false_detections).collect();
        let st = |k: &str| stats(runs, &sc, c, k);
        let _ = writeln!(
            s,
            "| {sc} | {c} | {} | {} | {} | {} | {} | {} | {fd:?} | {} | {} | {} |",
            st("ncap"),
            st("mpo_rad"),
            st("rmse_rad"),
            st("peak_contact_force_n"),
            crushed.join(" "),
            st("detection_latency_s"),
            st("mode_switches"),
            st("pressure_total_variation_mpa"),
            st("control_energy"),
        );
    }
    s.push_str("\nMetric definitions: the docs of `softsmart_data::metrics` (README, section Metrics).\n");
    segment_section(&mut s, r);
    s
}

/// Beyond the paper: the 2-DOF experiments, one row per trial.
fn segment_section(s: &mut String, r: &Reproduction) {
    if r.segment.is_empty() {
        return;
    }
    s.push_str("\n## Beyond the paper: the segment bending in any direction (2-DOF)\n\n");
    s.push_str("| scenario | controller | trial | RMSE (°) | detection latency (s) | contact direction error (°) | peak force (N) | false detections | final mode |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let opt = |v: Option<f64>, f: f64| v.map_or("–".to_string(), |v| format!("{:.2}", v * f));
    for (l, trials) in &r.segment {
        let name = l.file.rsplit('/').next().unwrap_or(&l.file);
        for t in trials {
            let m = &t.metrics;
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {:.2} | {} | {} | {:.2} | {} | {:?} |",
                l.scenario.controller.name(),
                t.trial,
                m.rmse_rad.to_degrees(),
                opt(m.detection_latency_s, 1.0),
                opt(m.contact_direction_error_rad, 180.0 / core::f64::consts::PI),
                m.peak_force_n,
                m.false_detections,
                m.final_mode
            );
        }
    }
    s.push_str("\nMetric definitions: the docs of `softsmart_sim::segment_run`. Figure: `segment.png` (the paths in the (θx, θy) plane).\n");
    for f in &r.segment_excitations {
        let name = f.rsplit('/').next().unwrap_or(f);
        let _ = writeln!(
            s,
            "\n`{name}` is the identification excitation (open loop), not a control experiment, so it is not run here: `softsmart identify --dof 2` fits its traces (README, 2-DOF)."
        );
    }
}
