//! The grape finding as what it is: over a range of obstacle stiffnesses, with crushing off, the peak contact
//! force of SMC and of SMART; a grape whose crush force lies between the two is crushed by SMC and spared by
//! SMART. No crush force is assumed.

use serde::Serialize;
use softsmart_sim::{LoadedScenario, RunOptions, SimError, run_trial};

use crate::findings::{Relation, Side, Trend};
use crate::runs::{RunRecord, file_mean};

/// The stiffnesses of the window, as multiples of the grape scenario's own.
pub const STIFFNESS_FACTORS: [f64; 5] = [1.0 / 9.0, 1.0 / 3.0, 1.0, 3.0, 9.0];

/// One stiffness of the window.
#[derive(Debug, Clone, Serialize)]
pub struct CrushWindow {
    /// Contact stiffness (N/m^e, e the obstacle's exponent).
    pub stiffness: f64,
    /// SMC's peak contact force (N).
    pub smc_peak_n: f64,
    /// SMART's peak contact force (N).
    pub smart_peak_n: f64,
    /// Whether SMART detected the contact.
    pub smart_detected: bool,
    /// The crush forces for which SMC crushes and SMART does not: (SMART's peak, SMC's peak], if not empty.
    pub window_n: Option<(f64, f64)>,
}

fn variant(l: &LoadedScenario, stiffness: f64) -> LoadedScenario {
    let mut v = l.clone();
    for o in &mut v.scenario.obstacles {
        o.stiffness = stiffness;
        o.crush_force = None;
    }
    v.scenario.experiment = format!("crush-window-{stiffness:.0}");
    v.file = format!("{}#stiffness={stiffness:.0},crush=off", l.file.display()).into();
    v
}

/// Runs the window (trial 0 of each grape scenario at each stiffness); empty without both grape scenarios.
pub fn crush_window(scenarios: &[LoadedScenario]) -> Result<(Vec<CrushWindow>, Vec<RunRecord>), SimError> {
    let (Some(smc), Some(smart)) =
        (crate::find_scenario(scenarios, "grape", "smc"), crate::find_scenario(scenarios, "grape", "smart"))
    else {
        return Ok((Vec::new(), Vec::new()));
    };
    let Some(k0) = smc.scenario.obstacles.first().map(|o| o.stiffness) else {
        return Ok((Vec::new(), Vec::new()));
    };
    let mut rows = Vec::new();
    let mut runs = Vec::new();
    for f in STIFFNESS_FACTORS {
        let k = k0 * f;
        let (a, b) = (variant(smc, k), variant(smart, k));
        let (ra, rb) =
            rayon::join(|| run_trial(&a, 0, &RunOptions::default()), || run_trial(&b, 0, &RunOptions::default()));
        let (ra, rb) = (ra?, rb?);
        let (pa, pb) = (ra.metrics.peak_contact_force_n.unwrap_or(0.0), rb.metrics.peak_contact_force_n.unwrap_or(0.0));
        let smart_detected = rb.trace.rows.iter().any(|r| r.mode == 1);
        rows.push(CrushWindow {
            stiffness: k,
            smc_peak_n: pa,
            smart_peak_n: pb,
            smart_detected,
            window_n: (pb < pa).then_some((pb, pa)),
        });
        runs.push(RunRecord::new(&a, &ra));
        runs.push(RunRecord::new(&b, &rb));
    }
    Ok((rows, runs))
}

/// The trend at the grape's own stiffness: SMART's peak force below SMC's (crushing off).
pub fn trend(scenarios: &[LoadedScenario], window: &[CrushWindow], runs: &[RunRecord]) -> Option<Trend> {
    let (smc, smart) =
        (crate::find_scenario(scenarios, "grape", "smc")?, crate::find_scenario(scenarios, "grape", "smart")?);
    let k0 = smc.scenario.obstacles.first()?.stiffness;
    window.iter().find(|w| w.stiffness == k0)?;
    let side = |l: &LoadedScenario| {
        let file = variant(l, k0).file.display().to_string();
        let (value, _) = file_mean(runs, &file, "peak_contact_force_n")?;
        Some(Side { file, metric: "peak_contact_force_n".into(), value })
    };
    Some(crate::findings::trend(
        format!("grape at its stiffness ({k0:.0} N/m^e), crushing off: SMART's peak contact force is below SMC's"),
        side(smart)?,
        Relation::Less,
        side(smc)?,
    ))
}
