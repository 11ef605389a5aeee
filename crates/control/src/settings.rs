//! Controller settings (SPEC §4–6): serde structs with defaults, units on every field, `validate()`.
//!
//! Defaults are our controllers' (the paper's law with the paper's signs, the applied-input observer,
//! thresholds derived from the torque budget). The authors' quirks are settings here, never defaults;
//! `settings/authors-0531.toml` collects those of the logged `0531` SMART runs.

use serde::{Deserialize, Serialize};
use softsmart_model::{Model, PressureLimits};

use crate::ControlError;

/// Switching function of the sliding-mode term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchingFunction {
    /// sign(σ) (eq. 7).
    Sign,
    /// sat(σ/μ): sign σ if |σ| > μ, else σ/μ (eq. 10).
    Sat,
}

/// Sign of the model feed-forward f in u_eq.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feedforward {
    /// u_eq = b⁻¹(−f − λė + θ̈_d − k_sf σ) with f = −M⁻¹(Cθ̇ + d0θ̇ + k0θ + G) (eq. 10).
    Paper,
    /// The authors' sign error (SPEC §5): f replaced by −f. Replays only.
    Flipped,
}

/// The sliding-mode law (eq. 6–10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LawSettings {
    /// Sliding-surface slope λ (1/s).
    pub lambda: f64,
    /// Linear reaching gain k_sf of eq. 10 (1/s); unused by the SMC of eq. 7.
    pub k_sf: f64,
    /// Switching gain η of eq. 10 (rad/s²); the SMC recomputes it from eq. 7 when `eta_bound.adaptive`.
    pub eta: f64,
    /// Boundary layer μ of sat (rad/s).
    pub mu: f64,
    /// sign or sat.
    pub switching: SwitchingFunction,
    /// Sign of the feed-forward.
    pub feedforward: Feedforward,
    /// The authors' extra division of u by α0 before allocation (SPEC §8). Replays only.
    pub divide_by_alpha: bool,
    /// Fraction c_d ∈ [0, 1] of the nominal damping d0·θ̇ that f cancels (dimensionless); the paper: 1.
    ///
    /// **Choice**, default 0.1. The plant is velocity-dominated (d/M ≈ 10³ s⁻¹), so u ≈ (c_d·d0·θ̇ + …)/α0
    /// closes a velocity loop of gain g = c_d·(α/α0)·(d0/d) through the plant: g > 1 is unstable. The paper's
    /// c_d = 1 is marginal on the nominal plant and unstable whenever d < d0·α/α0 (SPEC §5); c_d = 0.1 keeps
    /// g ≤ 0.77 over the paper's whole uncertainty box (α ≤ α0 + Δα, d ≥ d0 − Δd). The observer then carries
    /// the rest of the damping torque, (1 − c_d)·d0·θ̇ ≈ 0.014 N·m at 1°/s, far below the thresholds.
    pub damping_compensation: f64,
}

impl Default for LawSettings {
    fn default() -> Self {
        // Gains of the logged `0531` NDOB runs (SPEC §5): λ = 10, k_sf = 30, η = 40, sat with μ = 1 rad/s (the
        // replay of those logs fits μ = 1 rad/s; μ = 1° would give η/μ·dt ≈ 23 inside the layer: chattering).
        Self {
            lambda: 10.0,
            k_sf: 30.0,
            eta: 40.0,
            mu: 1.0,
            switching: SwitchingFunction::Sat,
            feedforward: Feedforward::Paper,
            divide_by_alpha: false,
            damping_compensation: 0.1,
        }
    }
}

/// The bound factor c of eq. 7.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundFactor {
    /// c = 1/(1 + α_m): the paper and the authors' code.
    Paper,
    /// c = 1/(1 − α_m): what the reaching condition needs for every gain error in [−α_m, α_m].
    Robust,
}

/// The SMC's η bound of eq. 7, recomputed every step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EtaBoundSettings {
    /// Recompute η from eq. 7 each step (else use `law.eta`).
    pub adaptive: bool,
    /// Bound factor c.
    pub factor: BoundFactor,
    /// Bound on the external torque τ_m (N·m); the logged SMC runs used 8.
    pub tau_m: f64,
    /// Margin ε (rad/s²).
    pub epsilon: f64,
}

