//! Contact detectors for SMART's tracking → compliance switch, each a setting (`switching.detector`) and a small
//! state machine stepped once per tracking tick. All but `change` are gated by |e| ≥ e_th
//! (`tracking_to_compliance_error`): while the arm follows θ_d there is nothing to comply with.
//!
//! - `threshold`, the paper's rule (SPEC §6): |τ̂| ≥ Δ_th1 (`tracking_to_compliance_tau`).
//! - `cusum`, a one-sided CUSUM on |τ̂| (Page 1954): S_k = max(0, S_{k−1} + (|τ̂_k| − drift)·dt), detect when
//!   S ≥ `threshold` (N·m·s). `drift` is the level of |τ̂| free motion must not accumulate (its spread: the model
//!   error the observer carries without contact); a contact torque above it integrates, so a small steady contact
//!   is detected after threshold/(|τ̂| − drift) s and a large one sooner.
//! - `stall`, kinematic: the arm stalls while θ_d moves on (|θ̇_d| ≥ `reference_rate`) and the input has grown in
//!   θ_d's direction since the stall began; detect when that has lasted `hold` s. It needs no torque model at all.
//!   The arm's rate is measured over a window of [`STALL_WINDOW`] ticks, |θ(t) − θ(t − W)|/W ≤ `stall_rate`:
//!   over 0.25 s the capture noise (10⁻⁴ rad) gives under 10⁻³ rad/s, where a per-tick velocity estimate is two
//!   orders noisier than the reference's speed.
//! - `change`, a change in τ̂ against its value along the arm's path. τ̃ = τ̂ plus the damping the law leaves to
//!   the observer ([`uncompensated_damping`], through the observer's lag); the baseline b moves toward τ̃ by a
//!   share of the arm's path length over the memory angle Θ, the path being the motion of a play operator of
//!   half-width [`CHANGE_PLAY`] on θ (so capture noise and a stalled arm leave b where it is); b restarts when
//!   θ_d changes direction. The statistic is (τ̃ − b) against θ_d's direction of motion, less what the model's
//!   bounds explain: α_m = Δα/α (eq. 7) times the growth of the input torque M·b·u toward θ_d's motion (a weak
//!   actuator hides that share of its input in τ̂, as a contact would while the arm stalls), and |Δd| times the
//!   change of the arm's speed that θ_d asked for (slowing into a hold); with `discount = "trials"` both come from the
//!   model file's trial spread instead ([`Discount::Trials`]). Without contact τ̂ carries the model
//!   error of a plant off the nominal one (Δk·θ + Δα·u + Δd·θ̇), large (up to ≈ 0.2 N·m over the identified
//!   spread) but mostly a function of the configuration: moving b with the configuration leaves a residual of
//!   about (dτ̂/dθ)·Θ, while an obstacle that stops the arm freezes b and its whole torque shows. No error gate
//!   (the observer compensates a soft contact, so the arm keeps following θ_d); it is armed only with the arm
//!   behind its target, and b follows τ̃ instead while the arm is ahead of it by more than the play, while
//!   chamber 1 is at p_min (nothing for compliance to lower), for 3/k_w after a transient faster than
//!   [`CHANGE_TRANSIENT_RATE`] relative to the target, and for 3/k_w after each step back of an arm still carried
//!   on the way it went before θ_d turned (until it first moves θ_d's new way). In compliance (the arm held at the
//!   pose of detection) SMART releases when (τ̂ − b) against the motion falls below half the threshold
//!   ([`release_level`]) or to half its largest value there, or when the arm moves ahead of the pose it was held at
//!   by more than twice the play ([`DetectorState::released`]). In recovery the detector restarts and
//!   decides recovery → compliance itself ([`rearms_in_recovery`]). With `knee_ratio` it also detects the input's
//!   knee along the path ([`crate::knee`]: the input growing faster with the path than the plant's own spring had
//!   it grow), at `knee_ratio` times the threshold; a contact the knee detects is read against τ̃ from before the
//!   knee, and released kinematically only by an arm springing ahead ([`DetectorState::update`]).

use serde::{Deserialize, Serialize};

use crate::ControlError;

/// Which detector switches SMART from tracking to compliance. `Detector::default()` is the paper's rule; SMART's
/// default is `SwitchSettings::default().detector`, the detection study's choice (`change`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum Detector {
    /// The paper's threshold on |τ̂|.
    #[default]
    Threshold,
    /// CUSUM on |τ̂|.
    Cusum {
        /// |τ̂| level that does not accumulate (N·m).
        drift: f64,
        /// Accumulated excess that detects (N·m·s).
        threshold: f64,
    },
    /// The arm stalls while θ_d moves on and the input rises.
    Stall {
        /// |θ̇| at or below this is a stall (rad/s).
        stall_rate: f64,
        /// |θ̇_d| at or above this is θ_d moving on (rad/s).
        reference_rate: f64,
        /// How long the stall must last (s).
        hold: f64,
    },
    /// τ̂ departs from its value along the arm's path.
    Change {
        /// The baseline's memory angle Θ (rad): b moves toward τ̃ by a share Δs/Θ of each path step Δs.
        memory_angle: f64,
        /// τ̂ − b against θ_d's motion that detects (N·m).
        threshold: f64,
        /// What the statistic discounts as the model's error: the model file's bounds (default) or its trials'
        /// spread ([`Discount`]).
        #[serde(default, skip_serializing_if = "Discount::is_bounds")]
        discount: Discount,
        /// The input's knee along the path ([`crate::knee`]) detects too, at `knee_ratio` times the threshold: the
        /// statistic is max(τ̂ − b less the discounts, κ/`knee_ratio`). None (the default): τ̂ − b alone.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        knee_ratio: Option<f64>,
    },
}

/// What the `change` detector discounts as the model's error: the share α_m of the input's growth that an actuator
/// weaker than nominal hides in τ̂, and the |Δd| that a damping error shows at a speed change ([`Discounts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Discount {
    /// The model file's bounds, α_m = Δα/α and Δd: each parameter anywhere in its own band, whatever the others.
    #[default]
    Bounds,
    /// The spread of the model file's trials (`identify`'s `[identified.trial_spread]`) about what the other two
    /// parameters predict: from trial to trial k, d and α rise and fall together (a stiffer trial is also a
    /// stronger and a more damped one), and a plant whose k, d and α are scaled as a whole differs from the
    /// nominal one only through the terms the scale leaves alone (weight, inertia): it does not lag θ_d as an
    /// actuator weak for its stiffness does. What is left is α's and d's conditional spread, the standard
    /// deviation σ of ln α given ln k and ln d (of ln d given ln k and ln α): α_m = e^{zσ} − 1 and
    /// Δd = d·(e^{zσ} − 1), z = [`TRIAL_DISCOUNT_Z`]. For plants that vary like the trials (`study --plants
    /// trials`); plants off the trials' pattern (an actuator weaker than its stiffness predicts by more) are not
    /// discounted.
    Trials,
}

impl Discount {
    /// The default, the bounds (for `skip_serializing_if`).
    pub fn is_bounds(&self) -> bool {
        *self == Discount::Bounds
    }
}

