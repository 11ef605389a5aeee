#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use softsmart_control::detector::{Detector, DetectorInput, DetectorState, Discount, Discounts};
use softsmart_control::{ReferenceSpec, Settings};
use softsmart_model::{Identified, Model};
use softsmart_nodes::{Executor, Nanos, Observer, SimClock, nanos, secs};
use softsmart_noise::Noise;
use softsmart_sim::obstacle::{ObstacleSpec, Shape};
use softsmart_sim::runner::{Driver, Links};
use softsmart_sim::{Drive, LoadedScenario, PlantParams, RunOptions, Scenario, SimGraph};

pub mod bounds;
pub mod chosen;
pub mod missed;
pub mod segment;
pub mod tail;
pub mod tune;

/// The study crate's one error type.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A shard spec outside 1..=N.
    #[error("--shard {given}: expected I/N with 1 <= I <= N (e.g. 2/4)")]
    Shard {
        /// What was given.
        given: String,
    },
    /// A setting out of range.
    #[error("{field} = {value}: expected {expected}")]
    Setting {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is valid.
        expected: &'static str,
    },
    /// Shards that do not belong together.
    #[error("{file}: {message}")]
    Merge {
        /// The shard's folder or file.
        file: String,
        /// What does not match.
        message: String,
    },
    /// The simulator.
    #[error(transparent)]
    Sim(#[from] softsmart_sim::SimError),
    /// One trial's simulation failed: which one, so that it can be run alone (`--shard`, or its draws).
    #[error("trial {trial} of the study of seed {seed}: {error}")]
    Trial {
        /// Its index.
        trial: u32,
        /// The study's seed.
        seed: u64,
        /// What failed (not `source`: the message holds it, and an error chain would print it twice).
        error: softsmart_sim::SimError,
    },
    /// The spec made from these files is not valid.
    #[error("{files}: {error}")]
    Files {
        /// The model and plant files given.
        files: String,
        /// What is not valid.
        error: Box<StudyError>,
    },
    /// An output could not be written.
    #[error("{file}: cannot write: {message}")]
    Io {
        /// The file or folder.
        file: String,
        /// The operating system's message.
        message: String,
    },
}

/// A shard: trials i with i mod N = I − 1 (1-based I).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I (1-based).
    pub index: u32,
    /// N.
    pub count: u32,
}

impl Shard {
    /// All trials.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// From "I/N".
    pub fn parse(s: &str) -> Result<Self, StudyError> {
        let bad = || StudyError::Shard { given: s.into() };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (i, n): (u32, u32) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if n == 0 || i == 0 || i > n {
            return Err(bad());
        }
        Ok(Self { index: i, count: n })
    }

    /// Whether trial `i` is in this shard.
    pub fn has(&self, i: u32) -> bool {
        i % self.count == self.index - 1
    }
}

/// What the study varies and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    /// Trials in the whole study.
    pub trials: u32,
    /// Base seed; trial i's draws come from a stream of (seed, i) only.
    pub seed: u64,
    /// The controller (SMART's settings; its law and observer run the trials).
    pub settings: Settings,
    /// k, d, α are drawn from this model ([`Self::plants`] says how).
    pub model: Model,
    /// How k, d, α are drawn: within the model's bounds, or like its trials.
    #[serde(default, skip_serializing_if = "Plants::is_bounds")]
    pub plants: Plants,
    /// Share of free-motion trials.
    pub free_share: f64,
    /// The lab's plant (the file `validate-sim --fit-plant` writes): its damping at speed, ψ, pressure limits and
    /// everything else the study does not draw are the trials' (k, d, α and the robot are the model's), and the
    /// regulator is drawn in a band of [`REGULATOR_HALF_WIDTHS`] about its own. `None`: the default plant, the
    /// regulator drawn over the ranges `fit-regulator` finds on the `0531` logs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantParams>,
}

/// Where a study's plants' k, d and α come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Plants {
    /// Each uniformly within nominal ± bound of the model file, independently of the others.
    #[default]
    Bounds,
    /// Like the model file's trials: (ln k, ln d, ln α) normal with the mean and covariance of the per-trial fits
    /// (`identified.trial_spread`, which `identify` writes). k, d and α then vary together as the trials' do.
    Trials,
}

impl Plants {
    fn is_bounds(&self) -> bool {
        *self == Plants::Bounds
    }

    /// One plant's k, d, α from `n`, of a model that [`StudySpec::validate`] accepts: uniform within nominal ±
    /// bound, or x = μ + L·z with z standard normal and L·Lᵀ the trials' covariance of (ln k, ln d, ln α).
    pub(crate) fn draw(self, id: &Identified, n: &mut Noise) -> [f64; 3] {
        match (self, &id.trial_spread) {
            (Plants::Trials, Some(t)) => {
                let l = t.cholesky().unwrap_or([[0.0; 3]; 3]);
                let z = [n.normal(), n.normal(), n.normal()];
                core::array::from_fn(|i| (t.log_mean[i] + (0..=i).map(|j| l[i][j] * z[j]).sum::<f64>()).exp())
            }
            _ => [(id.k, id.k_bound), (id.d, id.d_bound), (id.alpha, id.alpha_bound)]
                .map(|(v, b)| n.uniform(v - b, v + b)),
        }
    }

    /// From its name (`bounds` or `trials`).
    pub fn parse(s: &str) -> Result<Self, StudyError> {
        match s {
            "bounds" => Ok(Plants::Bounds),
            "trials" => Ok(Plants::Trials),
            _ => Err(StudyError::Setting { field: "plants", value: s.into(), expected: "bounds or trials" }),
        }
    }
}

/// The half-widths of the regulator's band about a given plant's (fill s, vent s, delay s): those of the `0531`
/// logs' ranges, 0.45–0.95 s, 0.40–0.90 s and 0–30 ms; the band is cut at 0.05 s and 0 s below.
pub const REGULATOR_HALF_WIDTHS: [f64; 3] = [0.25, 0.25, 0.015];

/// One detector configuration swept over thresholds.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Its name.
    pub name: &'static str,
    /// The detector (its threshold is swept).
    pub detector: Detector,
    /// Thresholds on the statistic, ascending.
    pub thresholds: Vec<f64>,
    /// Their unit.
    pub unit: &'static str,
}

const TAU_THRESHOLDS: &[f64] = &[0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.10, 0.12, 0.15, 0.20, 0.25, 0.30];
const CUSUM_THRESHOLDS: &[f64] = &[0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3, 0.5];
const STALL_HOLDS: &[f64] = &[0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0];
const CHANGE_THRESHOLDS: &[f64] = &[0.01, 0.015, 0.0175, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15];
/// The trials' discount subtracts less, so its zero-false floor can lie below the bounds' sweep: three lower points.
const CHANGE_TRIAL_THRESHOLDS: &[f64] =
    &[0.0025, 0.005, 0.0075, 0.01, 0.015, 0.0175, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15];

/// The `change-2deg-knee` sweep's `knee_ratio`: its knee detects at three times the swept threshold.
pub const KNEE_RATIO: f64 = 3.0;