impl Default for EtaBoundSettings {
    fn default() -> Self {
        Self { adaptive: true, factor: BoundFactor::Paper, tau_m: 8.0, epsilon: 0.0 }
    }
}

/// Which input the observer is fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverInput {
    /// The clamped command actually sent (our default: saturation cannot wind the estimate up).
    Applied,
    /// The computed, unclamped u (eq. 13 literally, as the authors ran it).
    Commanded,
    /// u from the measured pressures R(ψ)·p_meas.
    Measured,
}

/// The observer's equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverForm {
    /// ż = −k_w(λė − θ̈_a + f + b·u + Δ̂) (eq. 9 with the dynamics of eq. 6).
    General,
    /// ż = −k_w(−k_sf·σ + b(u_n + u_s) + Δ̂) (eq. 13; equal to `General` when u is not clamped).
    Eq13,
    /// ż = −k_w(b(u_n + u_s) + Δ̂): the `0531` version of the authors' code (SPEC §5). Replays only.
    #[serde(rename = "authors-0531")]
    Authors0531,
}

/// The nonlinear disturbance observer (eq. 8–9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverSettings {
    /// Observer gain k_w (1/s); Theorem 1 needs k_w > ½.
    pub k_w: f64,
    /// Which input the observer sees.
    pub input: ObserverInput,
    /// Which equation.
    pub form: ObserverForm,
    /// Observer updates per tick in tracking mode (the `0531` code stepped twice).
    pub updates_in_tracking: u32,
    /// With several updates per tick, recompute the law (and the command sent) from the updated Δ̂ before
    /// each repeated update, as calling the whole step twice does.
    pub recompute_law: bool,
}

impl Default for ObserverSettings {
    fn default() -> Self {
        Self {
            k_w: 10.0,
            input: ObserverInput::Applied,
            form: ObserverForm::General,
            updates_in_tracking: 1,
            recompute_law: false,
        }
    }
}

/// What compliance mode holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Latch {
    /// The current θ at entry (paper, and the `0531` runs).
    Theta,
    /// θ_d at entry (the later published code).
    ThetaD,
}

/// Which latched value recovery → compliance restores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Relatch {
    /// Latch anew at every entry into compliance.
    Current,
    /// Restore the value latched at the first tracking → compliance switch (the `0531` runs).
    First,
}

/// How recovery returns to θ_d.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum Recovery {
    /// θ_a ramps from θ at entry toward θ_d(t) at `rate` (rad/s), then follows θ_d (paper: 2°/s). With
    /// `arrival` > 0 it slows down as it nears θ_d, at the constant deceleration rate/arrival, so the arm arrives
    /// at rest instead of at `rate` (a regulator lag of 0.5–1 s turns an abrupt stop into an overshoot).
    Ramp {
        /// Ramp rate (rad/s).
        rate: f64,
        /// Time to slow down from `rate` to rest on arrival (s); 0, the default when omitted: the paper's ramp,
        /// at `rate` until it reaches θ_d.
        #[serde(default)]
        arrival: f64,
    },
    /// θ_a = θ − sign(θ − θ_d)·step, θ̇_a = θ̈_a = 0: the authors' "carrot" (`0531`, step 1°).
    Carrot {
        /// Carrot step (rad).
        step: f64,
    },
}

/// When the switch reads τ̂.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchTiming {
    /// Transitions use this tick's τ̂ before the control is computed (ours).
    Current,
    /// The `0531` code: compliance ↔ recovery compare the previous tick's τ̂; tracking → compliance
    /// uses τ̂ after the first of the tick's observer updates (SPEC §6).
    #[serde(rename = "authors-0531")]
    Authors0531,
}