/// z of the `trials` discount, the two-sided 95 % quantile of a normal: a trial's α (d) lies within e^{±zσ} of what
/// its other two parameters predict in 95 of 100 trials, if the trials' logarithms are normal.
pub const TRIAL_DISCOUNT_Z: f64 = 1.96;

/// The discounts in force for a `change` detector, from the settings' model, computed once per controller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Discounts {
    /// α_m, at most 1: the share of the input torque's growth discounted.
    pub input_share: f64,
    /// Δd (N·m·s/rad): the damping error discounted per unit change of speed.
    pub damping_bound: f64,
}

impl Discounts {
    /// Of the model's identified values as `discount` says; `discount = trials` needs the trials' spread.
    pub fn of(id: &softsmart_model::Identified, discount: Discount) -> Result<Self, ControlError> {
        match discount {
            Discount::Bounds => Ok(Self { input_share: id.alpha_relative_bound().min(1.0), damping_bound: id.d_bound }),
            Discount::Trials => {
                let spread = id.trial_spread.ok_or(ControlError::InvalidSetting {
                    field: "switching.detector.discount",
                    value: f64::NAN,
                    expected: "\"bounds\", or a model file with the trials' spread ([identified.trial_spread], which \
                               `softsmart identify` writes) for \"trials\"",
                })?;
                let relative = |i: usize| -> Result<f64, ControlError> {
                    Ok((TRIAL_DISCOUNT_Z * spread.conditional_log_sd(i)?).exp_m1())
                };
                Ok(Self { input_share: relative(2)?.min(1.0), damping_bound: id.d * relative(1)? })
            }
        }
    }
}

fn positive(field: &'static str, v: f64, expected: &'static str) -> Result<(), ControlError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(ControlError::InvalidSetting { field, value: v, expected }) }
}

impl Detector {
    /// `change` with memory angle Θ (rad) and `threshold` (N·m), discounting the model file's bounds.
    pub const fn change(memory_angle: f64, threshold: f64) -> Self {
        Detector::Change { memory_angle, threshold, discount: Discount::Bounds, knee_ratio: None }
    }

    /// [`Self::change`] with the input's knee detecting at `knee_ratio` times the threshold ([`crate::knee`]).
    pub const fn change_with_knee(memory_angle: f64, threshold: f64, knee_ratio: f64) -> Self {
        Detector::Change { memory_angle, threshold, discount: Discount::Bounds, knee_ratio: Some(knee_ratio) }
    }

    /// What it discounts as the model's error: `change`'s setting, the bounds for the others (which discount
    /// nothing, so that the controller asks nothing of the model file for them).
    pub fn discount(&self) -> Discount {
        match *self {
            Detector::Change { discount, .. } => discount,
            _ => Discount::Bounds,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ControlError> {
        match *self {
            Detector::Threshold => Ok(()),
            Detector::Cusum { drift, threshold } => {
                if !(drift.is_finite() && drift >= 0.0) {
                    return Err(ControlError::InvalidSetting {
                        field: "switching.detector.drift",
                        value: drift,
                        expected: "a torque >= 0 N*m",
                    });
                }
                positive("switching.detector.threshold", threshold, "an accumulated torque > 0 N*m*s")
            }
            Detector::Stall { stall_rate, reference_rate, hold } => {
                positive("switching.detector.stall_rate", stall_rate, "a rate > 0 rad/s")?;
                positive("switching.detector.reference_rate", reference_rate, "a rate > 0 rad/s")?;
                positive("switching.detector.hold", hold, "a duration > 0 s")
            }
            Detector::Change { memory_angle, threshold, knee_ratio, .. } => {
                positive("switching.detector.memory_angle", memory_angle, "an angle > 0 rad")?;
                positive("switching.detector.threshold", threshold, "a torque > 0 N*m")?;
                match knee_ratio {
                    Some(r) => {
                        positive("switching.detector.knee_ratio", r, "a ratio > 0 to the threshold, or no knee_ratio")
                    }
                    None => Ok(()),
                }
            }
        }
    }
}

/// Whether the detector restarts on entering recovery and decides recovery → compliance (`change`); the others
/// leave it to |τ̂| > Δ_th1 (SPEC §6).
pub fn rearms_in_recovery(d: &Detector) -> bool {
    matches!(d, Detector::Change { .. })
}

/// The contact torque below which compliance releases to recovery: half the `change` threshold (hysteresis
/// below the level that detected), Δ_th2 (`tau_release`) for the others.
pub fn release_level(d: &Detector, tau_release: f64) -> f64 {
    match *d {
        Detector::Change { threshold, .. } => 0.5 * threshold,
        _ => tau_release,
    }
}

/// The half-width of the play operator whose motion moves the `change` baseline (rad): 0.17°, five times the
/// largest capture noise the study draws (3·10⁻⁴ rad) and 9 % of the default memory angle, so noise alone
/// seldom moves it and a real motion moves it after at most this much.
pub const CHANGE_PLAY: f64 = 3e-3;

/// |θ̇ − θ̇_d| above which the `change` detector sees a transient, not a contact (rad/s): 0.15 rad/s (8.6°/s),
/// four times the fastest target the scenarios move (the 2°/s recovery ramp) and five times the velocity
/// estimate's noise; an obstacle stops an arm at the target's speed, so a contact is never this fast.
pub const CHANGE_TRANSIENT_RATE: f64 = 0.15;

/// Ticks over which the stall test measures the arm's rate (0.25 s at 100 Hz).
pub const STALL_WINDOW: usize = 25;

/// What a detector reads each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectorInput {
    /// Measured θ (rad).
    pub theta: f64,
    /// τ̂ (N·m).
    pub tau_hat: f64,
    /// e = θ − θ_d (rad), against the target the arm follows (θ_a in compliance and recovery).
    pub error: f64,
    /// θ_d itself, the reference (rad), where tracking would take the arm once compliance ends; `None`: not given
    /// (the release by the reference's withdrawal is then off, [`DetectorState::released`]).
    pub reference: Option<f64>,
    /// Estimated θ̇ (rad/s).
    pub theta_dot: f64,
    /// θ̇_d (rad/s).
    pub theta_d_dot: f64,
    /// The input u of the previous tick (MPa).
    pub u: f64,
    /// Time step (s).
    pub dt: f64,
    /// The nominal damping torque the law leaves to the observer, (1 − c_d)·d0·θ̇ (N·m, [`uncompensated_damping`]).
    pub damping_torque: f64,
    /// The observer's gain k_w (1/s): how fast τ̂ follows a change of the torque it estimates.
    pub observer_gain: f64,
    /// The torque the nominal model credited the previous tick's input with, M·b·u_in (N·m).
    pub input_torque: f64,
    /// α_m = Δα/α, the model's relative bound on the actuator gain (eq. 7), at most 1: the share of a change of
    /// the input torque that an actuator weaker than nominal lets appear in τ̂ as a resisting torque.
    pub input_share: f64,
    /// |Δd|, the model's bound on the damping (N·m·s/rad).
    pub damping_bound: f64,
    /// The previous tick's chamber-1 command was clamped up to p_min: the actuator pushed nothing it could take
    /// back, so there was nothing for compliance to lower.
    pub input_at_floor: bool,
}

impl DetectorInput {
    /// The observer's settling time, 3/k_w (s): what τ̂ takes to follow a step of the torque it estimates to 5 %.
    fn settling_time(&self) -> f64 {
        3.0 / self.observer_gain.max(1e-9)
    }