/// The detectors compared (each a setting of SMART, `softsmart_control::detector`).
pub fn sweeps() -> Vec<Sweep> {
    vec![
        Sweep { name: "threshold", detector: Detector::Threshold, thresholds: TAU_THRESHOLDS.to_vec(), unit: "N*m" },
        Sweep {
            name: "cusum",
            detector: Detector::Cusum { drift: 0.03, threshold: 1.0 },
            thresholds: CUSUM_THRESHOLDS.to_vec(),
            unit: "N*m*s",
        },
        Sweep {
            name: "stall",
            detector: Detector::Stall { stall_rate: 0.005, reference_rate: 0.005, hold: 1.0 },
            thresholds: STALL_HOLDS.to_vec(),
            unit: "s",
        },
        Sweep {
            name: "change-1deg",
            detector: Detector::change(1f64.to_radians(), 1.0),
            thresholds: CHANGE_THRESHOLDS.to_vec(),
            unit: "N*m",
        },
        Sweep {
            name: "change-2deg",
            detector: Detector::change(2f64.to_radians(), 1.0),
            thresholds: CHANGE_THRESHOLDS.to_vec(),
            unit: "N*m",
        },
        Sweep {
            name: "change-2deg-knee",
            detector: Detector::change_with_knee(2f64.to_radians(), 1.0, KNEE_RATIO),
            thresholds: CHANGE_THRESHOLDS.to_vec(),
            unit: "N*m",
        },
    ]
}

/// The detectors compared on plants drawn as `plants` says: [`sweeps`], and on plants drawn like the trials also
/// `change` discounting the trials' spread instead of the bounds (`discount = "trials"`), the discount that
/// matches those draws.
pub fn sweeps_for(plants: Plants) -> Vec<Sweep> {
    let mut all = sweeps();
    if plants == Plants::Trials {
        for (name, degrees) in [("change-1deg-trials", 1f64), ("change-2deg-trials", 2.0)] {
            all.push(Sweep {
                name,
                detector: Detector::Change {
                    memory_angle: degrees.to_radians(),
                    threshold: 1.0,
                    discount: Discount::Trials,
                    knee_ratio: None,
                },
                thresholds: CHANGE_TRIAL_THRESHOLDS.to_vec(),
                unit: "N*m",
            });
        }
    }
    all
}

/// The draws of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Draw {
    /// Free motion (no obstacle).
    pub free: bool,
    /// The plant's k, d, α.
    pub k: f64,
    /// d.
    pub d: f64,
    /// α.
    pub alpha: f64,
    /// Regulator fill and vent time constants (s) and delay (s).
    pub regulator: [f64; 3],
    /// Capture θ noise (rad).
    pub theta_noise: f64,
    /// Reference ramp duration (s) for a −15° excursion.
    pub ramp: f64,
    /// Where along the excursion the obstacle stands (0–1).
    pub obstacle_at: f64,
    /// Its stiffness (N/m).
    pub stiffness: f64,
    /// When it is removed, after the excursion is reached (s).
    pub removed_after: f64,
}

/// splitmix64: trial i's stream depends on (seed, i) only.
fn trial_seed(seed: u64, i: u32) -> u64 {
    let mut z = seed ^ (u64::from(i).wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl StudySpec {
    /// Checks the spec: trials, share, and a model with bounds to draw within.
    pub fn validate(&self) -> Result<(), StudyError> {
        if self.trials == 0 || self.trials > 10_000_000 {
            return Err(StudyError::Setting {
                field: "trials",
                value: self.trials.to_string(),
                expected: "1 to 10^7 trials",
            });
        }
        if !(0.0..1.0).contains(&self.free_share) {
            return Err(StudyError::Setting {
                field: "free_share",
                value: self.free_share.to_string(),
                expected: "a share in [0, 1)",
            });
        }
        let id = &self.model.identified;
        if self.plants == Plants::Trials {
            match &id.trial_spread {
                None => {
                    return Err(StudyError::Setting {
                        field: "model.identified.trial_spread",
                        value: "absent".into(),
                        expected: "the per-trial spread `softsmart identify` writes into its model file (a hand-written \
                                   file has none, nor one whose trials gave a k, d or alpha not > 0), or --plants bounds",
                    });
                }
                Some(t) => t.validate().map_err(|e| StudyError::Setting {
                    field: "model.identified.trial_spread",
                    value: e.to_string(),
                    expected: "a mean and covariance of ln k, ln d, ln alpha",
                })?,
            }
        }
        for (field, b, v) in [
            ("model.k_bound", id.k_bound, id.k),
            ("model.d_bound", id.d_bound, id.d),
            ("model.alpha_bound", id.alpha_bound, id.alpha),
        ] {
            // Drawn like the trials, the plants need no band; the controller still takes the bounds as they are.
            if self.plants == Plants::Bounds && !(b.is_finite() && b > 0.0 && b < v) {
                return Err(StudyError::Setting {
                    field,
                    value: format!("{b} (nominal {v})"),
                    expected: "a bound > 0 and below the nominal value: the study draws within nominal ± bound (a \
                               bound of 0, as copies of one trial give, leaves no band, nor do fits that spread wider \
                               than their mean, as the hysteresis class's half-trial \
                               fits can under `identify --bounds authors`: its default bounds, or `--class constant`, \
                               give one)",
                });
            }
        }
        if let Some(p) = &self.plant {
            p.validate().map_err(|e| StudyError::Setting {
                field: "plant",
                value: e.to_string(),
                expected: "valid plant parameters",
            })?;
        }
        self.settings.validate().map_err(|e| StudyError::Setting {
            field: "settings",
            value: e.to_string(),
            expected: "valid settings",
        })
    }

    /// The draws of trial `i`, of a spec that [`Self::validate`] accepts (as [`run`] checks first).
    pub fn draw(&self, i: u32) -> Draw {
        let mut n = Noise::new(trial_seed(self.seed, i));
        let id = &self.model.identified;
        let free = n.uniform(0.0, 1.0) < self.free_share;
        let [k, d, alpha] = self.plants.draw(id, &mut n);
        Draw {
            free,
            k,
            d,
            alpha,
            regulator: match &self.plant {
                // The ranges `softsmart fit-regulator` finds on the `0531` logs (README, Simulator).
                None => [n.uniform(0.45, 0.95), n.uniform(0.40, 0.90), n.uniform(0.0, 0.03)],
                Some(p) => {
                    let (r, w) = (p.regulator, REGULATOR_HALF_WIDTHS);
                    let band = |n: &mut Noise, v: f64, w: f64, low: f64| n.uniform((v - w).max(low), (v + w).max(low));
                    [
                        band(&mut n, r.tau_fill, w[0], 0.05),
                        band(&mut n, r.tau_vent, w[1], 0.05),
                        band(&mut n, r.delay, w[2], 0.0),
                    ]
                }
            },
            theta_noise: n.uniform(0.5e-4, 3e-4),
            ramp: [10.0, 15.0, 20.0][(n.uniform(0.0, 3.0) as usize).min(2)],
            obstacle_at: n.uniform(0.3, 0.8),
            stiffness: (n.uniform(200f64.ln(), 2e4f64.ln())).exp(),
            removed_after: n.uniform(2.0, 8.0),
        }
    }

    /// The scenario of trial `i`.
    pub fn scenario(&self, i: u32) -> LoadedScenario {
        let d = self.draw(i);
        let mut plant = self.plant.unwrap_or_default();
        // The model file's robot (its geometry, offset and model class), with k, d, α drawn within its bounds.
        let identified = Identified { k: d.k, d: d.d, alpha: d.alpha, ..plant.model.identified };
        plant.model = Model { identified, ..self.model };
        plant.regulator.tau_fill = d.regulator[0];
        plant.regulator.tau_vent = d.regulator[1];
        plant.regulator.delay = d.regulator[2];
        let amplitude = -15f64.to_radians();
        let (delay, hold, final_hold) = (2.0, 10.0, 5.0);
        let rest = plant.rest_angle();
        let obstacles = if d.free {
            vec![]
        } else {
            vec![ObstacleSpec {
                shape: Shape::Plane,
                contact_angle: rest + d.obstacle_at * amplitude,
                radius: None,
                final_contact_angle: None,
                stiffness: d.stiffness,
                exponent: 1.0,
                damping: 5.0,
                appear_at: 0.0,
                remove_at: Some(delay + d.ramp + d.removed_after),
                crush_force: None,
            }]
        };
        let capture = softsmart_sim::capture::CaptureParams { theta_noise: d.theta_noise, ..Default::default() };
        let scenario = Scenario {
            experiment: format!("study-{i}"),
            controller: Drive::SmcNdob,
            trials: 1,
            seed: trial_seed(self.seed, i),
            duration: delay + d.ramp + hold + d.ramp + final_hold,
            reference: Some(ReferenceSpec::Trapezoid {
                theta0: 0.0,
                amplitude,
                delay,
                ramp: d.ramp,
                hold,
                ramp_back: d.ramp,
                final_hold,
            }),
            reference_relative_to_rest: true,
            initial_theta: None,
            pressure_command: None,
            excitation: None,
            settings: self.settings,
            plant,
            capture,
            obstacles,
        };
        LoadedScenario { scenario, file: format!("study trial {i}").into(), command_points: None }
    }
}

/// What one trial gave each operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index.
    pub index: u32,
    /// Free motion.
    pub free: bool,
    /// Seconds of the trial watched for false detections (all of a free trial; before the contact otherwise).
    pub watched_s: f64,
    /// Per detector, per threshold: the first firing (s from the contact, negative before it), if any.
    pub fired: Vec<Vec<Option<f64>>>,
    /// Per detector, per threshold: the peak contact force until the firing, or over the whole contact (N).
    pub peak_force_n: Vec<Vec<f64>>,
    /// SMART itself on the same trial, switching with its configured detector.
    pub smart: SmartRecord,
    /// Per level of [`TORQUE_LEVELS`]: when the plant's own contact torque |τ_c| first reached it (s from the
    /// contact), if it did. No detector that reads τ̂ can detect a contact before its torque reaches the
    /// detector's free-motion floor: this is that limit, trial by trial.
    pub torque_reached_s: Vec<Option<f64>>,
    /// Per detector: the largest value of its statistic while armed and watched for false detections (before the
    /// contact; all of a free trial), if it was armed then. It fires falsely at every threshold at or below it, and
    /// at none above (absent from files of earlier versions: empty).
    #[serde(default)]
    pub free_peak: Vec<Option<f64>>,
}

/// What SMART, switching with its own detector, did in one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SmartRecord {
    /// Its first tracking → compliance switch (s from the contact, negative before it), if any.
    pub fired: Option<f64>,
    /// In tracking at the end of the trial (the obstacle gone, θ_d back at rest for its final hold).
    pub back_in_tracking: bool,
    /// The largest contact force of the whole trial (N).
    pub peak_force_n: f64,
}