/// SMART's three-mode switch (SPEC §6). Thresholds on τ̂ = M·Δ̂ (N·m) and on e = θ − θ_d (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwitchSettings {
    /// tracking → compliance when |τ̂| ≥ this (N·m) …
    pub tracking_to_compliance_tau: f64,
    /// … and |e| ≥ this (rad).
    pub tracking_to_compliance_error: f64,
    /// compliance → recovery when |τ̂| < this (N·m).
    pub compliance_to_recovery_tau: f64,
    /// recovery → compliance when |τ̂| > this (N·m).
    pub recovery_to_compliance_tau: f64,
    /// recovery → tracking when |e| < this (rad).
    pub recovery_to_tracking_error: f64,
    /// What compliance holds.
    pub latch: Latch,
    /// Which latched value a re-entry restores.
    pub relatch: Relatch,
    /// How recovery returns.
    pub recovery: Recovery,
    /// When τ̂ is read.
    pub timing: SwitchTiming,
    /// What detects a contact in tracking (the paper's threshold by default; `crate::detector`).
    pub detector: crate::detector::Detector,
}

/// Torque budget of SPEC §5: α0·|R1(ψ)|·(p_max − p_min) at the authors' rig (|R1| ≈ 0.9), N·m.
pub fn torque_budget(alpha: f64, r1: f64, limits: &PressureLimits) -> f64 {
    alpha * r1.abs() * (limits.p_max - limits.p_min)
}

impl Default for SwitchSettings {
    /// Thresholds derived from the torque budget (SPEC §5): all the torque chamber 1 has is
    /// B = α0·|R1|·(p_max − p_min) ≈ 1.2634 × 0.9 × 0.269 ≈ 0.306 N·m, so a real contact torque stays below B.
    /// Detection at Δ_th1 = B/3 ≈ 0.10 N·m: a third of everything the actuator can push with, reached in the
    /// simulated stiff-obstacle run 3.5 s after contact at a tip force of 1.1 N (B/2 is reached only as p1
    /// saturates, 4.7 s after contact, at 1.7 N: too late to spare a fragile obstacle). Release at
    /// Δ_th2 = B/6 ≈ 0.05 N·m (hysteresis), e_th = 1° as in the logged runs. Without contact τ̂ carries only the
    /// model error; the e_th gate keeps it from switching while the arm tracks. The paper's 0.5 N·m is above
    /// B: with the paper's signs and the applied-input observer it never triggers.
    fn default() -> Self {
        let b = torque_budget(softsmart_model::paper::IDENTIFIED.alpha, 0.9, &PressureLimits::default());
        Self {
            tracking_to_compliance_tau: b / 3.0,
            tracking_to_compliance_error: 1f64.to_radians(),
            compliance_to_recovery_tau: b / 6.0,
            recovery_to_compliance_tau: b / 3.0,
            recovery_to_tracking_error: 1f64.to_radians(),
            latch: Latch::Theta,
            relatch: Relatch::Current,
            recovery: Recovery::Ramp { rate: 2f64.to_radians(), arrival: 1.0 },
            timing: SwitchTiming::Current,
            detector: crate::detector::Detector::change(0.034_906_585_039_886_59, 0.015),
        }
    }
}

impl SwitchSettings {
    /// The levels of |τ̂| itself that the switch compares τ̂ with, (Δ_th1, Δ_th2) in N·m: the paper's rule's. None for
    /// the other detectors: they read a statistic of τ̂ (`cusum`'s sum, `change`'s departure from its baseline, each
    /// released on its own level) or the arm's motion (`stall`), so a figure of τ̂ has no level of theirs to draw.
    pub fn tau_levels(&self) -> Option<(f64, f64)> {
        matches!(self.detector, crate::detector::Detector::Threshold)
            .then_some((self.tracking_to_compliance_tau, self.compliance_to_recovery_tau))
    }

    /// The paper's thresholds (section 3.3): Δ_th1 = 0.5 N·m; Δ_th2 and e_th are not given, so the
    /// `0531` values are used (0.3 N·m, 1°), with the paper's latch and ramp.
    pub fn paper() -> Self {
        Self {
            tracking_to_compliance_tau: softsmart_model::paper::DETECTION_THRESHOLD_NM,
            compliance_to_recovery_tau: 0.3,
            recovery_to_compliance_tau: softsmart_model::paper::DETECTION_THRESHOLD_NM,
            detector: crate::detector::Detector::Threshold,
            recovery: Recovery::Ramp { rate: 2f64.to_radians(), arrival: 0.0 },
            ..Self::default()
        }
    }