    /// This input with the terms that come from the controller's settings filled in: the damping the law
    /// leaves to the observer at this θ̇ ([`uncompensated_damping`]), k_w, and the discounts α_m and |Δd|.
    pub fn with_settings(self, s: &crate::Settings, discounts: Discounts) -> Self {
        Self {
            damping_torque: uncompensated_damping(s, self.theta_dot),
            observer_gain: s.observer.k_w,
            input_share: discounts.input_share,
            damping_bound: discounts.damping_bound,
            ..self
        }
    }
}

/// (1 − c_d)·d0·θ̇ (N·m). With c_d < 1 (`law.damping_compensation`, for the velocity loop's stability) the
/// observer carries that share of the damping as a disturbance: in steady motion τ̂ holds about −(1 − c_d)·d0·θ̇,
/// and when an obstacle stops the arm the contact takes over the damping's torque while τ̂ stays where it was.
/// `change` adds it back, through the observer's own first-order lag (k_w), so that the stop shows at once and
/// the two terms change together while the arm speeds up or slows down.
pub fn uncompensated_damping(s: &crate::Settings, theta_dot: f64) -> f64 {
    (1.0 - s.law.damping_compensation) * s.model.identified.d * theta_dot
}

/// What the `change` detector's baselines follow along the arm's path.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Levels {
    /// τ̃ (N·m): the baseline b.
    tau: f64,
    /// The input torque M·b·u (N·m).
    input: f64,
    /// The arm's lagged speed (rad/s).
    speed: f64,
    /// θ̇_d (rad/s).
    reference_speed: f64,
}

impl Levels {
    /// These levels moved toward `to` by `share` (0–1).
    fn toward(self, to: Levels, share: f64) -> Levels {
        let f = |a: f64, b: f64| a + share * (b - a);
        Levels {
            tau: f(self.tau, to.tau),
            input: f(self.input, to.input),
            speed: f(self.speed, to.speed),
            reference_speed: f(self.reference_speed, to.reference_speed),
        }
    }
}

/// A detector's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectorState {
    /// The statistic: |τ̂| (threshold), S (cusum, N·m·s) or the stall's duration (s).
    pub statistic: f64,
    /// The input when the current stall began (MPa).
    u_start: Option<f64>,
    /// The `change` detector's baselines, once started: b and those of the discounts.
    baseline: Option<Levels>,
    /// θ_d's last direction of motion (±1; 0 before it first moves).
    direction: f64,
    /// Time left of the settling after a transient (s; [`CHANGE_TRANSIENT_RATE`]).
    settling: f64,
    /// The largest contact torque estimate since compliance was entered (N·m; [`Self::released`]).
    peak_contact: f64,
    /// Time in compliance so far (s; [`Self::released`]).
    held_time: f64,
    /// The arm's θ once the observer had settled on the held pose (rad; [`Self::released`]).
    held_at: Option<f64>,
    /// The arm's speed through the observer's lag (rad/s), once started; it runs on across a restart.
    speed: Option<f64>,
    /// The play operator's output on θ (rad), once started ([`CHANGE_PLAY`]).
    frontier: Option<f64>,
    /// θ_d has turned (or started) and the arm has not yet moved its new way: it is carried on by its motion.
    carried: bool,
    /// The uncompensated damping through the observer's lag (N·m), once started.
    damping: Option<f64>,
    /// The `change` detector's input knee, when it has a `knee_ratio` ([`crate::knee`]), its last κ/`knee_ratio`
    /// and τ̃ where its window began.
    knee: crate::knee::Knee,
    knee_statistic: f64,
    knee_tau: f64,
    /// The contact held in compliance was detected by the knee ([`Self::update`]).
    by_knee: bool,
    /// The last θ and time steps (a ring of [`STALL_WINDOW`]), and how many are held.
    thetas: [(f64, f64); STALL_WINDOW],
    next: usize,
    held: usize,
}

impl DetectorState {
    /// Forgets the past (on entering recovery from compliance, where the arm was held).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Starts the statistic afresh but keeps the damping filter, which follows the arm's motion (on entering
    /// tracking from recovery, where the arm moves on).
    pub fn restart(&mut self) {
        *self = Self { damping: self.damping, speed: self.speed, ..Self::default() };
    }

    /// The contact torque the mode exits compare with Δ_th2 and Δ_th1: τ̂ less the `change` detector's frozen
    /// baseline (in compliance the arm is held, so no damping is to be added back), τ̂ itself for the others.
    pub fn contact_torque(&self, tau_hat: f64) -> f64 {
        tau_hat - self.baseline.map_or(0.0, |b| b.tau)
    }

    /// In compliance, whether the `change` detector sees the contact released: c = (τ̂ − b)·(−dir), the change
    /// of τ̂ against the motion since the frozen baseline b, has fallen below `level`, or to half its largest
    /// value in compliance (counted once the observer has settled on the held pose, 3/k_w). The second catches
    /// a contact detected while the model error made up much of the statistic: c stays above `level` when it
    /// goes, but not near its height; a contact that stays holds c near it (a drop by `level` alone is within
    /// the model error's drift while the pose is held). Unlike detection it does not discount the input's
    /// growth: holding the pose against the obstacle, the input grows with the contact. Third, kinematic: once
    /// settled, the arm moves ahead of the pose it settled at, in θ_d's direction, by more than twice
    /// [`CHANGE_PLAY`]. That catches a small contact read over a large model error (a plant whose damping is off
    /// the nominal one leaves up to |Δd|·|θ̇| in c, the arm having been moving at b): c then does not halve when
    /// the contact goes, but the arm, no longer held back, springs forward before the law brings it back. Fourth,
    /// the reference: once settled, θ_d gone back past the pose the arm settled at, by more than twice the play,
    /// to the side the arm came from. Tracking it then moves the arm away from whatever it met, so there is nothing
    /// left to comply with; a light contact on a stiff plant far from the nominal one can leave the other three
    /// nothing to see, and compliance would hold the arm at the contact's pose to the end of the run.
    pub fn released(&mut self, i: &DetectorInput, level: f64) -> bool {
        let c = -self.direction * self.contact_torque(i.tau_hat);
        // The peak counts once the observer has settled on the held pose (3/k_w): entering compliance moves
        // the target, and τ̂'s transient there is no contact.
        self.held_time += i.dt;
        // Kinematic: once settled, the arm moving ahead of where it was held, in θ_d's direction, by more than
        // twice the play: nothing resists it there any more (an obstacle pushes a held arm back, not forward).
        let mut ahead = false;
        if self.held_time >= i.settling_time() {
            self.peak_contact = self.peak_contact.max(c);
            let y = *self.held_at.get_or_insert(i.theta);
            ahead = (i.theta - y) * self.direction > 2.0 * CHANGE_PLAY
                // After a knee's detection, only springing ahead: an arm held against the soft obstacle the knee
                // detected creeps into it while the pressure settles, slower than any release's transient.
                && (!self.by_knee || i.theta_dot * self.direction > CHANGE_TRANSIENT_RATE);
        }
        // θ_d behind the settled pose, against the contact's direction.
        let withdrawn =
            matches!((self.held_at, i.reference), (Some(y), Some(r)) if (r - y) * self.direction < -2.0 * CHANGE_PLAY);
        let released = c < level || c < 0.5 * self.peak_contact || ahead || withdrawn;
        if released {
            (self.peak_contact, self.held_time, self.held_at, self.by_knee) = (0.0, 0.0, None, false);
        }
        released
    }

