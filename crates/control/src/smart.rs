//! SMART: SMC+NDOB tracking an adjusted reference θ_a chosen by a three-mode switch (SPEC §6, Fig. 2).
//!
//! Transitions (e against the original θ_d, τ̂ = M·Δ̂):
//! tracking → compliance when |τ̂| ≥ Δ_th1 and |e| ≥ e_th; compliance → recovery when |τ̂| < Δ_th2;
//! recovery → compliance when |τ̂| > Δ_th1 (its own threshold); recovery → tracking when |e| < e_th.
//! z is not reset on a switch.

use crate::detector::{DetectorInput, DetectorState, Discounts};
use crate::law::{Front, allocate};
use crate::ndob::{Observer, input_torque, telemetry};
use crate::settings::{Latch, Recovery, Relatch, SwitchTiming};
use crate::{ControlError, Controller, Measurement, Mode, Output, RefSample, Settings};

/// The SMART controller.
#[derive(Debug, Clone)]
pub struct Smart {
    settings: Settings,
    front: Front,
    observer: Observer,
    mode: Mode,
    /// Angle held in compliance (rad).
    latched: f64,
    /// The first latched angle of the run (rad), for `Relatch::First`.
    first_latch: Option<f64>,
    /// Ramp position in recovery (rad) and whether it has reached θ_d.
    ramp: f64,
    ramp_reached: bool,
    /// The recovery ramp's speed (rad/s): it starts from rest and speeds up at rate/arrival when `arrival` > 0.
    ramp_speed: f64,
    /// τ̂ at the end of the previous tick (N·m), for the authors' timing.
    tau_prev: f64,
    /// Number of mode changes so far.
    switches: u64,
    /// The contact detector's state (tracking only).
    det: DetectorState,
    /// What the detector discounts as the model's error, from the settings' model (computed once).
    discounts: Discounts,
    /// The input u of the previous tick (MPa), for the kinematic detector.
    u_prev: f64,
    /// The previous tick's input torque M·b·u_in (N·m), for the `change` detector.
    input_torque_prev: f64,
    /// The previous tick's chamber-1 command was clamped up to p_min.
    floor_prev: bool,
}