impl SmartRecord {
    /// Contact → its first switch (s), if it switched at or after the contact: a detection's latency.
    pub fn latency(&self) -> Option<f64> {
        self.fired.filter(|&t| t >= 0.0)
    }
}

/// The controller's output and telemetry after its own tick (node 1 of the graph), once control has started.
fn controller_tick(
    g: &SimGraph,
    node: usize,
) -> Option<(&softsmart_control::TaskOutput, softsmart_control::Telemetry)> {
    let Driver::Closed(c) = &g.driver else { return None };
    let (_, out) = c.last().filter(|_| node == 1 && c.started())?;
    Some((out, out.telemetry?))
}

/// SMART's tracking → compliance switches and mode, per controller tick.
struct SmartRecorder {
    contact_start: Option<f64>,
    first: Option<f64>,
    last_mode: Option<softsmart_control::Mode>,
    peak: f64,
}

impl Observer<SimGraph> for SmartRecorder {
    fn after_tick(&mut self, g: &SimGraph, node: usize, now: Nanos) {
        let Some((_, tm)) = controller_tick(g, node) else { return };
        let t = secs(now);
        let force = g.rig.truth().contact_force;
        if force > 0.0 {
            self.contact_start.get_or_insert(t);
        }
        self.peak = self.peak.max(force);
        if tm.mode == softsmart_control::Mode::Compliance && self.first.is_none() {
            self.first = Some(t);
        }
        self.last_mode = Some(tm.mode);
    }
}

/// The contact-torque levels whose reaching time the study records (N·m): the `change` detector's thresholds.
pub const TORQUE_LEVELS: &[f64] = CHANGE_THRESHOLDS;

struct Recorder {
    sweeps: Vec<Sweep>,
    states: Vec<DetectorState>,
    e_th: f64,
    contact_start: Option<f64>,
    /// Per detector, per threshold: first firing time (s, absolute).
    first: Vec<Vec<Option<f64>>>,
    /// Per tick: (t, force) during contact, for the peaks.
    forces: Vec<(f64, f64)>,
    /// When |τ_c| first reached each of [`TORQUE_LEVELS`] (s, absolute).
    torque_reached: Vec<Option<f64>>,
    /// Per detector, the largest statistic while armed before any contact.
    free_peak: Vec<Option<f64>>,
    end: f64,
    /// The control period the detectors integrate over (s), the controller's own `settings.period`.
    dt: f64,
    /// The last tick's input (MPa), as SMART passes its detector.
    u_prev: f64,
    /// The controller's settings (the damping and observer gain the detectors read).
    settings: Settings,
    /// What each sweep's detector discounts as the model's error.
    discounts: Vec<Discounts>,
    /// The last tick's input torque (N·m), as SMART passes its detector.
    input_torque_prev: f64,
    /// The last tick's chamber-1 command was clamped up to p_min, as SMART passes its detector.
    floor_prev: bool,
}

impl Observer<SimGraph> for Recorder {
    fn after_tick(&mut self, g: &SimGraph, node: usize, now: Nanos) {
        let Some((out, tm)) = controller_tick(g, node) else { return };
        let t = secs(now);
        self.end = t;
        let truth = g.rig.truth();
        let force = truth.contact_force;
        if force > 0.0 {
            self.contact_start.get_or_insert(t);
            self.forces.push((t, force));
            for (r, level) in self.torque_reached.iter_mut().zip(TORQUE_LEVELS) {
                if r.is_none() && truth.contact_torque.abs() >= *level {
                    *r = Some(t);
                }
            }
        }
        let theta = out.pose.map_or(f64::NAN, |p| p.theta);
        let inp = DetectorInput {
            theta,
            tau_hat: tm.tau_hat,
            error: tm.error,
            theta_dot: tm.theta_dot,
            theta_d_dot: out.reference.theta_dot,
            // As SMART passes its detector: the previous tick's input.
            u: self.u_prev,
            dt: self.dt,
            input_torque: self.input_torque_prev,
            input_at_floor: self.floor_prev,
            ..DetectorInput::default()
        };
        self.floor_prev = out.controller_command.is_some_and(|c| c.clamp == softsmart_model::allocation::Clamp::Low);
        self.u_prev = tm.u;
        self.input_torque_prev = tm.input_torque;
        for (k, sw) in self.sweeps.iter().enumerate() {
            let inp = inp.with_settings(&self.settings, self.discounts[k]);
            let (stat, armed) = self.states[k].observe(&sw.detector, &inp, self.e_th);
            if armed && self.contact_start.is_none() {
                let p = self.free_peak[k].get_or_insert(stat);
                *p = p.max(stat);
            }
            if armed {
                for (j, th) in sw.thresholds.iter().enumerate() {
                    if stat >= *th && self.first[k][j].is_none() {
                        self.first[k][j] = Some(t);
                    }
                }
            }
        }
    }
}

/// Runs trial `i` of the study.
pub fn run_trial(spec: &StudySpec, i: u32) -> Result<TrialRecord, StudyError> {
    run_trial_with(spec, i, sweeps_for(spec.plants))
}

