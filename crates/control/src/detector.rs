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
//! - `change`, a change in τ̂ against its value along the arm's path: r = τ̃ − b, with τ̃ = τ̂ plus the damping the
//!   law leaves to the observer ([`uncompensated_damping`], through the observer's lag) and the baseline b moving
//!   toward τ̃ by a share |θ̇|·dt/Θ per tick (memory angle Θ, started at the first tracking tick and restarted when
//!   θ_d reverses), so b follows τ̃ as the arm moves and holds while it stands; detect when r, signed against θ_d's
//!   direction of motion, reaches
//!   `threshold` (a contact resists the motion; a release moves r the other way). It is armed while θ_d moves,
//!   and while θ_d holds with the arm behind it, with no error gate (the observer compensates a soft contact, so
//!   the arm keeps following θ_d); a contact before θ_d first moves is not its case. Without contact τ̂ carries
//!   the model error of a plant off the nominal one (Δk·θ + Δα·u + Δd·θ̇), which is large (up to ≈ 0.2 N·m over
//!   the identified spread, two thirds of chamber 1's torque budget) but a function of the configuration: moving
//!   the baseline with the configuration leaves a residual of about (dτ̂/dθ)·Θ, while an obstacle that stops the
//!   arm freezes b and its whole torque shows. In compliance (the arm held at the pose of detection, so the model
//!   error is still b) SMART compares τ̂ − b, the contact torque ([`DetectorState::contact_torque`]), with half
//!   the threshold to release ([`release_level`]): a plant whose free-motion τ̂ sits above Δ_th2 still leaves
//!   compliance when the obstacle goes. In recovery the arm moves again, so b no longer holds: the detector
//!   restarts there and decides recovery → compliance itself ([`rearms_in_recovery`]).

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
        /// The baseline's memory angle Θ (rad): b moves toward τ̃ by a share |θ̇|·dt/Θ per tick.
        memory_angle: f64,
        /// τ̂ − b against θ_d's motion that detects (N·m).
        threshold: f64,
    },
}

fn positive(field: &'static str, v: f64, expected: &'static str) -> Result<(), ControlError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(ControlError::InvalidSetting { field, value: v, expected }) }
}

impl Detector {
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
            Detector::Change { memory_angle, threshold } => {
                positive("switching.detector.memory_angle", memory_angle, "an angle > 0 rad")?;
                positive("switching.detector.threshold", threshold, "a torque > 0 N*m")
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

/// Ticks over which the stall test measures the arm's rate (0.25 s at 100 Hz).
pub const STALL_WINDOW: usize = 25;

/// What a detector reads each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorInput {
    /// Measured θ (rad).
    pub theta: f64,
    /// τ̂ (N·m).
    pub tau_hat: f64,
    /// e = θ − θ_d (rad).
    pub error: f64,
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
}

/// (1 − c_d)·d0·θ̇ (N·m). With c_d < 1 (`law.damping_compensation`, for the velocity loop's stability) the
/// observer carries that share of the damping as a disturbance: in steady motion τ̂ holds about −(1 − c_d)·d0·θ̇,
/// and when an obstacle stops the arm the contact takes over the damping's torque while τ̂ stays where it was.
/// `change` adds it back, through the observer's own first-order lag (k_w), so that the stop shows at once and
/// the two terms change together while the arm speeds up or slows down.
pub fn uncompensated_damping(s: &crate::Settings, theta_dot: f64) -> f64 {
    (1.0 - s.law.damping_compensation) * s.model.identified.d * theta_dot
}

/// A detector's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectorState {
    /// The statistic: |τ̂| (threshold), S (cusum, N·m·s) or the stall's duration (s).
    pub statistic: f64,
    /// The input when the current stall began (MPa).
    u_start: Option<f64>,
    /// The `change` detector's baseline b (N·m), once started.
    baseline: Option<f64>,
    /// θ_d's last direction of motion (±1; 0 before it first moves).
    direction: f64,
    /// The uncompensated damping through the observer's lag (N·m), once started.
    damping: Option<f64>,
    /// The last θ and time steps (a ring of [`STALL_WINDOW`]), and how many are held.
    thetas: [(f64, f64); STALL_WINDOW],
    next: usize,
    held: usize,
}