    /// Steps the statistic and says whether it may detect now (the error gate, and for `stall` the effort
    /// growing): the detector fires when armed and the statistic reaches its threshold ([`Self::update`]). A
    /// study sweeps the threshold over one run with this.
    pub fn observe(&mut self, d: &Detector, i: &DetectorInput, error_threshold: f64) -> (f64, bool) {
        let gate = i.error.abs() >= error_threshold;
        let armed = match *d {
            Detector::Threshold => {
                self.statistic = i.tau_hat.abs();
                gate
            }
            Detector::Cusum { drift, .. } => {
                self.statistic = (self.statistic + (i.tau_hat.abs() - drift) * i.dt).max(0.0);
                gate
            }
            Detector::Change { memory_angle, knee_ratio, .. } => {
                // One-sided: a contact resists the motion, so τ̂ − b rises against θ_d's direction (its last
                // one while θ_d holds); a release (the contact's torque gone) moves it the other way. Armed only
                // with the arm behind its target: after a release the arm overshoots ahead of θ_d, and that is no
                // contact. When θ_d changes direction, b restarts at τ̃: the model error's rate-dependent part
                // (Δd·θ̇) changes sign with the motion, so the old baseline does not apply.
                let moving = i.theta_d_dot.abs() > 1e-6;
                if moving {
                    let d = i.theta_d_dot.signum();
                    if d != self.direction {
                        self.baseline = None;
                        self.frontier = None;
                        self.carried = true;
                    }
                    self.direction = d;
                }
                // τ̂ with the damping the law leaves to the observer added back through the observer's lag.
                // It starts from rest (the arm held, so τ̂ holds no damping) and runs on across a restart.
                let lag = (i.observer_gain * i.dt).min(1.0);
                let f = self.damping.get_or_insert(0.0);
                *f += lag * (i.damping_torque - *f);
                let tau = i.tau_hat + *f;
                let v = self.speed.get_or_insert(0.0);
                *v += lag * (i.theta_dot - *v);
                let now = Levels { tau, input: i.input_torque, speed: *v, reference_speed: i.theta_d_dot };
                // A transient (the arm much faster than its target, as when a released arm springs forward) and
                // the observer's settling after it (3/k_w) are no contact: b follows τ̃ there, so the model
                // error's damping share (Δd·θ̇, large at such speeds) does not show as a change.
                if (i.theta_dot - i.theta_d_dot).abs() > CHANGE_TRANSIENT_RATE {
                    self.settling = i.settling_time();
                }
                // The arm's path step: the motion of a play operator on θ of half-width [`CHANGE_PLAY`], so
                // capture noise and a stalled arm do not move b (|θ̇|·dt would, at the noise's rate) while a
                // motion either way does.
                let y = *self.frontier.get_or_insert(i.theta);
                let y_next = y.clamp(i.theta - CHANGE_PLAY, i.theta + CHANGE_PLAY);
                let step = (y_next - y) * self.direction;
                // An arm still carried on the way it went before θ_d turned (it has not yet moved in θ_d's new
                // direction) is no contact either: its own momentum and the regulator's lag take it on, and τ̂
                // changes as it slows. Its settling follows each step it takes back, as a transient's does. Once
                // it has moved θ_d's way, an arm driven back is read again (a push is a contact).
                if step > 0.0 {
                    self.carried = false;
                } else if step < 0.0 && self.carried {
                    self.settling = i.settling_time();
                }
                // So is an arm clearly ahead of its target (by more than the play): nothing resists it there,
                // and the change it will show as its target catches up is the transient's, not a contact's.
                let ahead = self.direction != 0.0 && i.error * self.direction > CHANGE_PLAY;
                // And so is an arm whose chamber pressure is at its floor: it moves passively, compliance could
                // not lower the pressure, and the passive model's error (Δk, Δd) is all τ̂ shows.
                if self.settling > 0.0 || ahead || i.input_at_floor {
                    self.settling = (self.settling - i.dt).max(0.0);
                    self.baseline = Some(now);
                }
                let b = *self.baseline.get_or_insert(now);
                let armed = i.error * self.direction < 0.0 && !i.input_at_floor;
                let against = if armed { -self.direction } else { 0.0 };
                // Less the share α_m of the input's growth in θ_d's direction that a weak actuator hides in τ̂.
                let grown = (-against * (now.input - b.input)).max(0.0);
                // And less what the damping's bound explains of a change of the arm's speed that θ_d asked for
                // (|Δd|·|Δθ̇|, at most the change of θ̇_d): the arm slowing into a hold, speeding up on a ramp.
                let asked = (now.speed - b.speed).abs().min((now.reference_speed - b.reference_speed).abs());
                self.statistic = (against * (tau - b.tau) - i.input_share * grown - i.damping_bound * asked).max(0.0);
                // And the input's knee along the path, at `knee_ratio` times the threshold.
                if let Some(ratio) = knee_ratio {
                    let (kappa, tau_before) =
                        self.knee.step([i.theta, i.input_torque, tau], i.theta_d_dot, i.input_at_floor, memory_angle);
                    self.knee_statistic = if armed { kappa / ratio } else { 0.0 };
                    self.knee_tau = tau_before;
                    self.statistic = self.statistic.max(self.knee_statistic);
                }
                // The arm's path length moves b.
                self.frontier = Some(y_next);
                let advance = (y_next - y).abs();
                let share = (advance / memory_angle).min(1.0);
                self.baseline = Some(b.toward(now, share));
                true
            }
            Detector::Stall { stall_rate, reference_rate, .. } => {
                // The rate over the window: the oldest θ held against this one.
                let rate = (self.held == STALL_WINDOW).then(|| {
                    let (old, _) = self.thetas[self.next];
                    let span: f64 = self.thetas.iter().map(|x| x.1).sum();
                    (i.theta - old).abs() / span.max(1e-9)
                });
                self.thetas[self.next] = (i.theta, i.dt);
                self.next = (self.next + 1) % STALL_WINDOW;
                self.held = (self.held + 1).min(STALL_WINDOW);
                let stalled = rate.is_some_and(|r| r <= stall_rate) && i.theta_d_dot.abs() >= reference_rate;
                if stalled {
                    self.statistic += i.dt;
                    self.u_start.get_or_insert(i.u);
                } else {
                    self.statistic = 0.0;
                    self.u_start = None;
                }
                // The effort has grown in the direction θ_d moves (b = α/M > 0: u pushes θ its own way).
                gate && self.u_start.is_some_and(|u0| (i.u - u0) * i.theta_d_dot.signum() >= 0.0)
            }
        };
        (self.statistic, armed)
    }