/// Runs trial `i` of the study for the detectors and thresholds of `sweeps`.
pub fn run_trial_with(spec: &StudySpec, i: u32, sweeps: Vec<Sweep>) -> Result<TrialRecord, StudyError> {
    let ls = spec.scenario(i);
    let failed = |error| StudyError::Trial { trial: i, seed: spec.seed, error };
    let mut g = SimGraph::build_with(&ls, 0, &RunOptions::default(), None, Links::memory()).map_err(failed)?;
    let discounts = sweeps
        .iter()
        .map(|sw| Discounts::of(&spec.settings.model.identified, sw.detector.discount()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| StudyError::Setting {
            field: "model.identified.trial_spread",
            value: e.to_string(),
            expected: "the trials' spread for a `change` detector with discount = \"trials\"",
        })?;
    let mut rec = Recorder {
        discounts,
        states: vec![DetectorState::default(); sweeps.len()],
        sweeps: sweeps.clone(),
        e_th: spec.settings.switching.tracking_to_compliance_error,
        contact_start: None,
        first: sweeps.iter().map(|s| vec![None; s.thresholds.len()]).collect(),
        forces: Vec::with_capacity(8192),
        torque_reached: vec![None; TORQUE_LEVELS.len()],
        free_peak: vec![None; sweeps.len()],
        end: 0.0,
        dt: spec.settings.period,
        u_prev: 0.0,
        settings: spec.settings,
        input_torque_prev: 0.0,
        floor_prev: false,
    };
    let mut ex = Executor::new(SimClock::new(0));
    ex.run(&mut g, nanos(ls.scenario.duration), &mut rec, &|| false);
    if let Some(e) = g.rig.take_error() {
        return Err(failed(e));
    }
    let free = ls.scenario.obstacles.is_empty();
    let c0 = rec.contact_start;
    let peak_until = |until: f64| rec.forces.iter().filter(|f| f.0 <= until).map(|f| f.1).fold(0.0, f64::max);
    let fired = rec.first.iter().map(|v| v.iter().map(|f| f.map(|t| t - c0.unwrap_or(0.0))).collect()).collect();
    let peak_force_n = rec
        .first
        .iter()
        .map(|v| {
            v.iter().map(|f| peak_until(f.filter(|&t| c0.is_some_and(|c| t >= c)).unwrap_or(f64::INFINITY))).collect()
        })
        .collect();
    let watched_s = if free { rec.end } else { c0.unwrap_or(rec.end) };
    // SMART itself, switching with its own detector, on the same trial.
    let mut smart_ls = ls.clone();
    smart_ls.scenario.controller = Drive::Smart;
    let mut g = SimGraph::build_with(&smart_ls, 0, &RunOptions::default(), None, Links::memory())?;
    let mut sr = SmartRecorder { contact_start: None, first: None, last_mode: None, peak: 0.0 };
    Executor::new(SimClock::new(0)).run(&mut g, nanos(smart_ls.scenario.duration), &mut sr, &|| false);
    if let Some(e) = g.rig.take_error() {
        return Err(e.into());
    }
    // Latency from the contact of this run (SMART's own trajectory), or from the sweep run's in a free trial.
    let s0 = sr.contact_start.or(c0).unwrap_or(0.0);
    let smart = SmartRecord {
        fired: sr.first.map(|t| t - s0),
        back_in_tracking: sr.last_mode == Some(softsmart_control::Mode::Tracking),
        peak_force_n: sr.peak,
    };
    let torque_reached_s = rec.torque_reached.iter().map(|r| r.map(|t| t - c0.unwrap_or(0.0))).collect();
    Ok(TrialRecord {
        index: i,
        free: free || c0.is_none(),
        watched_s,
        fired,
        peak_force_n,
        smart,
        torque_reached_s,
        free_peak: rec.free_peak,
    })
}

/// Runs the shard's trials in parallel (`tick` after each), in index order.
pub fn run(spec: &StudySpec, shard: Shard, tick: &(dyn Fn() + Sync)) -> Result<Vec<TrialRecord>, StudyError> {
    spec.validate()?;
    let idx: Vec<u32> = (0..spec.trials).filter(|&i| shard.has(i)).collect();
    idx.par_iter()
        .map(|&i| {
            let r = run_trial(spec, i);
            tick();
            r
        })
        .collect()
}

/// Quantiles of a sample (nearest rank), `None` when empty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median.
    pub p50: Option<f64>,
    /// 90th percentile.
    pub p90: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

/// The distribution-free 95 % intervals on a sample's median and 90th percentile ([`bounds::quantile_interval`]):
/// each (lower, upper), an end `None` where the sample is too small to give it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuantileIntervals {
    /// On the median.
    pub p50: (Option<f64>, Option<f64>),
    /// On the 90th percentile.
    pub p90: (Option<f64>, Option<f64>),
}

impl QuantileIntervals {
    /// Of the sample `sorted` (ascending).
    fn of_sorted(sorted: &[f64]) -> Self {
        let at = |q| bounds::quantile_interval(sorted, q, bounds::CONFIDENCE);
        Self { p50: at(0.5), p90: at(0.9) }
    }
}

/// [`spread`] and the [`QuantileIntervals`] of one sample, sorted once.
pub(crate) fn spread_and_intervals(mut v: Vec<f64>) -> (Spread, QuantileIntervals) {
    v.sort_by(f64::total_cmp);
    (spread_sorted(&v), QuantileIntervals::of_sorted(&v))
}

fn spread(mut v: Vec<f64>) -> Spread {
    v.sort_by(f64::total_cmp);
    spread_sorted(&v)
}

fn spread_sorted(v: &[f64]) -> Spread {
    let q = |p: f64| (!v.is_empty()).then(|| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]);
    Spread { p50: q(0.5), p90: q(0.9), max: v.last().copied() }
}

/// One operating point (a detector at one threshold) over the study's trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// The threshold on the detector's statistic (`threshold_unit`); N·m for `threshold`.
    pub threshold_nm: f64,
    /// Its unit.
    pub threshold_unit: String,
    /// Trials with a contact.
    pub contact_trials: u32,
    /// Of them, detected at or after the contact.
    pub detected: u32,
    /// Contact → detection (s), over the detected.
    pub latency_s: Spread,
    /// 95 % intervals on the latency's p50 and p90 (absent from files of earlier versions).
    #[serde(default)]
    pub latency_interval95_s: Option<QuantileIntervals>,
    /// Free-motion trials.
    pub free_trials: u32,
    /// Detections without contact (free trials, and contact trials before their contact).
    pub false_detections: u32,
    /// The same per hour watched.
    pub false_detections_per_hour: f64,
    /// Peak contact force until detection (the whole contact if undetected) (N).
    pub peak_force_n: Spread,
    /// The lower one-sided 95 % bound on the probability of detecting a contact, from `detected` of
    /// `contact_trials` (exact, Clopper–Pearson: [`bounds`]); absent from files of earlier versions.
    #[serde(default)]
    pub detected_lower95: Option<f64>,
    /// The upper one-sided 95 % bound on the false detections per hour watched, from `false_detections` in the
    /// hours watched (exact, Poisson: [`bounds`]); `None` with nothing watched, and in files of earlier versions.
    #[serde(default)]
    pub false_detections_per_hour_upper95: Option<f64>,
    /// The false detections the tail of the trials' free-motion peaks expects at this threshold over these trials
    /// ([`tail::expected_false`]; at least the count): above the largest peak, what the count cannot show. Absent
    /// from files of earlier versions.
    #[serde(default)]
    pub expected_false: Option<f64>,
    /// The same with the tail's scale at its upper 95 % bound ([`tail::expected_false_upper`]): what the peaks cannot
    /// exclude. Absent from files of earlier versions.
    #[serde(default)]
    pub expected_false_upper95: Option<f64>,
    /// `expected_false` per hour watched, as `false_detections_per_hour` is the count's; `None` with nothing watched,
    /// and in files of earlier versions.
    #[serde(default)]
    pub expected_false_per_hour: Option<f64>,
}