impl DetectorState {
    /// Forgets the past (on entering tracking).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The contact torque the mode exits compare with Δ_th2 and Δ_th1: τ̂ less the `change` detector's frozen
    /// baseline (in compliance the arm is held, so no damping is to be added back), τ̂ itself for the others.
    pub fn contact_torque(&self, tau_hat: f64) -> f64 {
        tau_hat - self.baseline.unwrap_or(0.0)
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
            Detector::Change { memory_angle, .. } => {
                // One-sided: a contact resists the motion, so τ̂ − b rises against θ_d's direction (its last
                // one while θ_d holds); a release (the contact's torque gone) moves it the other way. Armed while
                // θ_d moves, and while it holds only with the arm behind it: after a release the arm overshoots
                // ahead of θ_d, and that is no contact. When θ_d reverses, b restarts at τ̂: the model error's
                // rate-dependent part (Δd·θ̇) changes sign with the motion, so the old baseline does not apply.
                let moving = i.theta_d_dot.abs() > 1e-6;
                if moving {
                    let d = i.theta_d_dot.signum();
                    if self.direction != 0.0 && d != self.direction {
                        self.baseline = None;
                    }
                    self.direction = d;
                }
                // τ̂ with the damping the law leaves to the observer added back through the observer's lag.
                let f = self.damping.get_or_insert(i.damping_torque);
                *f += (i.observer_gain * i.dt).min(1.0) * (i.damping_torque - *f);
                let tau = i.tau_hat + *f;
                let b = *self.baseline.get_or_insert(tau);
                let armed = moving || i.error * self.direction < 0.0;
                let against = if armed { -self.direction } else { 0.0 };
                self.statistic = (against * (tau - b)).max(0.0);
                self.baseline = Some(b + (i.theta_dot.abs() * i.dt / memory_angle).min(1.0) * (tau - b));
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
    /// Δ_th1 and `error_threshold` e_th.
    pub fn update(&mut self, d: &Detector, i: &DetectorInput, tau_threshold: f64, error_threshold: f64) -> bool {
        let (stat, armed) = self.observe(d, i, error_threshold);
        armed && stat >= Self::threshold(d, tau_threshold)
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
            theta_dot: 0.0,
            theta_d_dot: -0.02,
            u: 0.1,
            dt: 0.01,
            damping_torque: 0.0,
            observer_gain: 10.0,
        }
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
        let d = Detector::Change { memory_angle: 0.035, threshold: 0.03 };
        let mut s = DetectorState::default();
        // Moving at θ̇_d = θ̇ = −0.02 rad/s with a model-error offset of 0.2 N·m drifting at 0.01 N·m/s (against
        // the motion) for 30 s: the residual settles at ρ·Θ/|θ̇| = 0.01 × 0.035/0.02 = 0.0175 N·m.
        let moving = |k: usize| DetectorInput { theta_dot: -0.02, ..input(0.2 + 0.01 * 0.01 * k as f64, 0.0) };
        assert!((0..3000).all(|k| !s.update(&d, &moving(k), 0.1, 0.0)));
        assert!((s.statistic - 0.0175).abs() < 1e-4, "residual {}", s.statistic);
        // A stall (θ̇ = 0) against an obstacle whose torque rises at 0.1 N·m/s: b holds, r = 0.0175 + 0.1·t
        // reaches 0.03 after 0.125 s: on the 13th tick, not the 12th.
        let base = 0.2 + 0.01 * 0.01 * 3000.0;
        let stalled = |k: usize| DetectorInput { theta_dot: 0.0, ..input(base + 0.1 * 0.01 * k as f64, 0.0) };
        let n = (1..1000).find(|&k| s.update(&d, &stalled(k), 0.1, 0.0)).unwrap();
        assert!((12..=13).contains(&n), "fired on tick {n}");
        // A release (τ̂ falling, with the motion) is not a contact.
        let mut s = DetectorState::default();
        let release = |k: usize| DetectorInput { theta_dot: -0.02, ..input(0.3 - 0.01 * k as f64, 0.0) };
        assert!((0..30).all(|k| !s.update(&d, &release(k), 0.1, 0.0)));
        // Outside tracking the baseline is frozen: the contact torque is τ̂ less it.
        assert!((s.contact_torque(0.25) - (0.25 - s.baseline.unwrap())).abs() < 1e-15);
        // θ_d reversing: the rate-dependent model error flips (here τ̂ steps by −0.06 N·m, which against the new,
        // positive motion would read as a contact); the baseline restarts there, so nothing fires.
        let mut s = DetectorState::default();
        let before = DetectorInput { theta_dot: -0.02, ..input(0.2, 0.0) };
        assert!((0..100).all(|_| !s.update(&d, &before, 0.1, 0.0)));
        let after = DetectorInput { theta_dot: 0.02, theta_d_dot: 0.02, ..input(0.14, 0.0) };
        assert!((0..100).all(|_| !s.update(&d, &after, 0.1, 0.0)), "statistic {}", s.statistic);
        assert!(Detector::Change { memory_angle: 0.0, threshold: 0.1 }.validate().is_err());
    }

    #[test]
    fn change_sees_a_stop_that_tau_hat_alone_hides() {
        // Moving at −0.02 rad/s, the observer carries the damping the law leaves to it: τ̂ = 0.2 − (−0.03) with the
        // damping torque −0.03 N·m. An obstacle stops the arm and takes over that torque: τ̂ stays at 0.23 while
        // the damping term goes to 0. τ̂ alone shows nothing; τ̃ = τ̂ + damping (through the observer's lag,
        // k_w = 10/s) rises by 0.03 N·m against the motion: past 0.02 N·m after −ln(1/3)/10 = 0.11 s.
        let d = Detector::Change { memory_angle: 0.035, threshold: 0.02 };
        let mut s = DetectorState::default();
        let moving = DetectorInput { theta_dot: -0.02, damping_torque: -0.03, ..input(0.23, 0.0) };
        assert!((0..500).all(|_| !s.update(&d, &moving, 0.1, 0.0)));
        let stopped = DetectorInput { theta_dot: 0.0, damping_torque: 0.0, ..input(0.23, 0.0) };
        let n = (1..100).find(|_| s.update(&d, &stopped, 0.1, 0.0)).expect("the stop is seen");
        assert!((11..=12).contains(&n), "fired on tick {n}");
        // Without the damping added back the same stop is invisible.
        let mut s = DetectorState::default();
        let blind = |v: f64| DetectorInput { theta_dot: v, damping_torque: 0.0, ..input(0.23, 0.0) };
        assert!((0..500).all(|_| !s.update(&d, &blind(-0.02), 0.1, 0.0)));
        assert!((0..500).all(|_| !s.update(&d, &blind(0.0), 0.1, 0.0)));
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