impl Smart {
    /// From validated settings.
    pub fn new(settings: &Settings) -> Result<Self, ControlError> {
        settings.validate()?;
        settings.check_sampled_loop(settings.law.k_sf)?;
        Ok(Self {
            settings: *settings,
            front: Front::new(settings),
            observer: Observer::default(),
            mode: Mode::Tracking,
            latched: 0.0,
            first_latch: None,
            ramp: 0.0,
            ramp_reached: false,
            ramp_speed: 0.0,
            tau_prev: 0.0,
            switches: 0,
            det: DetectorState::default(),
            discounts: Discounts::of(&settings.model.identified, settings.switching.detector.discount())?,
            u_prev: 0.0,
            input_torque_prev: 0.0,
            floor_prev: false,
        })
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Mode changes so far.
    pub fn switches(&self) -> u64 {
        self.switches
    }

    fn enter(&mut self, mode: Mode, theta: f64, r: &RefSample) {
        let sw = self.settings.switching;
        match mode {
            Mode::Compliance => {
                let now = match sw.latch {
                    Latch::Theta => theta,
                    Latch::ThetaD => r.theta,
                };
                self.latched = match (sw.relatch, self.first_latch) {
                    (Relatch::First, Some(first)) => first,
                    _ => now,
                };
                self.first_latch.get_or_insert(now);
            }
            Mode::Recovery => {
                self.ramp = theta;
                self.ramp_reached = false;
                self.ramp_speed = 0.0;
                // A detector with a baseline watches recovery afresh (`crate::detector::rearms_in_recovery`).
                if crate::detector::rearms_in_recovery(&sw.detector) {
                    self.det.reset();
                }
            }
            Mode::Tracking => self.det.restart(),
        }
        if mode != self.mode {
            self.switches += 1;
        }
        self.mode = mode;
    }

    /// Advances the recovery ramp toward θ_d by one tick (`rate·dt`); called once per tick, and not on the
    /// tick recovery is entered (the ramp then starts at the measured θ). With `arrival` > 0 the ramp closes on
    /// θ_d at its speed relative to θ_d, so it also arrives at a θ_d that moves.
    fn advance_ramp(&mut self, r: &RefSample, dt: f64) {
        if let (Mode::Recovery, Recovery::Ramp { rate, arrival }) = (self.mode, self.settings.switching.recovery)
            && !self.ramp_reached
        {
            let gap = r.theta - self.ramp;
            let v = ramp_speed(rate, arrival, gap, self.ramp_speed, dt);
            self.ramp_speed = v;
            let carried = if arrival > 0.0 { r.theta_dot } else { 0.0 };
            if gap.abs() <= (v + carried.abs()) * dt {
                self.ramp_reached = true;
            } else {
                self.ramp += (carried + v * gap.signum()) * dt;
            }
        }
    }

    /// θ_a and its derivatives for the current mode (SPEC §6). Pure: it may be called more than once a tick.
    fn target(&self, theta: f64, r: &RefSample) -> RefSample {
        match self.mode {
            Mode::Tracking => *r,
            Mode::Compliance => RefSample { theta: self.latched, theta_dot: 0.0, theta_ddot: 0.0 },
            Mode::Recovery => match self.settings.switching.recovery {
                Recovery::Carrot { step } => {
                    let dir = if theta > r.theta { 1.0 } else { -1.0 };
                    RefSample { theta: theta - dir * step, theta_dot: 0.0, theta_ddot: 0.0 }
                }
                Recovery::Ramp { rate, arrival } => {
                    if self.ramp_reached {
                        *r
                    } else {
                        let gap = r.theta - self.ramp;
                        let (v, carried) = if arrival > 0.0 { (self.ramp_speed, r.theta_dot) } else { (rate, 0.0) };
                        RefSample { theta: self.ramp, theta_dot: carried + v * gap.signum(), theta_ddot: 0.0 }
                    }
                }
            },
        }
    }
}

impl Controller for Smart {
    fn step(&mut self, m: &Measurement, r: &RefSample) -> Result<Output, ControlError> {
        // The settings are read in place, not copied (416 bytes a tick was 3 % of a simulated trial).
        let sw = self.settings.switching;
        let k = self.front.begin(&self.settings, m)?;
        let inertia = k.dynamics.inertia;
        let e = m.theta - r.theta;
        let start_mode = self.mode;

        // The ramp moves once per tick, before the transitions (a transition into recovery restarts it).
        self.advance_ramp(r, k.dt);
        // Transitions decided before the law.
        match sw.timing {
            SwitchTiming::Current => {
                let a = self.target(m.theta, r);
                let tau = inertia * self.observer.law(&self.settings, &k, m.theta, &a).disturbance_estimate;
                // In tracking the detector decides; the other transitions are the rule of SPEC §6, except that a
                // detector with a baseline also decides recovery → compliance and sets the release level
                // (`crate::detector`). It reads θ_d's rate, in recovery the rate of the ramp θ_a returns along.
                let inp = DetectorInput {
                    theta: m.theta,
                    tau_hat: tau,
                    // Against the target the arm follows: θ_a, the ramp in recovery.
                    error: m.theta - a.theta,
                    reference: Some(r.theta),
                    theta_dot: k.theta_dot,
                    theta_d_dot: if self.mode == Mode::Recovery { a.theta_dot } else { r.theta_dot },
                    u: self.u_prev,
                    dt: k.dt,
                    input_torque: self.input_torque_prev,
                    input_at_floor: self.floor_prev,
                    ..DetectorInput::default()
                }
                .with_settings(&self.settings, self.discounts);
                let th = (sw.tracking_to_compliance_tau, sw.tracking_to_compliance_error);
                let rearms = crate::detector::rearms_in_recovery(&sw.detector);
                let next = match self.mode {
                    Mode::Tracking => {
                        if self.det.update(&sw.detector, &inp, th.0, th.1) {
                            Mode::Compliance
                        } else {
                            Mode::Tracking
                        }
                    }
                    Mode::Recovery if rearms => {
                        if self.det.update(&sw.detector, &inp, th.0, th.1) {
                            Mode::Compliance
                        } else {
                            // A ramp that slows on arrival hands over to tracking once it has arrived (θ_a is θ_d
                            // from then on, so recovery is over), not on the error: that is small also while a
                            // released arm springs through θ_d, and may stay above e_rt where the arm cannot
                            // follow θ_d at all (its chamber at p_min).
                            if matches!(sw.recovery, Recovery::Ramp { arrival, .. } if arrival > 0.0) {
                                if self.ramp_reached { Mode::Tracking } else { Mode::Recovery }
                            } else {
                                next_mode(&sw, Mode::Recovery, 0.0, e, false)
                            }
                        }
                    }
                    Mode::Compliance if rearms => {
                        let release = crate::detector::release_level(&sw.detector, sw.compliance_to_recovery_tau);
                        if self.det.released(&inp, release) { Mode::Recovery } else { Mode::Compliance }
                    }
                    // The other detectors: the rule of SPEC §6 on τ̂.
                    mode => next_mode(&sw, mode, tau, e, false),
                };
                if next != self.mode {
                    self.enter(next, m.theta, r);
                }
            }
            SwitchTiming::Authors0531 => {
                // compliance ↔ recovery on the previous tick's τ̂; tracking → compliance after the first update.
                let next = next_mode(&sw, self.mode, self.tau_prev, e, false);
                if next != self.mode {
                    self.enter(next, m.theta, r);
                }
            }
        }
        let a = self.target(m.theta, r);
        let mut law = self.observer.law(&self.settings, &k, m.theta, &a);
        let mut alloc = allocate(&self.settings, law.u, m)?;

        let updates = if self.mode == Mode::Tracking { self.settings.observer.updates_in_tracking } else { 1 };
        let mut theta_a = a.theta;
        for i in 0..updates {
            if i > 0 && self.settings.observer.recompute_law {
                law = self.observer.law(&self.settings, &k, m.theta, &a);
                alloc = allocate(&self.settings, law.u, m)?;
            }
            self.observer.update(&self.settings, &k, &law, &alloc);
            if i == 0 && sw.timing == SwitchTiming::Authors0531 && start_mode == Mode::Tracking {
                let tau1 = inertia * self.observer.disturbance_estimate(&self.settings, law.sigma);
                if tau1.abs() >= sw.tracking_to_compliance_tau && e.abs() >= sw.tracking_to_compliance_error {
                    self.enter(Mode::Compliance, m.theta, r);
                    theta_a = self.latched;
                }
            }
        }
        let tau_post = inertia * self.observer.disturbance_estimate(&self.settings, law.sigma);
        self.tau_prev = tau_post;
        self.u_prev = law.u;
        let mut t = telemetry(&k, &law, &alloc, e, tau_post, self.mode, theta_a);
        t.input_torque = input_torque(&self.settings, &k, &law, &alloc);
        self.input_torque_prev = t.input_torque;
        self.floor_prev = alloc.command.clamp == softsmart_model::allocation::Clamp::Low;
        t.detector_statistic = if start_mode == Mode::Tracking { self.det.statistic } else { 0.0 };
        Ok(Output { command: alloc.command, telemetry: t })
    }