/// A detector's operating points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorPoints {
    /// The detector (`softsmart_control::detector::Detector`'s kind).
    pub name: String,
    /// Its settings apart from the threshold.
    pub detector: Detector,
    /// One per threshold.
    pub operating_points: Vec<OperatingPoint>,
    /// The largest free-motion peak of its statistic over the trials ([`TrialRecord::free_peak`]): the exact
    /// zero-false floor of these trials, which every threshold above it clears and none at or below it; `None` if
    /// never armed in free motion, and in files of earlier versions.
    #[serde(default)]
    pub free_peak_max: Option<f64>,
}

/// The chosen operating point and the rule that chose it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Default_ {
    /// The detector.
    pub detector: String,
    /// The rule.
    pub rule: String,
    /// The point.
    #[serde(flatten)]
    pub point: OperatingPoint,
}

/// `study.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// Trials in the study.
    pub trials: u32,
    /// Base seed.
    pub seed: u64,
    /// Which shard this file covers (`1/1`: all).
    pub shard: String,
    /// SHA-256 of the spec (settings, model, share, trials, seed, and the plant if one was given): shards of
    /// different studies do not merge.
    pub spec_sha256: String,
    /// Per detector, its operating points.
    pub detectors: Vec<DetectorPoints>,
    /// The chosen point.
    pub default: Default_,
    /// SMART with its configured detector (the settings'), switching, on the same trials.
    pub smart: SmartSummary,
    /// The physical limit: per contact-torque level, how long the plant's own contact torque took to reach it
    /// (no detector reading τ̂ can detect before the torque reaches its free-motion floor).
    pub contact_torque_reached: Vec<TorqueLevel>,
    /// Trials with an obstacle in the path that the arm never reached: counted with the free trials (no contact to
    /// detect), they show a controller that does not follow θ_d (absent from files of earlier versions: 0).
    #[serde(default)]
    pub unreached_obstacle_trials: u32,
    /// SMART switching per band of obstacle stiffness: how fast it detects, and how hard the arm presses, on soft
    /// obstacles and on stiff ones (absent from files of earlier versions: empty).
    #[serde(default)]
    pub smart_by_stiffness: Vec<StiffnessBand>,
}

/// SMART on the study's trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmartSummary {
    /// Its detector (`switching.detector`).
    pub detector: Detector,
    /// Contact trials.
    pub contact_trials: u32,
    /// Of them, switched to compliance at or after the contact.
    pub detected: u32,
    /// Contact → first switch (s), over the detected.
    pub latency_s: Spread,
    /// 95 % intervals on the latency's p50 and p90 (absent from files of earlier versions).
    #[serde(default)]
    pub latency_interval95_s: Option<QuantileIntervals>,
    /// Free-motion trials.
    pub free_trials: u32,
    /// Switches without contact (free trials, and contact trials before their contact).
    pub false_detections: u32,
    /// Contact trials in tracking at their end, after the release.
    pub back_in_tracking: u32,
    /// The largest contact force of each contact trial (N).
    pub peak_force_n: Spread,
    /// The lower one-sided 95 % bound on the probability of detecting a contact ([`bounds`]); absent from files of
    /// earlier versions.
    #[serde(default)]
    pub detected_lower95: Option<f64>,
    /// The upper one-sided 95 % bound on the share of trials that make a false detection, from `false_detections` of
    /// all the trials (each makes at most one: SMART's first switch; [`bounds`]); absent from files of earlier
    /// versions.
    #[serde(default)]
    pub false_detection_share_upper95: Option<f64>,
}

/// How long contacts took to load the obstacle to one torque level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TorqueLevel {
    /// |τ_c| level (N·m).
    pub level_nm: f64,
    /// Contact trials whose torque reached it.
    pub reached: u32,
    /// Contact → reaching it (s), over those.
    pub latency_s: Spread,
}

/// SMART switching on the contacts with an obstacle of one band of stiffness.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StiffnessBand {
    /// The band's stiffness, from and below (N/m).
    pub stiffness_n_per_m: [f64; 2],
    /// Contact trials with an obstacle in the band.
    pub contact_trials: u32,
    /// Of them, detected (switched to compliance at or after the contact).
    pub detected: u32,
    /// Contact → first switch (s), over the detected.
    pub latency_s: Spread,
    /// The largest contact force of each (N), over the trial.
    pub peak_force_n: Spread,
    /// Contact → the plant's own contact torque |τ_c| reaching SMART's threshold (s), over the contacts where it
    /// did: the physical limit of a detector reading τ̂, against which `latency_s` shows the detector's own delay.
    /// `None` when the threshold is none of [`TORQUE_LEVELS`] (a detector whose statistic is not a torque).
    pub torque_at_threshold_s: Option<Spread>,
}

/// The edges of the stiffness bands (N/m): half decades over the drawn range, 200 to 2·10⁴ N/m (log-uniform, so each
/// band holds about a quarter of the contacts).
pub const STIFFNESS_BANDS: [f64; 5] = [200.0, 632.455_532_033_675_9, 2_000.0, 6_324.555_320_336_759, 20_000.0];

/// SMART's outcome per band of obstacle stiffness ([`STIFFNESS_BANDS`]; the last band includes its upper edge), over
/// the contact trials of `recs` (their stiffness is the trial's draw, from (seed, trial) alone).
pub(crate) fn by_stiffness<'a>(
    spec: &StudySpec,
    recs: impl IntoIterator<Item = &'a TrialRecord>,
) -> Vec<StiffnessBand> {
    let sw = &spec.settings.switching;
    let threshold = DetectorState::threshold(&sw.detector, sw.tracking_to_compliance_tau);
    let level = match sw.detector {
        Detector::Threshold | Detector::Change { .. } => TORQUE_LEVELS.iter().position(|&l| l == threshold),
        _ => None,
    };
    // Each contact trial's band, from its drawn stiffness (drawn once).
    let last = STIFFNESS_BANDS.len() - 2;
    let mut members: Vec<Vec<&TrialRecord>> = vec![Vec::new(); last + 1];
    for r in recs.into_iter().filter(|r| !r.free) {
        let k = spec.draw(r.index).stiffness;
        let band = STIFFNESS_BANDS.windows(2).position(|e| k >= e[0] && k < e[1]);
        if let Some(b) = band.or((k == STIFFNESS_BANDS[last + 1]).then_some(last)) {
            members[b].push(r);
        }
    }
    members
        .iter()
        .zip(STIFFNESS_BANDS.windows(2))
        .map(|(c, e)| {
            let latencies: Vec<f64> = c.iter().filter_map(|r| r.smart.latency()).collect();
            StiffnessBand {
                stiffness_n_per_m: [e[0], e[1]],
                contact_trials: c.len() as u32,
                detected: latencies.len() as u32,
                latency_s: spread(latencies),
                peak_force_n: spread(c.iter().map(|r| r.smart.peak_force_n).collect()),
                torque_at_threshold_s: level
                    .map(|j| spread(c.iter().filter_map(|r| r.torque_reached_s.get(j).copied().flatten()).collect())),
            }
        })
        .collect()
}

/// SHA-256 of the spec's settings, model, share, trials and seed, its plant if one was given, and how its plants
/// are drawn when like the trials (hex).
pub fn spec_hash(spec: &StudySpec) -> String {
    let fields = (&spec.settings, &spec.model, spec.free_share, spec.trials, spec.seed);
    match (&spec.plant, spec.plants) {
        // The default plant's digest is the one written before a plant could be given, and the bounds' draws the
        // one written before plants could be drawn like the trials.
        (None, Plants::Bounds) => json_sha256(&fields),
        (Some(p), Plants::Bounds) => json_sha256(&(fields, p)),
        (p, Plants::Trials) => json_sha256(&(fields, p, "plants like the trials")),
    }
}