    /// The detector's threshold on its statistic: Δ_th1 (`tau_threshold`) for `threshold`, else its own.
    pub fn threshold(d: &Detector, tau_threshold: f64) -> f64 {
        match *d {
            Detector::Threshold => tau_threshold,
            Detector::Cusum { threshold, .. } => threshold,
            Detector::Stall { hold, .. } => hold,
            Detector::Change { threshold, .. } => threshold,
        }
    }

    /// Steps the statistic and says whether `detector` detects a contact, with `tau_threshold` the paper's
    /// Δ_th1 and `error_threshold` e_th. A contact the `change` detector's knee detects (κ/`knee_ratio` at the
    /// threshold) is then read against τ̃ where the knee's window began, before the knee, where that reads a larger
    /// contact than the baseline that followed it along the path: that baseline had taken up much of a soft
    /// contact's torque (why τ̂ − b had not detected it), and compliance's release compares the contact torque with
    /// half the threshold ([`Self::released`]).
    pub fn update(&mut self, d: &Detector, i: &DetectorInput, tau_threshold: f64, error_threshold: f64) -> bool {
        let (stat, armed) = self.observe(d, i, error_threshold);
        let threshold = Self::threshold(d, tau_threshold);
        let fires = armed && stat >= threshold;
        if fires && self.knee_statistic >= threshold {
            self.by_knee = true;
            // c = (τ̂ − b)·(−dir) grows with dir·b.
            if let Some(b) = self.baseline.as_mut()
                && self.direction * self.knee_tau > self.direction * b.tau
            {
                b.tau = self.knee_tau;
            }
        }
        fires
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(tau: f64, e: f64) -> DetectorInput {
        DetectorInput {
            theta: -0.2,
            tau_hat: tau,
            error: e,
            reference: None,
            theta_dot: 0.0,
            theta_d_dot: -0.02,
            u: 0.1,
            dt: 0.01,
            damping_torque: 0.0,
            observer_gain: 10.0,
            input_torque: 0.0,
            input_share: 0.4,
            damping_bound: 0.5,
            input_at_floor: false,
        }
    }

    /// Tick `k` of an arm moving with θ_d at −0.02 rad/s, 0.001 rad behind it, with τ̂ = `tau`.
    fn moving(k: usize, tau: f64) -> DetectorInput {
        DetectorInput { theta: -0.2 - 0.0002 * k as f64, theta_dot: -0.02, ..input(tau, 0.001) }
    }

    /// The state after `ticks` of [`moving`] at τ̂ = `tau` without firing, and θ where the arm then stands.
    fn after_moving(d: &Detector, ticks: usize, tau: f64) -> (DetectorState, f64) {
        let mut s = DetectorState::default();
        assert!((0..ticks).all(|k| !s.update(d, &moving(k, tau), 0.1, 0.0)));
        (s, moving(ticks - 1, tau).theta)
    }

    #[test]
    fn cusum_integrates_the_excess_and_ignores_the_drift() {
        let d = Detector::Cusum { drift: 0.05, threshold: 0.02 };
        let mut s = DetectorState::default();
        // At the drift level nothing accumulates, for ever.
        assert!((0..10_000).all(|_| !s.update(&d, &input(0.05, 0.1), 0.1, 0.01)));
        assert_eq!(s.statistic, 0.0);
        // 0.03 N·m above the drift: 0.02 N·m·s after 0.667 s, i.e. on the 67th tick.
        let n = (1..1000).find(|_| s.update(&d, &input(0.08, 0.1), 0.1, 0.01)).unwrap();
        assert_eq!(n, 67);
        // The error gate holds it back while the arm follows.
        let mut s = DetectorState::default();
        assert!((0..1000).all(|_| !s.update(&d, &input(0.5, 0.0), 0.1, 0.01)));
    }

    #[test]
    fn stall_needs_the_arm_stopped_the_reference_moving_for_the_hold() {
        let d = Detector::Stall { stall_rate: 0.005, reference_rate: 0.01, hold: 0.5 };
        let mut s = DetectorState::default();
        let n = (1..1000).find(|_| s.update(&d, &input(0.0, 0.1), 0.1, 0.01)).unwrap();
        assert_eq!(n, 75, "the window fills (25 ticks), then 0.5 s of stall at 100 Hz");
        // Moving with the reference (θ falls 0.02 rad/s): no stall.
        let mut s = DetectorState::default();
        let moving = |k: usize| DetectorInput { theta: -0.2 - 0.0002 * k as f64, ..input(0.0, 0.1) };
        assert!((0..1000).all(|k| !s.update(&d, &moving(k), 0.1, 0.01)));
        // The reference at rest: a held arm is not a stall against it.
        let mut s = DetectorState::default();
        let resting = DetectorInput { theta_d_dot: 0.0, ..input(0.0, 0.1) };
        assert!((0..1000).all(|_| !s.update(&d, &resting, 0.1, 0.01)));
    }

    #[test]
    fn change_follows_the_path_and_sees_a_stall() {
        let d = Detector::change(0.035, 0.03);
        let mut s = DetectorState::default();
        // Moving 0.0002 rad a tick with a model-error offset of 0.2 N·m drifting at 0.01 N·m/s (against the
        // motion) for 30 s: b follows per radian, so the residual settles at ρ·Θ/|θ̇| = 0.01 × 0.035/0.02 =
        // 0.0175 N·m (the play takes up 0.003 rad once, which only delays b).
        assert!((0..3000).all(|k| !s.update(&d, &moving(k, 0.2 + 0.0001 * k as f64), 0.1, 0.0)));
        assert!((s.statistic - 0.0175).abs() < 2e-4, "residual {}", s.statistic);
        // A stall against an obstacle whose torque rises at 0.1 N·m/s: θ stands, b holds, r = 0.0175 + 0.1·t
        // reaches 0.03 after 0.125 s: on the 12th or 13th tick.
        let (theta, base) = (-0.2 - 0.0002 * 2999.0, 0.2 + 0.0001 * 2999.0);
        let stalled = |k: usize| DetectorInput { theta, ..input(base + 0.001 * k as f64, 0.001) };
        let n = (1..1000).find(|&k| s.update(&d, &stalled(k), 0.1, 0.0)).unwrap();
        assert!((12..=13).contains(&n), "fired on tick {n}");
        // A release (τ̂ falling, with the motion) is not a contact.
        let mut s = DetectorState::default();
        assert!((0..30).all(|k| !s.update(&d, &moving(k, 0.3 - 0.01 * k as f64), 0.1, 0.0)));
        // Outside tracking the baseline is frozen: the contact torque is τ̂ less it.
        assert!((s.contact_torque(0.25) - (0.25 - s.baseline.unwrap().tau)).abs() < 1e-15);
        // θ_d reversing: the rate-dependent model error flips (here τ̂ steps by −0.06 N·m, which against the new,
        // positive motion would read as a contact); the baseline restarts there, so nothing fires.
        let (mut s, _) = after_moving(&d, 100, 0.2);
        let back = |k: usize| DetectorInput {
            theta: -0.22 + 0.0002 * k as f64,
            theta_dot: 0.02,
            theta_d_dot: 0.02,
            ..input(0.14, -0.001)
        };
        assert!((0..100).all(|k| !s.update(&d, &back(k), 0.1, 0.0)), "statistic {}", s.statistic);
        assert!(Detector::change(0.0, 0.1).validate().is_err());
    }

    #[test]
    fn change_ignores_capture_noise_in_theta() {
        // The same stall, with θ jittering by ±0.0025 rad (inside the play): b holds as it does on a clean θ,
        // so the stall fires on the same tick. With |θ̇|·dt as the path length the jitter would move b.
        let d = Detector::change(0.035, 0.03);
        let fire = |jitter: f64| {
            let (mut s, theta) = after_moving(&d, 500, 0.2);
            (1..1000)
                .find(|&k| {
                    let i = DetectorInput {
                        theta: theta + jitter * if k % 2 == 0 { 1.0 } else { -1.0 },
                        ..input(0.2 + 0.001 * k as f64, 0.001)
                    };
                    s.update(&d, &i, 0.1, 0.0)
                })
                .unwrap()
        };
        assert_eq!(fire(0.0), 30, "0.03 N·m at 0.1 N·m/s");
        // The play re-centres once on the jitter (b moves by at most 0.0025/Θ of the residual), then holds.
        assert!((30..=31).contains(&fire(0.0025)), "fired on tick {}", fire(0.0025));
    }

    #[test]
    fn change_sees_a_stop_that_tau_hat_alone_hides() {
        // Moving at −0.02 rad/s, the observer carries the damping the law leaves to it: τ̂ = 0.2 − (−0.03) with the
        // damping torque −0.03 N·m. An obstacle stops the arm and takes over that torque: τ̂ stays at 0.23 while
        // the damping term goes to 0. τ̂ alone shows nothing; τ̃ = τ̂ + damping (through the observer's lag,
        // k_w = 10/s) rises by 0.03 N·m against the motion: past 0.02 N·m after −ln(1/3)/10 = 0.11 s.
        let d = Detector::change(0.035, 0.02);
        let mut s = DetectorState::default();
        // 2000 ticks (0.4 rad, 11 memory angles): b has forgotten the damping filter's start from rest.
        assert!((0..2000).all(|k| !s.update(
            &d,
            &DetectorInput { damping_torque: -0.03, ..moving(k, 0.23) },
            0.1,
            0.0
        )));
        let theta = -0.2 - 0.0002 * 1999.0;
        let stopped = DetectorInput { theta, ..input(0.23, 0.001) };
        let n = (1..100).find(|_| s.update(&d, &stopped, 0.1, 0.0)).expect("the stop is seen");
        assert!((11..=12).contains(&n), "fired on tick {n}");
        // Without the damping added back the same stop is invisible.
        let (mut s, _) = after_moving(&d, 2000, 0.23);
        assert!((0..500).all(|_| !s.update(&d, &stopped, 0.1, 0.0)));
    }

    #[test]
    fn change_discounts_what_a_weak_actuator_hides() {
        // The arm stalls while the input torque grows by 0.1 N·m toward θ_d's motion (negative here). An actuator
        // 40 % weaker than nominal (α_m = 0.4) shows 0.4 of it in τ̂, 0.04 N·m, above the threshold: discounted,
        // no contact. An obstacle that takes all of it shows 0.1 N·m, 0.1 − 0.4 × 0.1 = 0.06 N·m beyond the bound.
        let d = Detector::change(0.035, 0.03);
        let run = |seen: f64| {
            let mut s = DetectorState::default();
            (0..200).any(|k| {
                let grown = 0.1 * (k as f64 / 100.0).min(1.0);
                s.update(&d, &DetectorInput { input_torque: -grown, ..input(0.2 + seen * grown, 0.001) }, 0.1, 0.0)
            })
        };
        assert!(!run(0.4), "a weak actuator");
        assert!(run(1.0), "a contact");
    }

    /// `discount = "bounds"` takes α_m = Δα/α and Δd from the model file; `"trials"` the trials' spread given the
    /// other two parameters, e^{1.96σ} − 1 of α and d·(e^{1.96σ} − 1): on trials whose k, d and α move together
    /// that is a fraction of the bounds, so the same stall under the same input growth is a contact. A model
    /// without the spread is refused, naming the setting; the default serializes as before (no `discount`).
    #[test]
    fn the_trials_discount_is_the_spread_the_common_scale_leaves() {
        use softsmart_model::{Identified, TrialSpread};
        // Nine trials scaled as a whole by 0.6–1.4, each parameter off that scale by up to ±3 %.
        let fits: Vec<[f64; 3]> = (0..9)
            .map(|n| {
                let scale = 0.6 + 0.1 * n as f64;
                let off = |j: usize| 1.0 + 0.03 * (((n * 7 + j * 3) % 5) as f64 - 2.0) / 2.0;
                [0.58 * scale * off(0), 1.14 * scale * off(1), 1.72 * scale * off(2)]
            })
            .collect();
        let spread = TrialSpread::of(&fits).unwrap();
        let id = Identified { trial_spread: Some(spread), ..Identified::default() };
        let bounds = Discounts::of(&id, Discount::Bounds).unwrap();
        assert_eq!(bounds, Discounts { input_share: (id.alpha_bound / id.alpha).min(1.0), damping_bound: id.d_bound });
        let trials = Discounts::of(&id, Discount::Trials).unwrap();
        let share = (1.96 * spread.conditional_log_sd(2).unwrap()).exp_m1();
        assert_eq!(trials.input_share, share);
        assert_eq!(trials.damping_bound, id.d * (1.96 * spread.conditional_log_sd(1).unwrap()).exp_m1());
        // The common scale spreads α by ±40 %; off it, by at most 3 %.
        assert!(share < 0.1 && spread.log_cov[2][2].sqrt() > 0.25, "share {share}");
        // An input that grows by 0.1 N·m while the arm stalls with τ̂ rising by 0.3 of it: within the bounds'
        // α_m = 0.8 a weak actuator; beyond the trials' share, a contact.
        let d = Detector::Change { memory_angle: 0.035, threshold: 0.02, discount: Discount::Trials, knee_ratio: None };
        let stall = |discounts: Discounts| {
            let (mut s, _) = after_moving(&d, 100, 0.2);
            (0..300).any(|k| {
                let grown = 0.1 * (k as f64 / 100.0).min(1.0);
                let i = DetectorInput {
                    input_torque: -grown,
                    input_share: discounts.input_share,
                    damping_bound: discounts.damping_bound,
                    ..input(0.2 + 0.3 * grown, 0.001)
                };
                s.update(&d, &i, 0.1, 0.0)
            })
        };
        assert!(!stall(bounds), "discounting the bounds");
        assert!(stall(trials), "discounting the trials' spread");
        let without = Identified::default();
        match Discounts::of(&without, Discount::Trials) {
            Err(ControlError::InvalidSetting { field, .. }) => assert_eq!(field, "switching.detector.discount"),
            other => panic!("expected the discount refused, got {other:?}"),
        }
        assert!(Discounts::of(&without, Discount::Bounds).is_ok());
        let text = |d: &Detector| toml::to_string(d).unwrap();
        assert!(!text(&Detector::change(0.035, 0.02)).contains("discount"));
        assert!(text(&d).contains(r#"discount = "trials""#), "{}", text(&d));
        assert_eq!(toml::from_str::<Detector>(&text(&d)).unwrap(), d);
        let e = toml::from_str::<Detector>(&text(&d).replace("trials", "sideways")).unwrap_err().to_string();
        assert!(e.contains("sideways") && e.contains("bounds"), "{e}");
    }

    /// `knee_ratio` is optional (absent from the default's TOML and read as none), round-trips, and a ratio that
    /// is not positive and finite is refused, naming the field.
    #[test]
    fn the_knee_ratio_is_optional_and_checked() {
        let plain = Detector::change(0.035, 0.015);
        let text = toml::to_string(&plain).unwrap();
        assert!(!text.contains("knee_ratio"), "{text}");
        let knee = Detector::change_with_knee(0.035, 0.015, 3.0);
        let text = toml::to_string(&knee).unwrap();
        assert!(text.contains("knee_ratio = 3.0"), "{text}");
        assert_eq!(toml::from_str::<Detector>(&text).unwrap(), knee);
        assert!(knee.validate().is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let d = Detector::Change {
                memory_angle: 0.035,
                threshold: 0.015,
                discount: Discount::Bounds,
                knee_ratio: Some(bad),
            };
            match d.validate() {
                Err(ControlError::InvalidSetting { field, .. }) => assert_eq!(field, "switching.detector.knee_ratio"),
                other => panic!("{bad}: expected the ratio refused, got {other:?}"),
            }
        }
    }

    /// With the knee, a contact read against τ̃ from before the knee: an arm moving at −0.02 rad/s whose input
    /// rises with its path at a constant rate, then at five times it (an obstacle), with τ̂ rising against the motion
    /// at 0.4 N·m/rad from there (the baseline takes it up along the path: τ̂ − b tends to 0.4·Θ = 0.014 N·m, under
    /// the threshold). `change` alone does not fire; with the
    /// knee it does, the contact then reads more than the release level, and the arm creeping on (slower than a
    /// release's transient) does not release it.
    #[test]
    fn a_knee_detection_is_read_against_the_torque_before_the_knee() {
        let knee = Detector::change_with_knee(0.035, 0.015, 3.0);
        let at = |k: usize| {
            let theta = -0.0002 * k as f64;
            let (torque, tau) =
                if theta > -0.2 { (0.5 * theta, 0.0) } else { (-0.1 + 2.5 * (theta + 0.2), -0.4 * (theta + 0.2)) };
            DetectorInput {
                theta,
                theta_dot: -0.02,
                tau_hat: tau,
                input_torque: torque,
                input_share: 0.0,
                damping_bound: 0.0,
                ..input(0.0, 0.001)
            }
        };
        let plain = Detector::change(0.035, 0.015);
        let mut s = DetectorState::default();
        assert!((0..2000).all(|k| !s.update(&plain, &at(k), 0.1, 0.0)), "τ̂ − b alone stays under the threshold");
        let mut s = DetectorState::default();
        let fired = (0..2000).find(|&k| s.update(&knee, &at(k), 0.1, 0.0)).expect("the knee detects");
        // The knee at θ = −0.2 rad (tick 1000): κ reaches 3 × 0.015 N·m once the extra rate (2.0 N·m/rad) has
        // grown it over 0.0225 rad of path (112 ticks), within the play (15 ticks) and the sampling's spacing.
        assert!((1100..1140).contains(&fired), "fired at tick {fired}");
        let c = s.contact_torque(at(fired).tau_hat) * -s.direction;
        assert!(c > 0.5 * 0.015, "the contact reads {c} N·m against the release level");
        // Held, the arm creeps on by 1° over 2 s: no release.
        let creep = |k: usize| DetectorInput {
            theta: at(fired).theta - 0.0001 * k as f64,
            theta_dot: -0.005,
            theta_d_dot: 0.0,
            ..at(fired)
        };
        assert!((0..200).all(|k| !s.released(&creep(k), 0.5 * 0.015)));
        // Springing ahead once the obstacle goes: released.
        let spring = |k: usize| DetectorInput {
            theta: at(fired).theta - 0.02 - 0.005 * k as f64,
            theta_dot: -0.5,
            tau_hat: 0.0,
            ..creep(200)
        };
        assert!((0..10).any(|k| s.released(&spring(k), 0.5 * 0.015)));
    }

    #[test]
    fn change_waits_out_transients_floors_and_an_arm_ahead() {
        let d = Detector::change(0.035, 0.02);
        // A released arm springing at 0.5 rad/s, with τ̂ stepping by 0.05 N·m: no contact, during the transient or
        // the observer's settling (3/k_w = 0.3 s) after it; after that b has the new level.
        let mut s = DetectorState::default();
        let spring = |k: usize| DetectorInput { theta_dot: -0.5, ..moving(k, 0.2) };
        assert!((0..5).all(|k| !s.update(&d, &spring(k), 0.1, 0.0)));
        assert!((0..100).all(|_| !s.update(&d, &input(0.25, 0.001), 0.1, 0.0)));
        // The same step without the transient is a contact.
        let (mut s, _) = after_moving(&d, 5, 0.2);
        assert!((0..100).any(|_| s.update(&d, &input(0.25, 0.001), 0.1, 0.0)));
        // An arm ahead of θ_d (by more than the play), or with its pressure at the floor, is not armed, and b
        // follows τ̂ there: the step is no contact when the arm falls back behind.
        for ahead in [
            DetectorInput { error: -0.01, ..input(0.25, 0.0) },
            DetectorInput { input_at_floor: true, ..input(0.25, 0.001) },
        ] {
            let (mut s, _) = after_moving(&d, 5, 0.2);
            assert!((0..100).all(|_| !s.update(&d, &ahead, 0.1, 0.0)));
            assert!((0..100).all(|_| !s.update(&d, &input(0.25, 0.001), 0.1, 0.0)));
        }
    }

    /// θ_d turns back (to positive motion) and the arm, behind it, is carried on the old way at 0.01 rad/s for 3 s
    /// while τ̂ falls by 0.05 N·m (a heavily damped arm overshooting while its regulator vents): that reads as a
    /// contact against the new motion, but the arm has not yet moved θ_d's way, so it is none, nor once it has
    /// stopped. Once it has moved θ_d's way, the same fall while the arm is driven back is a contact (a push).
    #[test]
    fn change_waits_out_an_arm_carried_on_after_the_reference_turns() {
        let d = Detector::change(0.035, 0.02);
        let run = |gate: bool| {
            let (mut s, theta0) = after_moving(&d, 100, 0.2);
            let carried = |k: usize| DetectorInput {
                theta: theta0 - 0.0001 * k as f64,
                theta_dot: -0.01,
                theta_d_dot: 0.02,
                ..input(0.2 - 0.05 * (k as f64 / 300.0), -0.01)
            };
            let mut fired = (0..300).any(|k| {
                if !gate {
                    s.carried = false;
                }
                s.update(&d, &carried(k), 0.1, 0.0)
            });
            // Stopped there, τ̂ steady.
            let stopped = DetectorInput { theta: carried(299).theta, theta_d_dot: 0.02, ..input(0.15, -0.01) };
            fired |= (0..100).any(|_| s.update(&d, &stopped, 0.1, 0.0));
            (s, fired, stopped.theta)
        };
        assert!(run(false).1, "without the gate the carried arm reads as a contact");
        let (mut s, fired, theta1) = run(true);
        assert!(!fired, "statistic {}", s.statistic);
        // It moves θ_d's way (0.01 rad), then is driven back with τ̂ falling as before: a contact.
        let forward = |k: usize| DetectorInput {
            theta: theta1 + 0.0002 * k as f64,
            theta_dot: 0.02,
            theta_d_dot: 0.02,
            ..input(0.15, -0.01)
        };
        assert!((0..50).all(|k| !s.update(&d, &forward(k), 0.1, 0.0)));
        let pushed = |k: usize| DetectorInput {
            theta: forward(49).theta - 0.0001 * k as f64,
            theta_dot: -0.01,
            theta_d_dot: 0.02,
            ..input(0.15 - 0.05 * (k as f64 / 300.0), -0.01)
        };
        assert!((0..300).any(|k| s.update(&d, &pushed(k), 0.1, 0.0)), "a push is a contact");
    }

    #[test]
    fn change_discounts_the_damping_bound_on_a_speed_change_the_reference_asks_for() {
        // θ_d stops (a hold) and the arm, behind it, slows from 0.02 rad/s to rest; a plant whose damping is off
        // by |Δd| = 0.5 N·m·s/rad shows 0.5 × 0.02 = 0.01 N·m of it in τ̂. Discounted: no contact. The same
        // change while θ_d moves on at constant speed (it asked for no speed change) is one.
        let d = Detector::change(0.035, 0.008);
        let run = |hold: bool| {
            let (mut s, theta) = after_moving(&d, 300, 0.2);
            (0..300).any(|k| {
                let tau = 0.2 + 0.01 * (k as f64 / 50.0).min(1.0);
                let i = DetectorInput { theta, theta_d_dot: if hold { 0.0 } else { -0.02 }, ..input(tau, 0.001) };
                s.update(&d, &i, 0.1, 0.0)
            })
        };
        assert!(!run(true), "slowing into a hold");
        assert!(run(false), "a stop while θ_d moves on");
    }

    #[test]
    fn compliance_releases_below_the_level_at_half_the_peak_or_once_the_arm_moves_ahead() {
        let d = Detector::change(0.035, 0.02);
        let (mut s, _) = after_moving(&d, 100, 0.2);
        // In compliance the contact estimate is c = (τ̂ − b) against the motion, here τ̂ − 0.2. The first 0.3 s
        // (3/k_w) the peak is not counted: a transient of τ̂ there does not set it.
        assert!((0..25).all(|_| !s.released(&input(0.3, 0.0), 0.01)), "c = 0.1 while the observer settles");
        assert!((0..10).all(|_| !s.released(&input(0.24, 0.0), 0.01)), "settling on c = 0.04");
        assert!(!s.released(&input(0.24, 0.0), 0.01), "c = 0.04: the peak, once settled");
        assert!(!s.released(&input(0.221, 0.0), 0.01), "c = 0.021, above half its peak");
        assert!(s.released(&input(0.219, 0.0), 0.01), "c = 0.019, below half its peak 0.04");
        let (mut s, _) = after_moving(&d, 100, 0.2);
        assert!(s.released(&input(0.209, 0.0), 0.01), "c = 0.009 < 0.01");
        // Kinematic: once settled (0.3 s), the arm moving ahead of the pose it settled at, in θ_d's direction
        // (negative here), by more than 2·CHANGE_PLAY = 0.006 rad releases, whatever c reads (here 0.04, at its
        // peak); backward (an obstacle pushing the held arm back) it does not.
        let (mut s, theta) = after_moving(&d, 100, 0.2);
        let held = |dtheta: f64| DetectorInput { theta: theta + dtheta, ..input(0.24, 0.0) };
        assert!((0..31).all(|_| !s.released(&held(0.0), 0.01)), "settling, then settled at θ");
        assert!(!s.released(&held(-0.005), 0.01), "0.005 rad ahead: within twice the play");
        assert!(!s.released(&held(0.02), 0.01), "0.02 rad back");
        assert!(s.released(&held(-0.007), 0.01), "0.007 rad ahead");
        // The pose is the one the arm settled at, not the one it entered compliance at: coming to rest after the
        // switch, it may move on by more than twice the play while the observer settles.
        let (mut s, _) = after_moving(&d, 100, 0.2);
        assert!((0..29).all(|_| !s.released(&held(0.0), 0.01)), "settling at θ");
        assert!((0..50).all(|_| !s.released(&held(-0.01), 0.01)), "settled 0.01 rad further on");
        assert!(s.released(&held(-0.017), 0.01), "0.007 rad ahead of where it settled");
    }

    /// The reference's withdrawal: once settled, θ_d gone back past the settled pose, against the contact's
    /// direction (θ_d moved negative into it here, so back is positive), by more than 2·CHANGE_PLAY = 0.006 rad
    /// releases, whatever c reads (at its peak here) and with the arm held still; θ_d still beyond the pose, or
    /// back by less, does not, nor does a reference not given, nor one gone back before the observer settled.
    #[test]
    fn compliance_releases_once_the_reference_has_withdrawn_past_the_held_pose() {
        let d = Detector::change(0.035, 0.02);
        let (mut s, theta) = after_moving(&d, 100, 0.2);
        let at = |reference: f64| DetectorInput { theta, reference: Some(reference), ..input(0.24, 0.0) };
        assert!((0..29).all(|_| !s.released(&at(theta + 0.1), 0.01)), "settling with θ_d well back");
        assert!((0..100).all(|_| !s.released(&at(theta - 0.1), 0.01)), "θ_d still beyond the pose, into the contact");
        assert!(!s.released(&DetectorInput { reference: None, ..at(0.0) }, 0.01), "no reference given");
        assert!(!s.released(&at(theta + 0.005), 0.01), "θ_d 0.005 rad back: within twice the play");
        assert!(s.released(&at(theta + 0.007), 0.01), "θ_d 0.007 rad back past the pose");
    }

    #[test]
    fn threshold_is_the_papers_rule_and_settings_are_checked() {
        let mut s = DetectorState::default();
        assert!(!s.update(&Detector::Threshold, &input(0.09, 0.1), 0.1, 0.01));
        assert!(s.update(&Detector::Threshold, &input(-0.1, 0.1), 0.1, 0.01));
        assert!(Detector::Cusum { drift: -1.0, threshold: 1.0 }.validate().is_err());
        assert!(Detector::Stall { stall_rate: 0.1, reference_rate: 0.1, hold: 0.0 }.validate().is_err());
    }
}