    fn reset(&mut self) {
        *self = Smart::new(&self.settings).expect("settings were validated at construction");
    }
}

/// The recovery ramp's next speed (rad/s) from its speed `v` and its distance `gap` = θ_d − θ_a: `rate`, or with
/// `arrival` > 0 the lowest of `rate`, v sped up by rate/arrival over dt, and the speed from which that deceleration
/// stops it at θ_d, √(2·(rate/arrival)·|gap|): it starts and arrives at rest instead of stepping θ̇_a by `rate`.
pub(crate) fn ramp_speed(rate: f64, arrival: f64, gap: f64, v: f64, dt: f64) -> f64 {
    if arrival > 0.0 {
        let a = rate / arrival;
        rate.min(v + a * dt).min((2.0 * a * gap.abs()).sqrt())
    } else {
        rate
    }
}

/// The transition rule of SPEC §6 from `mode`, given |τ̂| and e = θ − θ_d. With `include_tracking` false,
/// tracking → compliance is left to the caller (the authors' timing decides it after the first update).
pub fn next_mode(sw: &crate::settings::SwitchSettings, mode: Mode, tau: f64, e: f64, include_tracking: bool) -> Mode {
    match mode {
        Mode::Tracking
            if include_tracking
                && tau.abs() >= sw.tracking_to_compliance_tau
                && e.abs() >= sw.tracking_to_compliance_error =>
        {
            Mode::Compliance
        }
        Mode::Compliance if tau.abs() < sw.compliance_to_recovery_tau => Mode::Recovery,
        Mode::Recovery if tau.abs() > sw.recovery_to_compliance_tau => Mode::Compliance,
        Mode::Recovery if e.abs() < sw.recovery_to_tracking_error => Mode::Tracking,
        m => m,
    }
}