/// What the records give one operating point (detector `k`, threshold `j`), before the percentiles; the one
/// count behind both the study and the tuner's score.
pub(crate) struct Tally {
    /// Contact trials.
    pub contact: u32,
    /// Of them, detected at or after the contact.
    pub detected: u32,
    /// Free-motion trials.
    pub free: u32,
    /// Detections without contact.
    pub false_: u32,
    /// Contact → detection, over the detected (s).
    pub latency_s: Vec<f64>,
    /// Per contact trial, the peak force until detection (N).
    pub peak_force_n: Vec<f64>,
    /// Seconds watched for false detections.
    pub watched_s: f64,
}

impl Tally {
    pub(crate) fn of<'a>(recs: impl IntoIterator<Item = &'a TrialRecord>, k: usize, j: usize) -> Tally {
        let mut t = Tally {
            contact: 0,
            detected: 0,
            free: 0,
            false_: 0,
            latency_s: Vec::new(),
            peak_force_n: Vec::new(),
            watched_s: 0.0,
        };
        for r in recs {
            t.watched_s += r.watched_s;
            let f = r.fired[k][j];
            if r.free {
                t.free += 1;
                t.false_ += u32::from(f.is_some());
            } else {
                t.contact += 1;
                t.peak_force_n.push(r.peak_force_n[k][j]);
                match f {
                    Some(x) if x >= 0.0 => {
                        t.detected += 1;
                        t.latency_s.push(x);
                    }
                    Some(_) => t.false_ += 1,
                    None => {}
                }
            }
        }
        t
    }
}

/// Detector `k`'s free-motion peaks over `recs` ([`TrialRecord::free_peak`]; trials in which it was never armed left
/// out), their tail fitted: what both the study's points and the tuner's score expect of false detections.
pub(crate) fn free_peaks<'a>(recs: impl IntoIterator<Item = &'a TrialRecord>, k: usize) -> tail::FreePeaks {
    let peaks: Vec<f64> = recs.into_iter().filter_map(|r| r.free_peak.get(k).copied().flatten()).collect();
    tail::FreePeaks::new(&peaks)
}

/// The trials with an obstacle in the path that the arm never reached: a record counts a trial without contact as
/// free motion, and the trial's draws say whether an obstacle stood there.
pub(crate) fn unreached<'a>(spec: &StudySpec, recs: impl IntoIterator<Item = &'a TrialRecord>) -> u32 {
    recs.into_iter().filter(|r| r.free && !spec.draw(r.index).free).count() as u32
}

/// Aggregates records (any order; they are taken by index) into the study.
pub fn aggregate(spec: &StudySpec, shard: &str, records: &[TrialRecord]) -> Study {
    let mut recs: Vec<&TrialRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.index);
    let detectors: Vec<DetectorPoints> = sweeps_for(spec.plants)
        .iter()
        .enumerate()
        .map(|(k, sw)| (k, sw, free_peaks(recs.iter().copied(), k)))
        .map(|(k, sw, peaks)| DetectorPoints {
            name: sw.name.into(),
            detector: sw.detector,
            free_peak_max: peaks.max(),
            operating_points: sw
                .thresholds
                .iter()
                .enumerate()
                .map(|(j, &th)| {
                    let t = Tally::of(recs.iter().copied(), k, j);
                    let expected = peaks.expected(th);
                    let (latency_s, intervals) = spread_and_intervals(t.latency_s);
                    OperatingPoint {
                        threshold_nm: th,
                        threshold_unit: sw.unit.into(),
                        contact_trials: t.contact,
                        detected: t.detected,
                        latency_interval95_s: Some(intervals),
                        latency_s,
                        free_trials: t.free,
                        false_detections: t.false_,
                        false_detections_per_hour: if t.watched_s > 0.0 {
                            f64::from(t.false_) / (t.watched_s / 3600.0)
                        } else {
                            0.0
                        },
                        peak_force_n: spread(t.peak_force_n),
                        detected_lower95: Some(bounds::proportion_lower(t.detected, t.contact, bounds::CONFIDENCE)),
                        false_detections_per_hour_upper95: (t.watched_s > 0.0)
                            .then(|| bounds::rate_upper(t.false_, t.watched_s / 3600.0, bounds::CONFIDENCE)),
                        expected_false: Some(expected),
                        expected_false_per_hour: (t.watched_s > 0.0).then(|| expected / (t.watched_s / 3600.0)),
                        expected_false_upper95: Some(peaks.expected_upper(th, bounds::CONFIDENCE)),
                    }
                })
                .collect(),
        })
        .collect();
    let rule = "the lowest p90 latency among the points with no false detection that detect every contact; \
                failing that, the fewest false detections, then the most detected";
    let mut best: Option<(&DetectorPoints, &OperatingPoint)> = None;
    let key = |p: &OperatingPoint| {
        let all = p.detected == p.contact_trials && p.false_detections == 0;
        (u8::from(!all), p.false_detections, p.contact_trials - p.detected, p.latency_s.p90.unwrap_or(f64::INFINITY))
    };
    for d in &detectors {
        for p in &d.operating_points {
            if best.is_none_or(|(_, b)| key(p).partial_cmp(&key(b)) == Some(std::cmp::Ordering::Less)) {
                best = Some((d, p));
            }
        }
    }
    let (d, p) = best.expect("at least one operating point");
    let contact: Vec<&&TrialRecord> = recs.iter().filter(|r| !r.free).collect();
    let contact_torque_reached = TORQUE_LEVELS
        .iter()
        .enumerate()
        .map(|(j, &level)| {
            let v: Vec<f64> = contact.iter().filter_map(|r| r.torque_reached_s.get(j).copied().flatten()).collect();
            TorqueLevel { level_nm: level, reached: v.len() as u32, latency_s: spread(v) }
        })
        .collect();
    let smart = {
        let c: Vec<&&TrialRecord> = recs.iter().filter(|r| !r.free).collect();
        let free = recs.iter().filter(|r| r.free).count() as u32;
        // What SMART missed is counted as `missed` names the trials it writes.
        let falses = recs.iter().filter(|r| missed::Missed::FalseDetection.of(r)).count() as u32;
        let latencies: Vec<f64> = c.iter().filter_map(|r| r.smart.latency()).collect();
        let detected = latencies.len() as u32;
        let (latency_s, latency_intervals) = spread_and_intervals(latencies);
        SmartSummary {
            detector: spec.settings.switching.detector,
            contact_trials: c.len() as u32,
            detected,
            detected_lower95: Some(bounds::proportion_lower(detected, c.len() as u32, bounds::CONFIDENCE)),
            false_detection_share_upper95: Some(bounds::proportion_upper(
                falses,
                recs.len() as u32,
                bounds::CONFIDENCE,
            )),
            latency_interval95_s: Some(latency_intervals),
            latency_s,
            free_trials: free,
            false_detections: falses,
            back_in_tracking: c.iter().filter(|r| !missed::Missed::NotBackInTracking.of(r)).count() as u32,
            peak_force_n: spread(c.iter().map(|r| r.smart.peak_force_n).collect()),
        }
    };
    Study {
        smart,
        contact_torque_reached,
        trials: spec.trials,
        seed: spec.seed,
        shard: shard.into(),
        spec_sha256: spec_hash(spec),
        default: Default_ { detector: d.name.clone(), rule: rule.into(), point: p.clone() },
        detectors,
        unreached_obstacle_trials: unreached(spec, recs.iter().copied()),
        smart_by_stiffness: by_stiffness(spec, recs.iter().copied()),
    }
}

