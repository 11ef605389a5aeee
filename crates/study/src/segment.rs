//! The 2-DOF detection study (`softsmart study detection --dof 2`, issue 13's "as good as the 1-DOF defaults"):
//! SMART on the segment bending in any direction, over the uncertainty the planar study draws (`crate`): plant
//! k, d and α within the model file's bounds, the regulators' time constants and delay over the fitted range, the
//! capture noise. A share of the trials is free motion: the circle of `scenarios/circle-smart.toml` (θ = 20°,
//! from a random ψ0), or the wall trials' reach and hold with no wall ([`FREE_REACH_SHARE`]). The rest is a wall
//! in a random direction (a plane across it, hit on the reach of `scenarios/wall-east-smart.toml` from 3° to 20°,
//! at a random share of the way, with a stiffness of 200 N/m to 2·10⁴ N/m, taken away 2–8 s after the reach
//! ends). The controller is the 2-DOF scenarios' (its nominal model
//! the paper's, the vertices rounded over ±10°, the observer fed the measured pressures, the inner pressure loop
//! with the nominal regulator time constants). Trial i's draws come from (seed, i) alone, so shards give the
//! same trials.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use softsmart_control::segment::{PressureLoop, SegmentReferenceSpec};
use softsmart_control::{Mode, Settings};
use softsmart_model::{Model, NullCriterion};
use softsmart_noise::Noise;
use softsmart_sim::capture::CaptureParams;
use softsmart_sim::segment_plant::{SegmentObstacleSpec, SegmentPlant, SegmentShape};
use softsmart_sim::segment_run::{LoadedSegmentScenario, SegmentMetrics, SegmentScenario, run_segment_trial};
use softsmart_sim::{Drive, Regulator};

use crate::{Histogram, Shard, Spread, StudyError, StudySpec, spread, trial_seed};

/// The 2-DOF scenarios' vertex rounding (rad): ±10°.
const VERTEX_ROUNDING: f64 = 0.174_532_925_199_432_95;
/// The circle's and the reach's bend (rad): 20°.
const BEND: f64 = 0.349_065_850_398_865_9;
/// The reach's start bend (rad): 3°.
const START_BEND: f64 = 0.052_359_877_559_829_89;
/// The share of the trials that are not circles which reach and hold with no wall (a tenth of the study, beside
/// the circles' 30 %): the false detections of a target that stops, which a circle never does.
pub const FREE_REACH_SHARE: f64 = 1.0 / 7.0;

/// What a trial does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SegmentTrialKind {
    /// The circle, free.
    Circle,
    /// The reach and hold, free.
    Reach,
    /// The reach into a wall.
    Wall,
}

/// The 2-DOF study of `trials` trials from `seed`: the planar study's spec (`StudySpec::new`: the settings
/// default to `crate::default_settings`, the model to `crate::identified_sysid`, the controller's nominal model
/// is the model's, 30 % of the trials are free motion), with the nominal model's vertices rounded as the 2-DOF
/// scenarios'.
pub fn segment_spec(trials: u32, seed: u64, settings: Option<Settings>, model: Option<Model>) -> StudySpec {
    let mut spec = StudySpec::new(trials, seed, settings, model);
    spec.settings.model.offset.vertex_rounding = VERTEX_ROUNDING;
    spec
}

/// [`segment_spec`] of the settings and model in `files` (read as `StudySpec::from_files` reads them), its plants
/// drawn as `files.plants` says. A lab's plant is the planar study's, and refused before anything is read: the
/// 2-DOF study draws its own.
pub fn segment_spec_of(trials: u32, seed: u64, files: crate::StudyFiles) -> Result<StudySpec, crate::StudyError> {
    if files.plant.is_some() {
        return Err(crate::StudyError::Setting {
            field: "plant",
            value: "given (--plant)".into(),
            expected: "none with --dof 2: a lab's planar plant is the planar study's; the 2-DOF study draws its own",
        });
    }
    let planar = StudySpec::from_files(trials, seed, files)?;
    // The 2-DOF SMART's own check of its detector, before any trial runs: it would refuse at the first one.
    softsmart_control::segment::change_parameters(&planar.settings).map_err(|e| crate::StudyError::Setting {
        field: "settings",
        value: e.to_string(),
        expected: "a detector the 2-DOF SMART takes (--dof 2)",
    })?;
    Ok(segment_spec(trials, seed, Some(planar.settings), Some(planar.model)).with_plants(files.plants))
}