    /// The logged `0531` runs (SPEC §6): 0.5 / 0.3 / 0.3 N·m, e_th = 1°, latch current θ, restore the first
    /// latch, carrot recovery of 1°, the authors' timing.
    pub fn authors_0531() -> Self {
        Self {
            tracking_to_compliance_tau: 0.5,
            tracking_to_compliance_error: 1f64.to_radians(),
            compliance_to_recovery_tau: 0.3,
            recovery_to_compliance_tau: 0.3,
            recovery_to_tracking_error: 1f64.to_radians(),
            latch: Latch::Theta,
            relatch: Relatch::First,
            recovery: Recovery::Carrot { step: 1f64.to_radians() },
            timing: SwitchTiming::Authors0531,
            detector: crate::detector::Detector::Threshold,
        }
    }

    /// The later published code (SPEC §6): 1.0 / 0.5 / 0.3 N·m, e_th = 3°, latch θ_d, 2°/s ramp.
    pub fn authors_published() -> Self {
        Self {
            tracking_to_compliance_tau: 1.0,
            tracking_to_compliance_error: 3f64.to_radians(),
            compliance_to_recovery_tau: 0.5,
            recovery_to_compliance_tau: 0.3,
            recovery_to_tracking_error: 3f64.to_radians(),
            latch: Latch::ThetaD,
            relatch: Relatch::Current,
            recovery: Recovery::Ramp { rate: 2f64.to_radians(), arrival: 0.0 },
            timing: SwitchTiming::Current,
            detector: crate::detector::Detector::Threshold,
        }
    }
}

/// Velocity estimator from the motion-capture angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityKind {
    /// (θ_k − θ_{k−1}) / (t_k − t_{k−1}): the authors' raw difference.
    Raw,
    /// Steady-state Kalman filter of a constant-velocity model (an α-β filter), our default.
    AlphaBeta,
}

/// Velocity estimation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VelocitySettings {
    /// Which estimator.
    pub estimator: VelocityKind,
    /// Measurement noise σ_v of θ the filter is tuned for (rad).
    pub measurement_noise: f64,
    /// White-acceleration noise σ_a of the constant-velocity model (rad/s²).
    pub acceleration_noise: f64,
    /// Update period the gains are computed for (s): the control period; in [1 ms, 1 s].
    pub period: f64,
}

impl Default for VelocitySettings {
    /// Tuned for a capture noise σ_v = 2 mrad (ten times the 0.1–0.2 mrad of the logged holds: a degraded
    /// capture, where the raw difference is worst) and σ_a = 20 rad/s²: tracking index 1, α = 0.75, β = 0.5,
    /// which passes 2.4 times less noise to θ̇ than the raw difference. The price is lag on hard
    /// accelerations (a release reaches several hundred rad/s² for a few ticks).
    fn default() -> Self {
        Self { estimator: VelocityKind::AlphaBeta, measurement_noise: 2e-3, acceleration_noise: 20.0, period: 0.01 }
    }
}

/// All settings of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// The controller's nominal model (SPEC §1–3).
    pub model: Model,
    /// Pressure limits and the smallest usable lever.
    pub limits: PressureLimits,
    /// The sliding-mode law.
    pub law: LawSettings,
    /// The SMC's η bound (eq. 7).
    pub eta_bound: EtaBoundSettings,
    /// The observer.
    pub observer: ObserverSettings,
    /// SMART's switch.
    pub switching: SwitchSettings,
    /// Velocity estimation.
    pub velocity: VelocitySettings,
    /// Nominal control period (s), used for the first step and to bound a stalled clock; in [1 ms, 1 s]
    /// ([`Settings::MIN_PERIOD`], [`Settings::MAX_PERIOD`]).
    pub period: f64,
}