/// The trial records of a shard, as `trials.json` holds them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// The spec.
    pub spec: StudySpec,
    /// The shard.
    pub shard: Shard,
    /// Its records.
    pub records: Vec<TrialRecord>,
    /// SHA-256 of the records' JSON, written with them: [`read_shard`] refuses records changed since (a shard's
    /// file edited, or damaged on the cluster's storage, would otherwise merge into the study unnoticed).
    pub records_sha256: String,
}

impl ShardFile {
    /// The shard's file, its records' digest computed.
    pub fn new(spec: StudySpec, shard: Shard, records: Vec<TrialRecord>) -> Self {
        let records_sha256 = json_sha256(&records);
        Self { spec, shard, records, records_sha256 }
    }
}

/// SHA-256 (hex) of a value's JSON: a spec's ([`spec_hash`]) or a shard's records, planar or 2-DOF. serde_json
/// writes each f64 in its shortest round-tripping form, so records read back from their JSON give the digest they
/// were written with.
pub(crate) fn json_sha256<T: Serialize + ?Sized>(value: &T) -> String {
    use sha2::{Digest, Sha256};
    hex::encode(Sha256::digest(serde_json::to_string(value).expect("serialisable").as_bytes()))
}

/// Refuses records read from `file` whose digest is not the `written` one: changed since the study wrote them.
pub(crate) fn check_records<R: Serialize>(file: &str, records: &[R], written: &str) -> Result<(), StudyError> {
    let digest = json_sha256(records);
    if digest == written {
        return Ok(());
    }
    let message = format!(
        "the records' SHA-256 is {digest}, not the {written} written with them: expected the records as the study \
         wrote them (run the shard again)"
    );
    Err(StudyError::Merge { file: file.into(), message })
}

/// Merges shards of one study: same spec, every trial exactly once.
pub fn merge(shards: &[(String, ShardFile)]) -> Result<(StudySpec, Vec<TrialRecord>), StudyError> {
    let (name0, first) =
        shards.first().ok_or(StudyError::Merge { file: "-".into(), message: "no shards given".into() })?;
    let h = spec_hash(&first.spec);
    let mut seen = vec![false; first.spec.trials as usize];
    let mut all = Vec::new();
    // Records of versions before the free-motion peaks carry none: merged with ones that do, the peaks' figures
    // (`free_peak_max`, the tail's expectations) would come from some of the trials only.
    let with_peaks = shards.iter().find_map(|(_, s)| s.records.first().map(|r| !r.free_peak.is_empty()));
    // Records of a version that swept other detectors (before `change-2deg-knee`, one fewer) hold other columns:
    // aggregated with this version's sweeps they would be read against the wrong detectors.
    let widths: Vec<usize> = sweeps_for(first.spec.plants).iter().map(|s| s.thresholds.len()).collect();
    for (name, s) in shards {
        if s.records.iter().any(|r| Some(!r.free_peak.is_empty()) != with_peaks) {
            return Err(StudyError::Merge {
                file: name.clone(),
                message: "records with and without free-motion peaks (shards of an earlier version mixed with this \
                          one's): run every shard with one version"
                    .into(),
            });
        }
        if spec_hash(&s.spec) != h {
            return Err(StudyError::Merge {
                file: name.clone(),
                message: format!(
                    "another study than {name0} (seed {} vs {}, or other settings, model, plant, plants or trials)",
                    s.spec.seed, first.spec.seed
                ),
            });
        }
        if let Some(r) = s.records.iter().find(|r| {
            let lens = |v: Vec<usize>| v != widths;
            lens(r.fired.iter().map(Vec::len).collect())
                || lens(r.peak_force_n.iter().map(Vec::len).collect())
                || !(r.free_peak.is_empty() || r.free_peak.len() == widths.len())
        }) {
            return Err(StudyError::Merge {
                file: name.clone(),
                message: format!(
                    "trial {}: records of {} detectors, where this version sweeps {} (a shard of another version): \
                     run every shard with one version",
                    r.index,
                    r.fired.len(),
                    widths.len()
                ),
            });
        }
        for r in &s.records {
            let i = r.index as usize;
            if i >= seen.len() || seen[i] {
                return Err(StudyError::Merge {
                    file: name.clone(),
                    message: format!("trial {i} twice or out of range"),
                });
            }
            seen[i] = true;
            all.push(r.clone());
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        return Err(StudyError::Merge {
            file: name0.clone(),
            message: format!("trial {missing} is in no shard given"),
        });
    }
    Ok((first.spec.clone(), all))
}

/// `settings/identified-sysid.toml` (compiled in): what `softsmart identify` gives on the nine shared
/// identification trials — the pooled k, d, α and the 95 % half-widths of the per-trial values, the study's
/// default spread of plants.
pub const IDENTIFIED_SYSID_TOML: &str = include_str!("../../../settings/identified-sysid.toml");

/// The model of [`IDENTIFIED_SYSID_TOML`].
pub fn identified_sysid() -> Model {
    toml::from_str(IDENTIFIED_SYSID_TOML).expect("settings/identified-sysid.toml is a model file")
}

/// Curves of (false detections per hour, p90 latency in s), one per detector, by name ([`Study::roc`]).
pub type Roc = Vec<(String, Vec<(f64, f64)>)>;

/// The fewest false detections per hour the ROC plot shows (its logarithmic axis starts below): points whose tail
/// expects fewer sit far above every free-motion peak, where latency is all that changes.
pub const ROC_FLOOR_PER_HOUR: f64 = 1e-4;

/// A histogram a study draws: its file, title, x axis and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// File name in the study's folder.
    pub file: &'static str,
    /// Title.
    pub title: &'static str,
    /// The x axis, with its unit.
    pub axis: &'static str,
    /// One value per trial counted.
    pub values: Vec<f64>,
}

/// At the default operating point: the latencies of the detected contacts (s) and the peak forces (N).
pub fn latency_and_force(study: &Study, records: &[TrialRecord]) -> (Vec<f64>, Vec<f64>) {
    let Some(k) = study.detectors.iter().position(|d| d.name == study.default.detector) else {
        return (vec![], vec![]);
    };
    let Some(j) =
        study.detectors[k].operating_points.iter().position(|p| p.threshold_nm == study.default.point.threshold_nm)
    else {
        return (vec![], vec![]);
    };
    let contact = records.iter().filter(|r| !r.free);
    (
        contact.clone().filter_map(|r| r.fired[k][j].filter(|&x| x >= 0.0)).collect(),
        contact.map(|r| r.peak_force_n[k][j]).collect(),
    )
}

/// The planar study's histograms at the default point ([`latency_and_force`]).
pub fn histograms(study: &Study, records: &[TrialRecord]) -> Vec<Histogram> {
    let (latency, force) = latency_and_force(study, records);
    vec![
        Histogram {
            file: "latency.png",
            title: "detection latency at the default point",
            axis: "latency (s)",
            values: latency,
        },
        Histogram {
            file: "peak-force.png",
            title: "peak contact force at the default point",
            axis: "force (N)",
            values: force,
        },
    ]
}

/// SMART as the scenarios run it: our defaults with the observer fed the measured chamber pressure (on this rig
/// the regulators lag the command by 0.4–0.9 s, so the command is not what acts on the arm).
pub fn default_settings() -> Settings {
    let mut s = Settings::default();
    s.observer.input = softsmart_control::settings::ObserverInput::Measured;
    s
}

/// `v` times `scale` to two decimals with `unit` after it, or `-` when there is none: the summary lines' and the
/// chosen settings' figures.
pub(crate) fn two_decimals(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("-".to_string(), |x| format!("{:.2}{unit}", scale * x))
}