/// One trial's draws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentDraw {
    /// The circle, a free reach or a wall.
    pub kind: SegmentTrialKind,
    /// Plant stiffness (N·m/rad).
    pub k: f64,
    /// Plant damping (N·m·s/rad).
    pub d: f64,
    /// Plant pressure gain (N·m/MPa).
    pub alpha: f64,
    /// Regulator fill and vent time constants and delay (s).
    pub regulator: [f64; 3],
    /// Capture noise on θx and θy (rad).
    pub theta_noise: f64,
    /// The circle's start ψ0, or the wall's direction (rad).
    pub direction: f64,
    /// Where the wall stands, as a share of the reach from 3° to 20°.
    pub obstacle_at: f64,
    /// The wall's stiffness (N/m).
    pub stiffness: f64,
    /// Seconds after the reach ends that the wall is taken away (the free reach's hold is as long).
    pub removed_after: f64,
}

impl SegmentDraw {
    /// Free motion: no wall.
    pub fn free(&self) -> bool {
        self.kind != SegmentTrialKind::Wall
    }
}

/// One trial: its draws and its metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord {
    /// Trial index.
    pub trial: u32,
    /// Its draws.
    pub draw: SegmentDraw,
    /// Its metrics.
    pub metrics: SegmentMetrics,
    /// Duration (s).
    pub duration_s: f64,
}

/// The 2-DOF study's figures (`study.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentStudy {
    /// Degrees of freedom: 2.
    pub dof: u8,
    /// Trials in the whole study, its seed and this shard.
    pub trials: u32,
    /// See `trials`.
    pub seed: u64,
    /// See `trials`.
    pub shard: String,
    /// Wall trials run, and those detected.
    pub contact_trials: u32,
    /// See `contact_trials`.
    pub detected: u32,
    /// Detection latency over the detected walls (s).
    pub latency_s: Spread,
    /// Contact-direction error at detection (°).
    pub direction_error_deg: Spread,
    /// Peak contact force over the wall trials (N).
    pub peak_force_n: Spread,
    /// Free-motion trials run (circles and free reaches), and the false detections in all trials (a detection with
    /// no contact).
    pub free_trials: u32,
    /// The free reaches among `free_trials`.
    pub free_reach_trials: u32,
    /// See `free_trials`.
    pub false_detections: u32,
    /// Trials with at least one false detection.
    pub trials_with_false_detection: u32,
    /// False detections per hour of the trials run.
    pub false_detections_per_hour: f64,
    /// The lower one-sided 95 % bound on the probability of detecting a wall, from `detected` of `contact_trials`
    /// (exact, Clopper–Pearson: [`crate::bounds`]); absent from files of earlier versions.
    #[serde(default)]
    pub detected_lower95: Option<f64>,
    /// The upper one-sided 95 % bound on the false detections per hour of the trials run (exact, Poisson:
    /// [`crate::bounds`]); `None` with no trial run, and in files of earlier versions.
    #[serde(default)]
    pub false_detections_per_hour_upper95: Option<f64>,
    /// Trials that end in tracking.
    pub back_in_tracking: u32,
    /// Trials with integration steps the error control could not bring under its tolerance at its shortest step
    /// (`SegmentMetrics::unresolved_steps`): a wall too stiff for it, or the straight pose of the cone (without
    /// `offset.straight_rounding`).
    #[serde(default)]
    pub trials_with_unresolved_steps: u32,
    /// What the study drew from (a merge takes only shards of one spec).
    pub spec: StudySpec,
    /// SHA-256 of the records' JSON, written with them: [`merge_segment`] refuses a shard whose records changed
    /// since (as the planar `trials.json`'s).
    pub records_sha256: String,
    /// Every trial.
    pub records: Vec<SegmentRecord>,
}