fn positive(field: &'static str, v: f64, expected: &'static str) -> Result<(), ControlError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(ControlError::InvalidSetting { field, value: v, expected }) }
}

fn non_negative(field: &'static str, v: f64, expected: &'static str) -> Result<(), ControlError> {
    if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(ControlError::InvalidSetting { field, value: v, expected }) }
}

impl Settings {
    /// A period of 10 ms (100 Hz) unless set.
    pub const DEFAULT_PERIOD: f64 = 0.01;
    /// The shortest control period accepted (s): 1 kHz.
    pub const MIN_PERIOD: f64 = 1e-3;
    /// The longest control period accepted (s): 1 Hz.
    pub const MAX_PERIOD: f64 = 1.0;

    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ControlError> {
        self.model.validate()?;
        self.limits.validate()?;
        let l = &self.law;
        positive("law.lambda", l.lambda, "a slope > 0 1/s")?;
        non_negative("law.k_sf", l.k_sf, "a gain >= 0 1/s")?;
        non_negative("law.eta", l.eta, "a gain >= 0 rad/s^2")?;
        positive("law.mu", l.mu, "a boundary layer > 0 rad/s")?;
        if !(0.0..=1.0).contains(&l.damping_compensation) {
            return Err(ControlError::InvalidSetting {
                field: "law.damping_compensation",
                value: l.damping_compensation,
                expected: "a fraction in [0, 1]",
            });
        }
        let e = &self.eta_bound;
        non_negative("eta_bound.tau_m", e.tau_m, "a torque bound >= 0 N*m")?;
        non_negative("eta_bound.epsilon", e.epsilon, "a margin >= 0 rad/s^2")?;
        if e.factor == BoundFactor::Robust && self.model.identified.alpha_relative_bound() >= 1.0 {
            return Err(ControlError::InvalidSetting {
                field: "eta_bound.factor",
                value: self.model.identified.alpha_relative_bound(),
                expected: "a relative gain bound alpha_bound/alpha below 1 for the robust factor 1/(1 - alpha_m)",
            });
        }
        positive("observer.k_w", self.observer.k_w, "a gain > 0 1/s")?;
        if !(1..=8).contains(&self.observer.updates_in_tracking) {
            return Err(ControlError::InvalidSetting {
                field: "observer.updates_in_tracking",
                value: self.observer.updates_in_tracking as f64,
                expected: "1 to 8 updates per tick",
            });
        }
        let s = &self.switching;
        non_negative("switching.tracking_to_compliance_tau", s.tracking_to_compliance_tau, "a torque >= 0 N*m")?;
        non_negative("switching.tracking_to_compliance_error", s.tracking_to_compliance_error, "an angle >= 0 rad")?;
        non_negative("switching.compliance_to_recovery_tau", s.compliance_to_recovery_tau, "a torque >= 0 N*m")?;
        non_negative("switching.recovery_to_compliance_tau", s.recovery_to_compliance_tau, "a torque >= 0 N*m")?;
        non_negative("switching.recovery_to_tracking_error", s.recovery_to_tracking_error, "an angle >= 0 rad")?;
        match s.recovery {
            Recovery::Ramp { rate, arrival } => {
                positive("switching.recovery.rate", rate, "a ramp rate > 0 rad/s")?;
                non_negative("switching.recovery.arrival", arrival, "a time >= 0 s")?
            }
            Recovery::Carrot { step } => positive("switching.recovery.step", step, "a carrot step > 0 rad")?,
        }
        s.detector.validate()?;
        // `change` with `discount = "trials"` needs the trials' spread in the model file.
        crate::detector::Discounts::of(&self.model.identified, s.detector.discount())?;
        if s.timing == SwitchTiming::Authors0531 && s.detector != crate::detector::Detector::Threshold {
            return Err(ControlError::InvalidSetting {
                field: "switching.detector",
                value: f64::NAN,
                expected: "the threshold detector with timing = \"authors-0531\" (the authors' code had no other)",
            });
        }
        let v = &self.velocity;
        positive("velocity.measurement_noise", v.measurement_noise, "a noise level > 0 rad")?;
        positive("velocity.acceleration_noise", v.acceleration_noise, "a noise level > 0 rad/s^2")?;
        // A period the rig's and the simulator's loops can run: every tick is recorded, so a 1-ns period asked the
        // simulator for 7·10^10 rows of a 70-s trial and aborted on the allocation.
        let period_in_range = |field: &'static str, v: f64| {
            if (Self::MIN_PERIOD..=Self::MAX_PERIOD).contains(&v) {
                Ok(())
            } else {
                Err(ControlError::InvalidSetting {
                    field,
                    value: v,
                    expected: "a period in [0.001, 1] s (1 kHz to 1 Hz)",
                })
            }
        };
        period_in_range("velocity.period", v.period)?;
        period_in_range("period", self.period)?;
        // The observer's update is explicit Euler on ż = −k_w·z + …: z is multiplied by 1 − k_w·dt each update, so
        // it diverges once k_w·dt ≥ 2 (at 10 ms: 199 1/s keeps |τ̂| small on the free run,
        // `crates/sim/tests/scenarios.rs`; 210 took it past 10^287 before this check).
        if self.observer.k_w * self.period >= 2.0 {
            return Err(ControlError::InvalidSetting {
                field: "observer.k_w",
                value: self.observer.k_w,
                expected: "a gain below 2/period (1/s): the observer's explicit update diverges for k_w*period >= 2",
            });
        }
        self.check_sampled_loop(0.0)
    }

    /// The sampled loop's bound on the law's linear gains, for a law whose reaching term is −k·σ (k = k_sf for
    /// eq. 10's SMC+NDOB and SMART, 0 for the SMC of eq. 7, which [`Self::validate`] checks for every law).
    ///
    /// With the model cancelling exactly and the command held over a period T, the error obeys ë = −λė − kσ − (the
    /// switching term, bounded by η, left out) between ticks. Sampled, in (e, T·ė), its characteristic polynomial is
    /// z² − (2 − a − b − ab/2)·z + (1 − a − b + ab/2) with a = λT, b = kT, and by Jury's test it is stable iff
    /// a + b < 2 (`crates/control/tests/sampled_loop.rs` integrates the held loop and finds the edge there).
    /// Beyond it the error grows every tick until the pressures clamp. The estimator's and the regulators' lags
    /// lower the real limit; on the nominal plant no gain beyond it works.
    pub fn check_sampled_loop(&self, k_sf: f64) -> Result<(), ControlError> {
        let l = &self.law;
        if l.lambda * self.period >= 2.0 {
            return Err(ControlError::InvalidSetting {
                field: "law.lambda",
                value: l.lambda,
                expected: "a slope below 2/period (1/s): the sampled loop diverges for lambda*period >= 2",
            });
        }
        if (l.lambda + k_sf) * self.period >= 2.0 {
            return Err(ControlError::InvalidSetting {
                field: "law.k_sf",
                value: k_sf,
                expected: "a gain below 2/period - lambda (1/s): the sampled loop of eq. 10 diverges for \
                           (lambda + k_sf)*period >= 2",
            });
        }
        Ok(())
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            model: Model::default(),
            limits: PressureLimits::default(),
            law: LawSettings::default(),
            eta_bound: EtaBoundSettings::default(),
            observer: ObserverSettings::default(),
            switching: SwitchSettings::default(),
            velocity: VelocitySettings::default(),
            period: Self::DEFAULT_PERIOD,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip_through_toml() {
        let s = Settings::default();
        s.validate().unwrap();
        let text = toml::to_string(&s).unwrap();
        let back: Settings = toml::from_str(&text).unwrap();
        assert_eq!(back, s);
        // An empty file is our defaults.
        assert_eq!(toml::from_str::<Settings>("").unwrap(), s);
    }

    /// Only the paper's rule compares |τ̂| itself with Δ_th1 and Δ_th2, so only it has levels to draw on τ̂.
    #[test]
    fn only_the_papers_rule_has_levels_of_tau_hat() {
        let paper = SwitchSettings::paper();
        assert_eq!(paper.tau_levels(), Some((paper.tracking_to_compliance_tau, paper.compliance_to_recovery_tau)));
        assert_eq!(SwitchSettings::default().tau_levels(), None, "the default `change`");
        let cusum = crate::detector::Detector::Cusum { drift: 0.05, threshold: 0.1 };
        assert_eq!(SwitchSettings { detector: cusum, ..paper }.tau_levels(), None);
    }

    #[test]
    fn unknown_fields_and_bad_values_are_refused_with_their_name() {
        let e = toml::from_str::<Settings>("[law]\nlambdaa = 3.0\n").unwrap_err().to_string();
        assert!(e.contains("lambdaa"), "{e}");
        let s: Settings = toml::from_str("[observer]\nk_w = -1.0\n").unwrap();
        match s.validate() {
            Err(ControlError::InvalidSetting { field, .. }) => assert_eq!(field, "observer.k_w"),
            other => panic!("{other:?}"),
        }
        let s: Settings = toml::from_str("[switching]\nrecovery = { kind = \"ramp\", rate = 0.0 }\n").unwrap();
        assert!(matches!(s.validate(), Err(ControlError::InvalidSetting { field: "switching.recovery.rate", .. })));
        let s: Settings = toml::from_str("[law]\ndamping_compensation = 1.5\n").unwrap();
        assert!(s.validate().is_err());
        // `discount = "trials"` needs the trials' spread, which the paper's model (the default) has none of.
        let text =
            "[switching.detector]\nkind = \"change\"\nmemory_angle = 0.035\nthreshold = 0.015\ndiscount = \"trials\"\n";
        let mut s: Settings = toml::from_str(text).unwrap();
        assert!(s.model.identified.trial_spread.is_none());
        assert!(matches!(s.validate(), Err(ControlError::InvalidSetting { field: "switching.detector.discount", .. })));
        s.model.identified.trial_spread =
            softsmart_model::TrialSpread::of(&[[0.5, 1.0, 1.5], [0.6, 1.4, 2.0], [0.7, 1.1, 2.6], [0.55, 1.3, 1.9]]);
        s.validate().unwrap();
        // The control and velocity periods within [1 ms, 1 s]: the ends pass, beyond them each is named.
        for (text, field) in [
            ("period = 1e-9\n", "period"),
            ("period = 2.0\n", "period"),
            ("[velocity]\nperiod = 0.0\n", "velocity.period"),
        ] {
            let s: Settings = toml::from_str(text).unwrap();
            assert!(matches!(s.validate(), Err(ControlError::InvalidSetting { field: f, .. }) if f == field), "{text}");
        }
        let ends = Settings { period: Settings::MIN_PERIOD, ..Settings::default() };
        ends.validate().unwrap();
        // At 1 s the observer's default k_w = 10 breaks k_w·period < 2, and the default λ = 10 breaks λ·period < 2;
        // with k_w = 1.5 and λ = 1.5 the period's end passes.
        let slow = Settings { period: Settings::MAX_PERIOD, ..Settings::default() };
        let slow = Settings { observer: ObserverSettings { k_w: 1.5, ..slow.observer }, ..slow };
        assert!(matches!(slow.validate(), Err(ControlError::InvalidSetting { field: "law.lambda", .. })));
        let slow = Settings { law: LawSettings { lambda: 1.5, ..slow.law }, ..slow };
        slow.validate().unwrap();
    }

    #[test]
    fn default_thresholds_come_from_the_torque_budget() {
        let b = torque_budget(softsmart_model::paper::IDENTIFIED.alpha, 0.9, &PressureLimits::default());
        assert!((b - 0.306).abs() < 0.001, "budget {b}");
        let d = SwitchSettings::default();
        assert!((d.tracking_to_compliance_tau - b / 3.0).abs() < 1e-12);
        assert!(d.compliance_to_recovery_tau < d.tracking_to_compliance_tau);
        assert!(SwitchSettings::paper().tracking_to_compliance_tau > b, "the paper's 0.5 N·m is above the budget");
    }
}