impl Study {
    /// What `study detection` prints: [`Self::summary_line`], then SMART per band of obstacle stiffness, a line each.
    pub fn report(&self) -> String {
        let o = |v: Option<f64>| two_decimals(v, 1.0, "");
        let mut s = self.summary_line();
        for b in &self.smart_by_stiffness {
            s.push_str(&format!(
                "\n  obstacles of {:.0}-{:.0} N/m: {}/{} detected, latency p50 {} s p90 {} s, peak force p50 {} max {} N{}",
                b.stiffness_n_per_m[0],
                b.stiffness_n_per_m[1],
                b.detected,
                b.contact_trials,
                o(b.latency_s.p50),
                o(b.latency_s.p90),
                o(b.peak_force_n.p50),
                o(b.peak_force_n.max),
                b.torque_at_threshold_s.as_ref().map_or(String::new(), |t| format!(
                    "; the contact torque reached the threshold in p50 {} s p90 {} s",
                    o(t.p50),
                    o(t.p90)
                ))
            ));
        }
        s
    }

    /// One line: the default operating point and its figures.
    pub fn summary_line(&self) -> String {
        let d = &self.default;
        let p = &d.point;
        let o = |v: Option<f64>| two_decimals(v, 1.0, "");
        let m = &self.smart;
        let unreached = match self.unreached_obstacle_trials {
            0 => String::new(),
            n => format!("; {n} trials with an obstacle never reached it (counted as free motion)"),
        };
        let pct = |v: Option<f64>| two_decimals(v, 100.0, " %");
        let rate = o(p.false_detections_per_hour_upper95);
        format!(
            "{} trials: default {} at {} {}: {}/{} detected (at least {} at 95 %), latency p50 {} s p90 {} s, {} false in {} free trials (under {rate} per hour at 95 %), peak force max {} N; SMART switching: {}/{} detected (at least {} at 95 %), {} false (in at most {} of trials at 95 %), back in tracking in {}/{}{unreached}",
            self.trials,
            d.detector,
            p.threshold_nm,
            p.threshold_unit,
            p.detected,
            p.contact_trials,
            pct(p.detected_lower95),
            o(p.latency_s.p50),
            o(p.latency_s.p90),
            p.false_detections,
            p.free_trials,
            o(p.peak_force_n.max),
            m.detected,
            m.contact_trials,
            pct(m.detected_lower95),
            m.false_detections,
            pct(m.false_detection_share_upper95),
            m.back_in_tracking,
            m.contact_trials
        )
    }
}

/// Reads a shard's `trials.json` from its folder.
pub fn read_shard(dir: &std::path::Path) -> Result<(String, ShardFile), StudyError> {
    let p = dir.join("trials.json");
    let file = p.display().to_string();
    let text = std::fs::read_to_string(&p)
        .map_err(|e| StudyError::Merge { file: file.clone(), message: format!("cannot read: {e}") })?;
    let s: ShardFile =
        serde_json::from_str(&text).map_err(|e| StudyError::Merge { file: file.clone(), message: e.to_string() })?;
    check_records(&file, &s.records, &s.records_sha256)?;
    Ok((file, s))
}

impl Study {
    /// Per detector, its (false detections per hour, p90 latency) points: the ROC-style curve, the false detections
    /// per hour those the tail of the free-motion peaks expects (at least the count: `expected_false_per_hour`), so
    /// that the points without a counted false detection still show how close each sits to its floor; points under
    /// [`ROC_FLOOR_PER_HOUR`] are left out.
    pub fn roc(&self) -> Roc {
        let pts = |d: &DetectorPoints| {
            d.operating_points
                .iter()
                .filter_map(|p| {
                    let x = p.expected_false_per_hour.unwrap_or(p.false_detections_per_hour);
                    Some((x, p.latency_s.p90?)).filter(|_| x >= ROC_FLOOR_PER_HOUR)
                })
                .collect()
        };
        self.detectors.iter().map(|d| (d.name.clone(), pts(d))).collect()
    }
}

impl StudySpec {
    /// A study of `trials` from `seed` with SMART's `settings` ([`default_settings`] if none) run on `model`'s
    /// nominal values ([`identified_sysid`] if none), the plants drawn within its bounds, 30 % free motion.
    pub fn new(trials: u32, seed: u64, settings: Option<Settings>, model: Option<Model>) -> Self {
        let model = model.unwrap_or_else(identified_sysid);
        let settings = Settings { model, ..settings.unwrap_or_else(default_settings) };
        Self { trials, seed, settings, model, plants: Plants::Bounds, free_share: 0.3, plant: None }
    }

    /// The study with its plants drawn as `plants` says.
    pub fn with_plants(self, plants: Plants) -> Self {
        Self { plants, ..self }
    }

    /// The study on the lab's plant ([`Self::plant`]).
    pub fn with_plant(self, plant: Option<PlantParams>) -> Self {
        Self { plant, ..self }
    }

    /// The spec of `trials` trials of `seed` read from `files`, validated: an invalid spec is an error naming the
    /// model and plant files it came from.
    pub fn from_files(trials: u32, seed: u64, files: StudyFiles) -> Result<Self, StudyError> {
        use softsmart_sim::scenario::{load_model, load_plant, load_settings_for};
        let model = files.model.map(load_model).transpose()?;
        // The settings run on the study's model (the model file's, else the default), and are checked on it.
        let on = model.unwrap_or_else(identified_sysid);
        // A settings file is read over the study's defaults ([`default_settings`]): what it leaves out stays theirs.
        let settings = files.settings.map(|p| load_settings_for(&default_settings(), p, &on)).transpose()?;
        let spec = Self::new(trials, seed, settings, model)
            .with_plant(files.plant.map(load_plant).transpose()?)
            .with_plants(files.plants);
        spec.validate().map_err(|error| {
            match [files.model, files.plant].into_iter().flatten().collect::<Vec<_>>() {
                given if given.is_empty() => error,
                given => {
                    let files = given.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
                    StudyError::Files { files, error: Box::new(error) }
                }
            }
        })?;
        Ok(spec)
    }
}

/// The files a study is made from, each optional: SMART's settings, the robot's model file, the lab's plant.
#[derive(Debug, Clone, Copy, Default)]
pub struct StudyFiles<'a> {
    /// SMART's settings (TOML).
    pub settings: Option<&'a std::path::Path>,
    /// The model file (`identify`'s).
    pub model: Option<&'a std::path::Path>,
    /// The plant (`validate-sim --fit-plant`'s).
    pub plant: Option<&'a std::path::Path>,
    /// How the plants are drawn from the model file.
    pub plants: Plants,
}

impl StudyFiles<'_> {
    /// The command-line options that give the settings, the model and the plant (` --settings S --model M --plant
    /// P --plants trials`), for a file's header: what reruns the command.
    pub fn options(&self) -> String {
        let opt =
            |flag: &str, p: Option<&std::path::Path>| p.map_or(String::new(), |p| format!(" {flag} {}", p.display()));
        let plants = if self.plants == Plants::Trials { " --plants trials" } else { "" };
        opt("--settings", self.settings) + &opt("--model", self.model) + &opt("--plant", self.plant) + plants
    }
}

#[cfg(test)]
mod tests {
    /// A trial that fails is named with the study's seed, so that it can be run alone.
    #[test]
    fn a_failed_trial_is_named() {
        let error = softsmart_sim::SimError::Unresolved { t: 4.7, norm: 5.9, min_step_us: 10.0, theta: -0.165 };
        let e = super::StudyError::Trial { trial: 8123, seed: 7, error };
        let m = e.to_string();
        assert!(m.starts_with("trial 8123 of the study of seed 7: simulation unresolved at t = 4.7 s"), "{m}");
        // Said once: the simulator's error is the message's, not a source an error chain would print again.
        assert!(std::error::Error::source(&e).is_none() && m.matches("unresolved").count() == 1, "{m}");
    }
}