/// The draws of trial `i` of `spec`.
pub fn draw(spec: &StudySpec, i: u32) -> SegmentDraw {
    let mut n = Noise::new(trial_seed(spec.seed, i));
    let circle = n.uniform(0.0, 1.0) < spec.free_share;
    let [k, d, alpha] = spec.plants.draw(&spec.model.identified, &mut n);
    let mut d = SegmentDraw {
        kind: if circle { SegmentTrialKind::Circle } else { SegmentTrialKind::Wall },
        k,
        d,
        alpha,
        regulator: [n.uniform(0.45, 0.95), n.uniform(0.40, 0.90), n.uniform(0.0, 0.03)],
        theta_noise: n.uniform(0.5e-4, 3e-4),
        direction: n.uniform(0.0, std::f64::consts::TAU),
        obstacle_at: n.uniform(0.3, 0.8),
        stiffness: (n.uniform(200f64.ln(), 2e4f64.ln())).exp(),
        removed_after: n.uniform(2.0, 8.0),
    };
    // Drawn last, so that every other draw of the trial is what it was before free reaches were drawn.
    if !circle && n.uniform(0.0, 1.0) < FREE_REACH_SHARE {
        d.kind = SegmentTrialKind::Reach;
    }
    d
}

/// The scenario of trial `i` of `spec`.
pub fn scenario(spec: &StudySpec, i: u32) -> LoadedSegmentScenario {
    let d = draw(spec, i);
    let mut plant = SegmentPlant::default();
    // The model file's robot (its geometry, offset and model class), its vertices rounded as the 2-DOF scenarios',
    // with k, d, α drawn within its bounds.
    let offset = softsmart_model::OffsetModel { vertex_rounding: VERTEX_ROUNDING, ..spec.model.offset };
    plant.model = softsmart_model::Model { offset, identified: plant.model.identified, ..spec.model };
    (plant.model.identified.k, plant.model.identified.d, plant.model.identified.alpha) = (d.k, d.d, d.alpha);
    plant.regulator =
        Regulator { tau_fill: d.regulator[0], tau_vent: d.regulator[1], delay: d.regulator[2], ..plant.regulator };
    let (c, s) = (d.direction.cos(), d.direction.sin());
    let (reference, initial, obstacles, duration) = if d.kind == SegmentTrialKind::Circle {
        let circle =
            SegmentReferenceSpec::Circle { theta: BEND, psi0: d.direction, period: 30.0, approach: 5.0, ramp: 3.0 };
        (circle, None, vec![], 45.0)
    } else {
        let (start, reach) = (1.0, 15.0);
        let at = START_BEND + d.obstacle_at * (BEND - START_BEND);
        let remove_at = start + reach + d.removed_after;
        let wall = SegmentObstacleSpec {
            shape: SegmentShape::Plane,
            at: [at * c, at * s],
            normal: None,
            radius: None,
            stiffness: d.stiffness,
            exponent: 1.0,
            damping: 5.0,
            appear_at: 0.0,
            remove_at: Some(remove_at),
        };
        let to = SegmentReferenceSpec::Reach { to: [BEND * c, BEND * s], start, duration: reach };
        let obstacles = if d.kind == SegmentTrialKind::Wall { vec![wall] } else { vec![] };
        (to, Some([START_BEND * c, START_BEND * s]), obstacles, remove_at + 15.0)
    };
    let scenario = SegmentScenario {
        dof: 2,
        experiment: match d.kind {
            SegmentTrialKind::Circle => "circle".into(),
            SegmentTrialKind::Reach => "reach".into(),
            SegmentTrialKind::Wall => "wall".into(),
        },
        controller: Drive::Smart,
        trials: 1,
        seed: trial_seed(spec.seed, i),
        duration,
        initial,
        reference: Some(reference),
        excitation: None,
        null: NullCriterion::default(),
        pressure_loop: Some(PressureLoop { tau_fill: 0.9, tau_vent: 0.4, closing_time: 0.05 }),
        settings: spec.settings,
        plant,
        capture: CaptureParams { theta_noise: d.theta_noise, ..CaptureParams::default() },
        obstacles,
    };
    LoadedSegmentScenario { scenario, file: format!("2-DOF study trial {i}") }
}

/// Runs the shard's trials on all cores; `progress` is called after each.
pub fn run_segment_study(
    spec: &StudySpec,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<SegmentStudy, StudyError> {
    spec.validate()?;
    let ids: Vec<u32> = (0..spec.trials).filter(|&i| shard.has(i)).collect();
    let records = ids
        .par_iter()
        .map(|&i| {
            let l = scenario(spec, i);
            let t = run_segment_trial(&l, 0).map_err(|error| StudyError::Trial { trial: i, seed: spec.seed, error })?;
            progress();
            Ok(SegmentRecord { trial: i, draw: draw(spec, i), metrics: t.metrics, duration_s: l.scenario.duration })
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    Ok(aggregate(spec, &format!("{}/{}", shard.index, shard.count), records))
}

/// The figures of `records`.
pub fn aggregate(spec: &StudySpec, shard: &str, records: Vec<SegmentRecord>) -> SegmentStudy {
    let walls: Vec<&SegmentRecord> = records.iter().filter(|r| !r.draw.free()).collect();
    let detected: Vec<&SegmentMetrics> =
        walls.iter().map(|r| &r.metrics).filter(|m| m.detection_latency_s.is_some()).collect();
    let false_detections: u32 = records.iter().map(|r| r.metrics.false_detections).sum();
    let hours = records.iter().map(|r| r.duration_s).sum::<f64>() / 3600.0;
    SegmentStudy {
        dof: 2,
        trials: spec.trials,
        seed: spec.seed,
        shard: shard.into(),
        contact_trials: walls.len() as u32,
        detected: detected.len() as u32,
        latency_s: spread(detected.iter().filter_map(|m| m.detection_latency_s).collect()),
        direction_error_deg: spread(
            detected.iter().filter_map(|m| m.contact_direction_error_rad).map(f64::to_degrees).collect(),
        ),
        peak_force_n: spread(walls.iter().map(|r| r.metrics.peak_force_n).collect()),
        free_trials: (records.len() - walls.len()) as u32,
        free_reach_trials: records.iter().filter(|r| r.draw.kind == SegmentTrialKind::Reach).count() as u32,
        false_detections,
        trials_with_false_detection: records.iter().filter(|r| r.metrics.false_detections > 0).count() as u32,
        false_detections_per_hour: if hours > 0.0 { f64::from(false_detections) / hours } else { 0.0 },
        detected_lower95: Some(crate::bounds::proportion_lower(
            detected.len() as u32,
            walls.len() as u32,
            crate::bounds::CONFIDENCE,
        )),
        false_detections_per_hour_upper95: (hours > 0.0)
            .then(|| crate::bounds::rate_upper(false_detections, hours, crate::bounds::CONFIDENCE)),
        back_in_tracking: records.iter().filter(|r| r.metrics.final_mode == Mode::Tracking).count() as u32,
        trials_with_unresolved_steps: records.iter().filter(|r| r.metrics.unresolved_steps > 0).count() as u32,
        spec: spec.clone(),
        records_sha256: crate::json_sha256(&records),
        records,
    }
}

impl SegmentStudy {
    /// One line: its figures.
    pub fn summary_line(&self) -> String {
        let o = |v: Option<f64>| crate::two_decimals(v, 1.0, "");
        let line = format!(
            "2-DOF study, {} trials (shard {}): {}/{} walls detected (at least {} at 95 %), latency p50 {} p90 {} max {} s, direction error p50 {} p90 {} max {} deg, peak force p50 {} max {} N; {} false detections, in {} of the {} trials ({:.2}/h, under {}/h at 95 %, {} free trials, {} of them reaches); {} of {} back in tracking",
            self.records.len(),
            self.shard,
            self.detected,
            self.contact_trials,
            crate::two_decimals(self.detected_lower95, 100.0, " %"),
            o(self.latency_s.p50),
            o(self.latency_s.p90),
            o(self.latency_s.max),
            o(self.direction_error_deg.p50),
            o(self.direction_error_deg.p90),
            o(self.direction_error_deg.max),
            o(self.peak_force_n.p50),
            o(self.peak_force_n.max),
            self.false_detections,
            self.trials_with_false_detection,
            self.records.len(),
            self.false_detections_per_hour,
            o(self.false_detections_per_hour_upper95),
            self.free_trials,
            self.free_reach_trials,
            self.back_in_tracking,
            self.records.len(),
        );
        // Said only when there are any: a count of steps the error control could not vouch for.
        match self.trials_with_unresolved_steps {
            0 => line,
            n => format!("{line}; {n} trials with integration steps unresolved at the shortest step"),
        }
    }

    /// Its histograms over the wall trials: the latency and the contact-direction error of the detected walls,
    /// and the peak force of every wall.
    pub fn histograms(&self) -> Vec<Histogram> {
        let walls = || self.records.iter().filter(|r| !r.draw.free()).map(|r| &r.metrics);
        let h = |file, title, axis, values| Histogram { file, title, axis, values };
        vec![
            h(
                "latency.png",
                "2-DOF detection latency",
                "latency (s)",
                walls().filter_map(|m| m.detection_latency_s).collect(),
            ),
            h(
                "direction-error.png",
                "2-DOF contact-direction error at detection",
                "error (deg)",
                walls().filter_map(|m| m.contact_direction_error_rad).map(f64::to_degrees).collect(),
            ),
            h("peak-force.png", "2-DOF peak contact force", "force (N)", walls().map(|m| m.peak_force_n).collect()),
        ]
    }
}

/// Whether `DIR/study.json` is a 2-DOF study's (`"dof": 2`).
pub fn is_segment_study(dir: &Path) -> bool {
    let text = std::fs::read_to_string(dir.join("study.json")).unwrap_or_default();
    serde_json::from_str::<serde_json::Value>(&text).is_ok_and(|v| v["dof"] == 2)
}

/// Merges the 2-DOF shards in `dirs` (each `DIR/study.json`) into the study of the unsharded run: one spec, every
/// trial exactly once.
pub fn merge_segment(dirs: &[PathBuf]) -> Result<SegmentStudy, StudyError> {
    let mut first: Option<(String, String, StudySpec)> = None;
    let mut records: Vec<SegmentRecord> = Vec::new();
    for d in dirs {
        let file = d.join("study.json").display().to_string();
        let bad = |message: String| StudyError::Merge { file: file.clone(), message };
        let text = std::fs::read_to_string(d.join("study.json")).map_err(|e| bad(format!("cannot read: {e}")))?;
        let s: SegmentStudy = serde_json::from_str(&text).map_err(|e| bad(format!("not a 2-DOF study: {e}")))?;
        crate::check_records(&file, &s.records, &s.records_sha256)?;
        let key = crate::spec_hash(&s.spec);
        match &first {
            None => first = Some((file.clone(), key, s.spec.clone())),
            Some((f0, k0, s0)) if *k0 != key => {
                let (a, b) = (s.spec.seed, s0.seed);
                return Err(bad(format!(
                    "another study than {f0} (seed {a} vs {b}, or other settings, model or trials)"
                )));
            }
            Some(_) => {}
        }
        records.extend(s.records);
    }
    let (file0, _, spec) = first.ok_or(StudyError::Merge { file: "-".into(), message: "no shards given".into() })?;
    let mut seen = vec![false; spec.trials as usize];
    for r in &records {
        let i = r.trial as usize;
        if i >= seen.len() || std::mem::replace(&mut seen[i], true) {
            return Err(StudyError::Merge { file: file0, message: format!("trial {i} twice or out of range") });
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        return Err(StudyError::Merge { file: file0, message: format!("trial {missing} is in no shard given") });
    }
    records.sort_by_key(|r| r.trial);
    Ok(aggregate(&spec, "1/1", records))
}
