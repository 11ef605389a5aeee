//! SMC, SMC+NDOB and SMART for the segment bending in any direction (issue 13, item 3), in q = (θx, θy)
//! (`softsmart_model::segment`). The planar controllers stay as they are: they are the paper's.
//!
//! - The law is eq. 10 with a vector sliding surface σ = ė + λe (e = q − q_a): the generalised force
//!   τ = M̂·(−f̂ − λė + q̈_a − k_sf·σ − η·σ/max(|σ|, μ) − Δ̂) (the saturation radial, so the law has no preferred
//!   direction), allocated to the three chambers by `softsmart_model::allocate_segment` (its null direction by
//!   `null`). f̂ and M̂ are the nominal model's at the measured q and the estimated q̇, with the share c_d of the
//!   damping cancelled as in the planar law.
//! - The observer is eq. 9 per component: Δ̂ = z + k_w·σ, ż = −k_w·(λė − q̈_a + f̂ + M̂⁻¹·α·A·p_applied + Δ̂), so
//!   d/dt Δ̂ = k_w·(Δ − Δ̂); τ̂ = M̂·Δ̂ is the estimated generalised disturbance (N·m).
//! - SMART's detector is the planar `change` detector (`crate::detector`) made vectorial: the baseline b follows
//!   τ̃ = τ̂ + (1 − c_d)·d·q̇ (the damping the law leaves to the observer) by the path of a 2-D play operator of
//!   half-width [`crate::detector::CHANGE_PLAY`] over the memory angle Θ; the statistic is (τ̃ − b) against the
//!   target's direction of motion û (its last one while the target holds, as the planar detector reads θ_d's),
//!   less what |Δd| explains of the change of the target's velocity and of the
//!   arm's slowing back from a speed in excess of its target's (after catching up with it), and of a fall of the
//!   known force along û (`known_share`), and the share α_m of the input's growth along û (less where the
//!   baseline's history bounds the actuator's error below it: `VectorChange::alpha_share`), armed while the arm
//!   is behind its target and 3/k_w after each start. As in the planar detector, b follows τ̃ after a transient
//!   (for 3/k_w, longer after a faster one: `settling_time`) and while the arm is ahead of its target; it also
//!   turns with the bending direction. At detection the contact direction n is that of the rise of τ̃ − b since
//!   the statistic last stood below half the threshold (its average there over `ONSET_AVERAGE`), summed over the
//!   ticks since it passed half the threshold, less the damping error's share of the arm's slowing across its
//!   bend (`tangential_damping_change`): the generalised force the contact puts on the arm. Compliance latches
//!   the 2-D pose.
//!   Once the observer has settled on it (3/k_w), it releases when (τ̃ − b)·n falls below half the threshold or
//!   to half its largest value since, or when the arm moves ahead of the pose it settled at along û by more than
//!   twice the play, as the planar release does. Recovery ramps from the pose toward q_d at `recovery.rate`,
//!   closing on a moving q_d as the planar ramp, and hands over to tracking on arrival.

use serde::{Deserialize, Serialize};
use softsmart_model::segment_dynamics::mul2;
use softsmart_model::{AllocationStatus, NullCriterion, allocate_segment, pressure_force};

use crate::detector::{CHANGE_PLAY, Detector};
use crate::excitation::{Multisine, MultisineSignal};
use crate::settings::{ObserverInput, Recovery};
use crate::task::{Pose, ReferenceOrigin, TaskSettings};
use crate::{ControlError, ControllerKind, Mode, Settings, VelocityEstimator};

/// q_d and its derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SegmentRefSample {
    /// q_d (rad).
    pub q: [f64; 2],
    /// q̇_d (rad/s).
    pub q_dot: [f64; 2],
    /// q̈_d (rad/s²).
    pub q_ddot: [f64; 2],
}

/// The 2-DOF references, from the first pose q₀ (the arm at rest when the run starts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum SegmentReferenceSpec {
    /// From q₀ to θ·d(ψ₀) over `approach` s (minimum jerk), then ψ sweeps at 2π/`period` rad/s, its rate rising
    /// from 0 over `ramp` s (minimum jerk).
    Circle {
        /// Bend θ of the circle (rad).
        theta: f64,
        /// Direction ψ₀ where the circle starts (rad).
        psi0: f64,
        /// Time for one turn (s); negative turns clockwise.
        period: f64,
        /// Duration of the approach (s).
        approach: f64,
        /// Duration of the sweep's speed-up (s).
        ramp: f64,
    },
    /// Hold q₀ until `start`, then to `to` along a straight line over `duration` s (minimum jerk), then hold.
    Reach {
        /// Target pose (rad).
        to: [f64; 2],
        /// Start (s).
        start: f64,
        /// Duration (s).
        duration: f64,
    },
}

/// Minimum jerk s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1] and its first two derivatives (per unit τ).
#[inline]
fn minimum_jerk(tau: f64) -> [f64; 3] {
    let t = tau.clamp(0.0, 1.0);
    if tau <= 0.0 || tau >= 1.0 {
        return [t, 0.0, 0.0];
    }
    let (t2, t3) = (t * t, t * t * t);
    [t3 * (10.0 - 15.0 * t + 6.0 * t2), 30.0 * t2 * (1.0 - t) * (1.0 - t), 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)]
}

impl SegmentReferenceSpec {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |field: &'static str, value: f64, expected: &'static str| {
            Err(ControlError::InvalidSetting { field, value, expected })
        };
        match *self {
            SegmentReferenceSpec::Circle { theta, psi0, period, approach, ramp } => {
                if !(theta.is_finite() && theta > 0.0 && theta < 1.5) {
                    return bad("reference.theta", theta, "a bend in (0, 1.5) rad");
                }
                if !psi0.is_finite() {
                    return bad("reference.psi0", psi0, "a finite angle (rad)");
                }
                if !(period.is_finite() && period.abs() >= 1.0) {
                    return bad("reference.period", period, "a period of at least 1 s (negative: clockwise)");
                }
                if !(approach.is_finite() && approach > 0.0) {
                    return bad("reference.approach", approach, "a duration > 0 s");
                }
                if !(ramp.is_finite() && ramp > 0.0) {
                    return bad("reference.ramp", ramp, "a duration > 0 s");
                }
            }
            SegmentReferenceSpec::Reach { to, start, duration } => {
                for v in to {
                    if !(v.is_finite() && v.abs() < 1.5) {
                        return bad("reference.to", v, "bend components within (-1.5, 1.5) rad");
                    }
                }
                if !(start.is_finite() && start >= 0.0) {
                    return bad("reference.start", start, "a time >= 0 s");
                }
                if !(duration.is_finite() && duration > 0.0) {
                    return bad("reference.duration", duration, "a duration > 0 s");
                }
            }
        }
        Ok(())
    }

    /// q_d at `t` (s) from the first pose `origin`.
    pub fn sample(&self, t: f64, origin: [f64; 2]) -> SegmentRefSample {
        let line = |from: [f64; 2], to: [f64; 2], t: f64, start: f64, duration: f64| {
            let [s, ds, dds] = minimum_jerk((t - start) / duration);
            let d = [to[0] - from[0], to[1] - from[1]];
            SegmentRefSample {
                q: [from[0] + s * d[0], from[1] + s * d[1]],
                q_dot: [ds * d[0] / duration, ds * d[1] / duration],
                q_ddot: [dds * d[0] / (duration * duration), dds * d[1] / (duration * duration)],
            }
        };
        match *self {
            SegmentReferenceSpec::Reach { to, start, duration } => line(origin, to, t, start, duration),
            SegmentReferenceSpec::Circle { theta, psi0, period, approach, ramp } => {
                let first = [theta * psi0.cos(), theta * psi0.sin()];
                if t < approach {
                    return line(origin, first, t, 0.0, approach);
                }
                // ψ̇ = ω·s(τ), ψ = ψ₀ + ω·∫s: ∫₀^τ s = 2.5τ⁴ − 3τ⁵ + τ⁶ (times the ramp's duration).
                let omega = core::f64::consts::TAU / period;
                let u = t - approach;
                let tau = (u / ramp).min(1.0);
                let [s, ds, _] = minimum_jerk(tau);
                let integral = ramp * tau.powi(4) * (2.5 - 3.0 * tau + tau * tau) + (u - ramp).max(0.0);
                let (psi, psi_dot, psi_ddot) = (psi0 + omega * integral, omega * s, omega * ds / ramp);
                let (sn, c) = psi.sin_cos();
                SegmentRefSample {
                    q: [theta * c, theta * sn],
                    q_dot: [-theta * sn * psi_dot, theta * c * psi_dot],
                    q_ddot: [
                        -theta * (c * psi_dot * psi_dot + sn * psi_ddot),
                        theta * (-sn * psi_dot * psi_dot + c * psi_ddot),
                    ],
                }
            }
        }
    }
}

/// What the 2-DOF controller is given each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentMeasurement {
    /// Time (s).
    pub t: f64,
    /// q (rad).
    pub q: [f64; 2],
    /// Measured p1, p2, p3 (MPa).
    pub pressures: [f64; 3],
}

/// Everything the 2-DOF controller computed this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SegmentTelemetry {
    /// Estimated q̇ (rad/s).
    pub q_dot: [f64; 2],
    /// σ (rad/s).
    pub sigma: [f64; 2],
    /// τ̂ = M̂·Δ̂ used by the law (N·m).
    pub tau_hat: [f64; 2],
    /// The tracked target q_a (rad).
    pub q_a: [f64; 2],
    /// Mode after this tick's transitions.
    pub mode: Mode,
    /// The detector's statistic (N·m; 0 outside tracking and for SMC, SMC+NDOB).
    pub statistic: f64,
    /// The contact direction estimated at the last detection (unit, generalised force on the arm).
    pub contact_direction: Option<[f64; 2]>,
    /// Whether the allocation saturated.
    pub saturated: bool,
}

/// An inner pressure loop on the measured chamber pressures (beyond the paper): with a first-order regulator of
/// time constant τ, the command c = p + (τ/T)·(p_des − p) closes the pressure on p_des with the time constant T.
/// Without it each chamber's pressure follows the force direction's turn at the regulator's own pace (0.9 s to fill on
/// the authors' rig), which the planar controllers, driving one chamber, never meet. τ as `softsmart fit-regulator`
/// finds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureLoop {
    /// The regulators' time constant while filling (s).
    pub tau_fill: f64,
    /// While venting (s).
    pub tau_vent: f64,
    /// The closed loop's time constant T (s).
    pub closing_time: f64,
}

impl PressureLoop {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (field, value) in [
            ("pressure_loop.tau_fill", self.tau_fill),
            ("pressure_loop.tau_vent", self.tau_vent),
            ("pressure_loop.closing_time", self.closing_time),
        ] {
            if !(value.is_finite() && value > 0.0 && value < 10.0) {
                return Err(ControlError::InvalidSetting { field, value, expected: "a time constant in (0, 10) s" });
            }
        }
        Ok(())
    }

    /// The command for the desired pressure `want` at the measured `p` (MPa), within [lo, hi].
    #[inline]
    pub fn command(&self, want: f64, p: f64, lo: f64, hi: f64) -> f64 {
        let tau = if want > p { self.tau_fill } else { self.tau_vent };
        (p + tau / self.closing_time * (want - p)).clamp(lo, hi)
    }
}

/// The bend below which the detector's baseline does not turn with the bending direction (rad): 2°, where
/// the direction is still well defined beside the capture's noise (3·10⁻⁴ rad at most, 1 % of it).
const MIN_TURN_BEND: f64 = 0.034_906_585_039_886_59;

/// The time constant over which τ̃ − b before a contact is averaged (s): five observer time constants at the
/// default k_w, long beside the capture noise's tick-to-tick scatter, short beside the 30-s circle over which the
/// baseline's lag turns.
const ONSET_AVERAGE: f64 = 0.5;

/// The 2-DOF detector's state (SMART).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct VectorChange {
    /// The play operator's point (rad) and the baseline b (N·m), once started.
    play: Option<[f64; 2]>,
    baseline: [f64; 2],
    /// The target's velocity, followed as b is (rad/s).
    velocity: [f64; 2],
    /// The arm's velocity through the observer's lag, followed as b is (rad/s).
    arm: [f64; 2],
    /// The chambers' generalised force α·A·p as the observer was fed it, followed as b is (N·m).
    input: [f64; 2],
    /// The known generalised force through the observer's lag ([`known_force`]), followed as b is (N·m).
    known: [f64; 2],
    /// Time since (re)start or the last transient (s).
    age: f64,
    /// The largest |q̇ − q̇_d| of the transient the detector is settling from (rad/s; 0 when settled).
    transient_peak: f64,
    /// The target's last direction of motion (unit; 0 before it first moves since the (re)start): while the
    /// target holds, the statistic is read against it, as the planar detector reads θ_d's last direction.
    motion: [f64; 2],
    /// Over the path, with a memory of [`RATIO_MEMORY`] memory angles: the baseline's rise against the motion
    /// (N·m), its input's growth along it (N·m), and the change of the arm's speed along it (rad/s, summed in
    /// magnitude). With the damping error's share bounded by d times the last, they bound the share of the input's
    /// growth that τ̃ has shown in free motion ([`VectorChange::alpha_share`]).
    ratio: [f64; 3],
    /// Whether the change, less every discount but the α share's, stood at half the threshold or above at the
    /// last tick: the motion then may be a contact's onset, and the sums of [`VectorChange::alpha_share`] are free
    /// motion's only, so they wait. (With the α share's own discount in, a contact building slowly lowered the
    /// statistic through the share it raised, and the sums went on reading it: a soft wall pressed by a strong
    /// actuator was missed.)
    suspect: bool,
}

/// The memory of [`VectorChange::alpha_share`]'s sums, in memory angles.
const RATIO_MEMORY: f64 = 3.0;

/// How long the 2-DOF detector waits after a transient of peak speed `peak` (|q̇ − q̇_d|, rad/s) before it counts
/// again (s): 3/k_w, as the planar detector, for a transient at [`crate::detector::CHANGE_TRANSIENT_RATE`], and
/// ln(peak / rate)/k_w longer for a faster one. The observer follows a disturbance through a first-order lag
/// (k_w), and τ̃ the arm's velocity through the same lag, so a transient at speed v leaves |Δd|·v·e^(−k_w·t) of
/// the damping error in τ̃ − b after t: the wait ends when that residual is what the slowest transient leaves after
/// 3/k_w, whatever |Δd| and the threshold. A snap through the straight pose (1–2 rad/s: the offset's cone,
/// `softsmart_model::segment`) waits 0.5–0.6 s at the default k_w.
fn settling_time(peak: f64, k_w: f64) -> f64 {
    let k_w = k_w.max(1e-9);
    (3.0 + (peak / crate::detector::CHANGE_TRANSIENT_RATE).max(1.0).ln()) / k_w
}

impl VectorChange {
    /// The share of the input's growth along the motion that a model error in α may hide in τ̃: α_m (eq. 7), or
    /// less where the baseline's own history bounds it, once the input has grown by more than `threshold` over the
    /// ratio's memory: (rise + d·|Δv|)/growth, the largest share the baseline's rise allows after the damping
    /// error's, kept within [0, α_m]. A strong actuator shows a negative share (its excess force pushes the arm
    /// along the motion), and its excess then hides no contact. The damping error is bounded by d, not d_bound:
    /// a plant's damping is never negative, and one whose damping falls with speed (as the simulator's does, after
    /// the authors' closed-loop logs) leaves the ±d_bound of the identified constant d at speed, so that a
    /// less-damped plant speeding up (τ̃ along the motion, as a strong actuator's) would read as one.
    fn alpha_share(&self, id: &softsmart_model::Identified, threshold: f64) -> f64 {
        let alpha_m = id.alpha_relative_bound().min(1.0);
        let [rise, growth, speed] = self.ratio;
        if growth > threshold { ((rise + id.d * speed) / growth).clamp(0.0, alpha_m) } else { alpha_m }
    }

    /// Moves the play operator to `q`, the baselines toward `tau`, the target's and the arm's velocities `v` and
    /// the input by the path over `memory`, or sets them there with `hold`; returns τ̃ − b. The baselines turn with
    /// the play point's bending direction (beyond [`MIN_TURN_BEND`]): the chambers are alike under rotation, so a
    /// model error in k, d or α (a generalised force along the bend, or along the motion) turns with the direction
    /// the segment bends in, and a baseline left in the fixed axes lags it by the memory angle along a circle.
    fn follow(
        &mut self,
        q: [f64; 2],
        tau: [f64; 2],
        [v, arm]: [[f64; 2]; 2],
        [input, known]: [[f64; 2]; 2],
        memory: f64,
        hold: bool,
    ) -> [f64; 2] {
        let Some(p) = self.play.as_mut() else {
            (self.play, self.baseline, self.velocity, self.arm, self.input, self.known) =
                (Some(q), tau, v, arm, input, known);
            return [0.0; 2];
        };
        let gap = sub(q, *p);
        let dist = gap[0].hypot(gap[1]);
        let mut share: f64 = if hold { 1.0 } else { 0.0 };
        if dist > CHANGE_PLAY {
            let moved = dist - CHANGE_PLAY;
            let before = *p;
            p[0] += gap[0] / dist * moved;
            p[1] += gap[1] / dist * moved;
            share = share.max((moved / memory).min(1.0));
            if !hold && !self.suspect {
                let u = self.motion;
                let keep = 1.0 - (moved / (RATIO_MEMORY * memory)).min(1.0);
                let [rise, growth, speed] = self.ratio;
                self.ratio = [
                    rise * keep - dot(u, sub(tau, self.baseline)) * share,
                    growth * keep + dot(u, sub(input, self.input)) * share,
                    speed * keep + dot(u, sub(arm, self.arm)).abs() * share,
                ];
            }
            if norm(before) > MIN_TURN_BEND && norm(*p) > MIN_TURN_BEND {
                // The turn from `before` to p: (cos, sin) of the angle between them.
                let (c, s) = (dot(before, *p), before[0] * p[1] - before[1] * p[0]);
                let r = c.hypot(s);
                let (c, s) = (c / r, s / r);
                let turn = |x: [f64; 2]| [c * x[0] - s * x[1], s * x[0] + c * x[1]];
                (self.baseline, self.velocity, self.arm, self.input, self.known) =
                    (turn(self.baseline), turn(self.velocity), turn(self.arm), turn(self.input), turn(self.known));
            }
        }
        toward(&mut self.baseline, tau, share);
        toward(&mut self.velocity, v, share);
        toward(&mut self.arm, arm, share);
        toward(&mut self.input, input, share);
        toward(&mut self.known, known, share);
        sub(tau, self.baseline)
    }
}

/// How much the arm's speed along `u` in excess of its target's fell from `then` to `now` (each [arm, target]
/// velocity, rad/s), counting the fall down to no excess and not below it (rad/s).
fn excess_slowing(u: [f64; 2], then: [[f64; 2]; 2], now: [[f64; 2]; 2]) -> f64 {
    let excess = |[arm, target]: [[f64; 2]; 2]| dot(u, arm) - dot(u, target);
    (excess(then) - excess(now).max(0.0)).max(0.0)
}

/// The known generalised force on the arm (N·m): α·A·p as the observer was fed it, less the model's C(q, q̇)·q̇,
/// G(q) and k·q (eq. 4 in q, `softsmart_model::segment_dynamics`), all but the damping and the disturbance.
fn known_force(input: [f64; 2], terms: &softsmart_model::SegmentTerms, k: f64, q: [f64; 2]) -> [f64; 2] {
    core::array::from_fn(|i| input[i] - terms.coriolis[i] - terms.gravity[i] - k * q[i])
}

/// The share of a fall in the known force along the motion that the damping's bound explains as a change of τ̃.
/// The segment's inertia is small beside its damping (M/d ≈ 3 ms), so the arm moves at v ≈ K/d_p under a known
/// force K, and τ̃ holds (d − d_p)·v: a fall ΔK slows the arm by ΔK/d_p and changes τ̃ by (d − d_p)·ΔK/d_p,
/// at most d_bound/(d − d_bound) times ΔK over the plants within the bound (capped at 1: d_p ≥ d/2). Only a fall
/// counts: a contact slows the arm while the controller pushes harder, and the known force rises.
fn known_share(id: &softsmart_model::Identified) -> f64 {
    (id.d_bound / (id.d - id.d_bound).max(1e-12)).min(1.0)
}

/// The arm's speed across its bend below which [`tangential_damping_change`] reads no damping error (rad/s): a
/// quarter of the 2-DOF circle's 0.073 rad/s, ten times the lagged velocity estimate's noise.
const MIN_TANGENTIAL_SPEED: f64 = 0.02;

/// What the damping error makes of the arm's velocity change `slowed` (rad/s) across its bend, at q (N·m): the
/// contact direction's correction. Across the bend (along e(ψ), ⊥ q) the stiffness's and gravity's errors vanish
/// (both act along q but near the vertices), so the baseline's τ̃ there is the damping error (d − d_p)·v of the
/// arm's lagged speed v across the bend (with the α error of the input that drives it, also ∝ v); its ratio,
/// within ±`d_bound`, times the change of that speed is the part of τ̃'s rise that a slowing arm shows whatever
/// stops it. Along the bend (a reach) the stiffness's error would confound the ratio, and nothing is read.
fn tangential_damping_change(q: [f64; 2], [baseline, arm]: [[f64; 2]; 2], slowed: [f64; 2], d_bound: f64) -> [f64; 2] {
    let bend = norm(q);
    if bend <= MIN_TURN_BEND {
        return [0.0; 2];
    }
    let across = [-q[1] / bend, q[0] / bend];
    let v = dot(arm, across);
    if v.abs() < MIN_TANGENTIAL_SPEED {
        return [0.0; 2];
    }
    let error = (dot(baseline, across) / v).clamp(-d_bound, d_bound);
    let part = error * dot(slowed, across);
    [part * across[0], part * across[1]]
}

/// The 2-DOF controller: SMC, SMC+NDOB or SMART by `kind`.
#[derive(Debug, Clone)]
pub struct SegmentController {
    kind: ControllerKind,
    settings: Settings,
    null: NullCriterion,
    pressure_loop: Option<PressureLoop>,
    velocity: [VelocityEstimator; 2],
    last_t: Option<f64>,
    z: [f64; 2],
    mode: Mode,
    latched: [f64; 2],
    held_direction: [f64; 2],
    ramp: [f64; 2],
    ramp_speed: f64,
    ramp_reached: bool,
    detector: VectorChange,
    direction: Option<[f64; 2]>,
    compliance_peak: f64,
    /// The pose once the observer settled on the latch (3/k_w into compliance).
    held_at: Option<[f64; 2]>,
    /// τ̃ − b when the statistic last stood below half the threshold (N·m).
    onset_change: [f64; 2],
    /// The arm's velocity through the observer's lag, averaged as `onset_change` is (rad/s).
    onset_arm: [f64; 2],
    /// The rise of τ̃ − b summed over the ticks since the statistic passed half the threshold (N·m).
    rise_sum: [f64; 2],
    /// α·A·p as the observer was last fed it (N·m).
    input_prev: [f64; 2],
    /// q̇ through the observer's own first-order lag (k_w) (rad/s).
    arm_lag: [f64; 2],
    /// The known generalised force ([`known_force`]) through the same lag (N·m).
    known_lag: [f64; 2],
    mode_age: f64,
    switches: u64,
}

/// A command and its telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOutput {
    /// Chamber pressures to send (MPa).
    pub pressures: [f64; 3],
    /// What was computed.
    pub telemetry: SegmentTelemetry,
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// a − b.
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Moves `x` toward `to` by `share` of the gap: one step of a first-order lag, or of an average.
#[inline]
fn toward(x: &mut [f64; 2], to: [f64; 2], share: f64) {
    for (x, to) in x.iter_mut().zip(to) {
        *x += share * (to - *x);
    }
}

/// The detector parameters of the settings (the `change` detector's memory angle and threshold), or the setting
/// the 2-DOF SMART does not take: another detector, the trials' discount, or an input knee.
pub fn change_parameters(s: &Settings) -> Result<(f64, f64), ControlError> {
    match s.switching.detector {
        Detector::Change { memory_angle, threshold, discount: crate::detector::Discount::Bounds, knee_ratio: None } => {
            Ok((memory_angle, threshold))
        }
        Detector::Change { knee_ratio: Some(r), .. } => Err(ControlError::InvalidSetting {
            field: "switching.detector.knee_ratio",
            value: r,
            expected: "no knee_ratio: the 2-DOF vector change detector has no input knee",
        }),
        Detector::Change { .. } => Err(ControlError::InvalidSetting {
            field: "switching.detector.discount",
            value: f64::NAN,
            expected: "\"bounds\": the 2-DOF vector change detector discounts the model file's bounds",
        }),
        _ => Err(ControlError::InvalidSetting {
            field: "switching.detector",
            value: f64::NAN,
            expected: "kind = \"change\": the 2-DOF SMART detects with the vector change detector",
        }),
    }
}

impl SegmentController {
    /// Controller `kind` from validated settings, the chambers' null direction by `null`, with an inner pressure
    /// loop if `pressure_loop` is given.
    pub fn new(
        kind: ControllerKind,
        settings: &Settings,
        null: NullCriterion,
        pressure_loop: Option<PressureLoop>,
    ) -> Result<Self, ControlError> {
        settings.validate()?;
        // Every 2-DOF law has eq. 10's −k_sf·σ per axis (the module docs): the same sampled-loop bound.
        settings.check_sampled_loop(settings.law.k_sf)?;
        if let Some(l) = &pressure_loop {
            l.validate()?;
        }
        if kind == ControllerKind::Smart {
            change_parameters(settings)?;
        }
        if !settings.model.terms.is_constant() {
            return Err(ControlError::InvalidSetting {
                field: "model.terms",
                value: f64::NAN,
                expected: "the paper's constant k, d and alpha (every term 0) for the 2-DOF segment",
            });
        }
        let v = VelocityEstimator::new(&settings.velocity);
        Ok(Self {
            kind,
            settings: *settings,
            null,
            pressure_loop,
            velocity: [v, v],
            last_t: None,
            z: [0.0; 2],
            mode: Mode::Tracking,
            latched: [0.0; 2],
            held_direction: [0.0; 2],
            ramp: [0.0; 2],
            ramp_speed: 0.0,
            ramp_reached: false,
            detector: VectorChange::default(),
            direction: None,
            compliance_peak: 0.0,
            held_at: None,
            onset_change: [0.0; 2],
            onset_arm: [0.0; 2],
            rise_sum: [0.0; 2],
            input_prev: [0.0; 2],
            arm_lag: [0.0; 2],
            known_lag: [0.0; 2],
            mode_age: 0.0,
            switches: 0,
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

    fn target(&self, r: &SegmentRefSample) -> SegmentRefSample {
        match self.mode {
            Mode::Tracking => *r,
            Mode::Compliance => SegmentRefSample { q: self.latched, ..SegmentRefSample::default() },
            Mode::Recovery if self.ramp_reached => *r,
            Mode::Recovery => {
                let gap = sub(r.q, self.ramp);
                let g = norm(gap).max(1e-12);
                let carried = self.carried(r);
                let v = self.ramp_speed;
                SegmentRefSample {
                    q: self.ramp,
                    q_dot: [carried[0] + v * gap[0] / g, carried[1] + v * gap[1] / g],
                    q_ddot: [0.0; 2],
                }
            }
        }
    }

    fn carried(&self, r: &SegmentRefSample) -> [f64; 2] {
        match self.settings.switching.recovery {
            Recovery::Ramp { arrival, .. } if arrival > 0.0 => r.q_dot,
            _ => [0.0; 2],
        }
    }

    fn advance_ramp(&mut self, r: &SegmentRefSample, dt: f64) {
        if self.mode != Mode::Recovery || self.ramp_reached {
            return;
        }
        let (rate, arrival) = match self.settings.switching.recovery {
            Recovery::Ramp { rate, arrival } => (rate, arrival),
            Recovery::Carrot { step } => (step / self.settings.period, 0.0),
        };
        let gap = sub(r.q, self.ramp);
        let g = norm(gap);
        let v = crate::smart::ramp_speed(rate, arrival, g, self.ramp_speed, dt);
        self.ramp_speed = v;
        let carried = self.carried(r);
        if g <= (v + norm(carried)) * dt {
            self.ramp_reached = true;
        } else {
            for i in 0..2 {
                self.ramp[i] += (carried[i] + v * gap[i] / g) * dt;
            }
        }
    }

    fn enter(&mut self, mode: Mode, q: [f64; 2]) {
        self.rise_sum = [0.0; 2];
        match mode {
            Mode::Compliance => {
                self.latched = q;
                self.compliance_peak = 0.0;
                self.held_at = None;
            }
            Mode::Recovery => {
                self.ramp = q;
                self.ramp_speed = 0.0;
                self.ramp_reached = false;
            }
            Mode::Tracking => {}
        }
        if mode != Mode::Compliance {
            self.detector = VectorChange::default();
        }
        self.mode_age = 0.0;
        if mode != self.mode {
            self.switches += 1;
        }
        self.mode = mode;
    }

    /// One control tick.
    pub fn step(&mut self, m: &SegmentMeasurement, r: &SegmentRefSample) -> Result<SegmentOutput, ControlError> {
        let s = self.settings;
        crate::interface::check_finite([
            ("t (s)", m.t),
            ("theta_x (rad)", m.q[0]),
            ("theta_y (rad)", m.q[1]),
            ("p1 (MPa)", m.pressures[0]),
            ("p2 (MPa)", m.pressures[1]),
            ("p3 (MPa)", m.pressures[2]),
        ])?;
        let dt = match self.last_t {
            None => s.period,
            Some(prev) if m.t <= prev => return Err(ControlError::TimeNotIncreasing { t: m.t, previous: prev }),
            Some(prev) => (m.t - prev).min(5.0 * s.period),
        };
        self.last_t = Some(m.t);
        let q_dot = [self.velocity[0].update(m.t, m.q[0]), self.velocity[1].update(m.t, m.q[1])];
        let d0 = s.model.identified.d;
        let c_d = s.law.damping_compensation;
        let dy = s.model.segment_dynamics_with(m.q, q_dot, c_d * d0);
        let inertia = dy.terms.inertia;
        let (lambda, k_w) = (s.law.lambda, s.observer.k_w);
        let observed = self.kind != ControllerKind::Smc;
        let law = |a: &SegmentRefSample, z: [f64; 2]| {
            let e = sub(m.q, a.q);
            let e_dot = sub(q_dot, a.q_dot);
            let sigma = [e_dot[0] + lambda * e[0], e_dot[1] + lambda * e[1]];
            let d_hat = if observed { [z[0] + k_w * sigma[0], z[1] + k_w * sigma[1]] } else { [0.0; 2] };
            (e, e_dot, sigma, d_hat)
        };

        let mut statistic = 0.0;
        if self.kind == ControllerKind::Smart {
            let (memory, threshold) = change_parameters(&s)?;
            self.advance_ramp(r, dt);
            let a = self.target(r);
            let (e, _, _, d_hat) = law(&a, self.z);
            let tau_hat = mul2(&inertia, d_hat);
            // The uncompensated damping at q̇ through the observer's own first-order lag (k_w), as the planar
            // `change` detector adds it (`crate::detector::uncompensated_damping`): the two terms change together
            // while the arm speeds up or slows down, and the velocity estimate's noise is filtered.
            toward(&mut self.arm_lag, q_dot, dt * k_w);
            let known = known_force(self.input_prev, &dy.terms, s.model.identified.k, m.q);
            toward(&mut self.known_lag, known, dt * k_w);
            let uncompensated = (1.0 - c_d) * d0;
            let tilde = [tau_hat[0] + uncompensated * self.arm_lag[0], tau_hat[1] + uncompensated * self.arm_lag[1]];
            self.mode_age += dt;
            let speed = norm(a.q_dot);
            if speed >= 1e-3 {
                self.detector.motion = [a.q_dot[0] / speed, a.q_dot[1] / speed];
            }
            // The target's direction of motion, or its last one while it holds: an arm pressed into a soft wall
            // as its target stops stays behind it, and the contact's force goes on building against that direction
            // (the planar detector stays armed through a hold the same way).
            let u = self.detector.motion;
            // As in the planar detector: a transient faster than CHANGE_TRANSIENT_RATE relative to the target
            // blinds the detector for 3/k_w, or longer after a faster one (`settling_time`), and b follows τ̃ there,
            // as it does while the arm is ahead of its target by more than the play (nothing resists it; the change
            // it shows as the target catches up is the transient's): the model error's share of a fast motion
            // (Δd·q̇) is no change to detect.
            self.detector.age += dt;
            let rate = norm(sub(q_dot, a.q_dot));
            if rate > crate::detector::CHANGE_TRANSIENT_RATE {
                self.detector.age = 0.0;
                self.detector.transient_peak = self.detector.transient_peak.max(rate);
            }
            let wait = settling_time(self.detector.transient_peak, k_w);
            let settled = self.detector.age >= wait;
            if settled {
                self.detector.transient_peak = 0.0;
            }
            let ahead = dot(e, u) > CHANGE_PLAY;
            let change = if self.mode == Mode::Compliance {
                sub(tilde, self.detector.baseline)
            } else {
                self.detector.follow(
                    m.q,
                    tilde,
                    [a.q_dot, self.arm_lag],
                    [self.input_prev, self.known_lag],
                    memory,
                    !settled || ahead,
                )
            };
            // What the damping's error explains: |Δd| times the change of the target's velocity since the baseline,
            // and d times the fall since then of the arm's speed in excess of its target's, down to none (an arm
            // that falls behind its target's speed is what a contact makes): an arm that caught up with a target it
            // lagged slows back to the target's speed. That slowing is a transient's, which no contact makes, so it
            // takes the most a damping error can show, d (as the α share's history does): a plant whose damping
            // falls with speed has an incremental damping d(d_p·v)/dv far below its identified d near the knee
            // (d_fast at it), outside ±d_bound, and τ̃ changes by nearly d times the slowing.
            let slowing = excess_slowing(u, [self.detector.arm, self.detector.velocity], [self.arm_lag, a.q_dot]);
            let but_alpha = s.model.identified.d_bound * norm(sub(a.q_dot, self.detector.velocity))
                + s.model.identified.d * slowing
                + known_share(&s.model.identified) * (-dot(u, sub(self.known_lag, self.detector.known))).max(0.0);
            let explained = but_alpha
                + self.detector.alpha_share(&s.model.identified, threshold)
                    * dot(u, sub(self.input_prev, self.detector.input)).max(0.0);
            match self.mode {
                Mode::Tracking | Mode::Recovery => {
                    let mut below = true;
                    if norm(u) > 0.0 && settled {
                        statistic = -dot(change, u) - explained;
                        below = statistic < 0.5 * threshold;
                        if !below {
                            // The rise of τ̃ − b since the statistic last stood below half the threshold (its average
                            // there): the baseline's lag behind a τ̃ that turns with the path (the model error along
                            // a circle) is in both and cancels; a contact of fixed direction is not. Less what the
                            // damping error makes of the arm's slowing across its bend, whatever slows it.
                            let slowed = sub(self.arm_lag, self.onset_arm);
                            let damping = tangential_damping_change(
                                m.q,
                                [self.detector.baseline, self.detector.arm],
                                slowed,
                                s.model.identified.d_bound,
                            );
                            for (i, r) in self.rise_sum.iter_mut().enumerate() {
                                *r += change[i] - self.onset_change[i] - damping[i];
                            }
                        }
                        let behind = -dot(e, u) > 0.0;
                        if behind && statistic >= threshold {
                            // The contact direction: that of the rise summed over the ticks since the statistic
                            // passed half the threshold, each weighted by its size, so the capture noise's scatter
                            // of a single tick's rise (a few degrees at the threshold) averages out.
                            let from = if norm(self.rise_sum) > 1e-12 { self.rise_sum } else { change };
                            let c = norm(from).max(1e-12);
                            self.direction = Some([from[0] / c, from[1] / c]);
                            self.held_direction = u;
                            self.enter(Mode::Compliance, m.q);
                        }
                    }
                    // The α share's sums wait while the change, less all but the α share's discount, stands at
                    // half the threshold: the share read during a contact's onset would be the contact's (the
                    // baseline's rise against the motion as the controller pushes harder reads as a weak
                    // actuator) and would discount the contact itself.
                    self.detector.suspect = norm(u) > 0.0 && settled && -dot(change, u) - but_alpha >= 0.5 * threshold;
                    if below {
                        self.rise_sum = [0.0; 2];
                        let share = (dt / ONSET_AVERAGE).min(1.0);
                        toward(&mut self.onset_change, change, share);
                        toward(&mut self.onset_arm, self.arm_lag, share);
                    }
                    if self.mode == Mode::Recovery && self.ramp_reached {
                        self.enter(Mode::Tracking, m.q);
                    }
                }
                Mode::Compliance => {
                    // The baseline stays where detection left it while the arm is held; the contact's share along
                    // its direction decides the release.
                    let n = self.direction.unwrap_or([0.0; 2]);
                    let c = dot(change, n);
                    // As the planar release (`crate::detector`): the peak and the held pose count once the observer
                    // has settled on the latch (3/k_w); the arm's stopping overshoot past the latch is no release.
                    if self.mode_age >= 3.0 / k_w {
                        self.compliance_peak = self.compliance_peak.max(c);
                        let held = *self.held_at.get_or_insert(m.q);
                        let ahead = dot(sub(m.q, held), self.held_direction);
                        if c < 0.5 * threshold || c < 0.5 * self.compliance_peak || ahead > 2.0 * CHANGE_PLAY {
                            self.enter(Mode::Recovery, m.q);
                        }
                    }
                }
            }
        }

        let a = self.target(r);
        let (_, e_dot, sigma, d_hat) = law(&a, self.z);
        let sn = norm(sigma).max(s.law.mu);
        let eta = if self.kind == ControllerKind::Smc && s.eta_bound.adaptive {
            // Eq. 7 with |·| the Euclidean norm and M by its smallest eigenvalue (the bound on |M⁻¹·δτ|).
            let id = &s.model.identified;
            let am = id.alpha_relative_bound();
            let c = match s.eta_bound.factor {
                crate::settings::BoundFactor::Paper => 1.0 / (1.0 + am),
                crate::settings::BoundFactor::Robust => 1.0 / (1.0 - am),
            };
            let (m00, m01, m11) = (inertia[0][0], inertia[0][1], inertia[1][1]);
            let mean = 0.5 * (m00 + m11);
            let m_min = mean - (0.25 * (m00 - m11) * (m00 - m11) + m01 * m01).sqrt();
            let drift = [lambda * e_dot[0] - a.q_ddot[0] + dy.f[0], lambda * e_dot[1] - a.q_ddot[1] + dy.f[1]];
            (am * norm(drift)
                + id.k_bound * norm(m.q) / m_min
                + id.d_bound * norm(q_dot) / m_min
                + s.eta_bound.tau_m / m_min)
                * c
                + s.eta_bound.epsilon
        } else {
            s.law.eta
        };
        let v: [f64; 2] = core::array::from_fn(|i| {
            -dy.f[i] - lambda * e_dot[i] + a.q_ddot[i] - s.law.k_sf * sigma[i] - eta * sigma[i] / sn - d_hat[i]
        });
        let alpha = s.model.identified.alpha;
        let tau = mul2(&inertia, v);
        let alloc =
            allocate_segment([tau[0] / alpha, tau[1] / alpha], &s.limits, self.null).map_err(ControlError::Model)?;
        if observed {
            // The input the observer is fed (`observer.input`): the clamped command, the unclamped one, or the
            // measured pressures' force.
            let input = match s.observer.input {
                ObserverInput::Applied => alloc.achieved,
                ObserverInput::Commanded => alloc.requested,
                ObserverInput::Measured => pressure_force(m.pressures),
            };
            self.input_prev = [alpha * input[0], alpha * input[1]];
            let b = mul2(&dy.inertia_inverse, self.input_prev);
            for i in 0..2 {
                let z_dot = -k_w * (lambda * e_dot[i] - a.q_ddot[i] + dy.f[i] + b[i] + d_hat[i]);
                self.z[i] += dt * z_dot;
            }
        }
        let pressures = match &self.pressure_loop {
            Some(l) => {
                core::array::from_fn(|i| l.command(alloc.pressures[i], m.pressures[i], s.limits.p_min, s.limits.p_max))
            }
            None => alloc.pressures,
        };
        Ok(SegmentOutput {
            pressures,
            telemetry: SegmentTelemetry {
                q_dot,
                sigma,
                tau_hat: mul2(&inertia, d_hat),
                q_a: a.q,
                mode: self.mode,
                statistic,
                contact_direction: self.direction,
                saturated: alloc.status == AllocationStatus::Saturated,
            },
        })
    }
}

/// How a 2-DOF tick went (as [`crate::TaskStatus`]).
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentStatus {
    /// Controlled.
    Ok,
    /// No pose, or one older than the timeout: vented.
    StalePose,
    /// The controller refused the step: vented.
    StepFailed(ControlError),
}

/// One 2-DOF tick's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentTaskOutput {
    /// Pressures to send (MPa).
    pub command: [f64; 3],
    /// q_d as tracked.
    pub reference: SegmentRefSample,
    /// Time since the first tick (s).
    pub t: f64,
    /// The pose used, as q (rad).
    pub q: Option<[f64; 2]>,
    /// The telemetry, when the controller stepped.
    pub telemetry: Option<SegmentTelemetry>,
    /// How it went.
    pub status: SegmentStatus,
}

/// What drives the chambers of a [`SegmentTask`]. The closed-loop variant is the larger by far; a task holds one
/// drive and nothing stores many, so it is kept inline rather than boxed (no allocation, no indirection per step).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
enum SegmentDrive {
    /// A controller closing the loop on the pose.
    Closed(SegmentController),
    /// The identification excitation, open loop (`crate::excitation`).
    Excitation(MultisineSignal),
}

/// The 2-DOF control task: the planar task's gates (`crate::task`) around [`SegmentController`], or around the
/// open-loop identification excitation ([`MultisineSignal`]). A pose (θ, ψ) in the planar convention (θ ≤ 0
/// toward ψ, `softsmart_model::bend_from_positions`) is q = −θ·d(ψ).
#[derive(Debug, Clone)]
pub struct SegmentTask {
    drive: SegmentDrive,
    reference: Option<SegmentReferenceSpec>,
    settings: TaskSettings,
    origin: Option<[f64; 2]>,
    start: Option<f64>,
    /// Ticks vented for a stale pose.
    pub stale_ticks: u64,
    /// Ticks vented for a failed step.
    pub failed_ticks: u64,
}

/// q of a pose (θ, ψ) in the planar convention.
#[inline]
pub fn pose_to_q(theta: f64, psi: f64) -> [f64; 2] {
    [-theta * psi.cos(), -theta * psi.sin()]
}

impl SegmentTask {
    /// Controller `kind` with `settings`, tracking `reference` (none: hold the first pose).
    pub fn new(
        kind: ControllerKind,
        settings: &Settings,
        null: NullCriterion,
        pressure_loop: Option<PressureLoop>,
        reference: Option<SegmentReferenceSpec>,
        task: TaskSettings,
    ) -> Result<Self, ControlError> {
        if let Some(r) = &reference {
            r.validate()?;
        }
        Ok(Self {
            drive: SegmentDrive::Closed(SegmentController::new(kind, settings, null, pressure_loop)?),
            reference,
            settings: task,
            origin: None,
            start: None,
            stale_ticks: 0,
            failed_ticks: 0,
        })
    }

    /// The identification excitation `x` of the three chambers, open loop, at the control period of `settings`
    /// and within its pressure limits: its commands from the first tick, then the vent pressure once it has ended.
    /// The task's gates stay: with no fresh pose the chambers are vented (the log would have no pose to fit), and
    /// q_d is the first pose.
    pub fn excitation(x: Multisine, settings: &Settings, task: TaskSettings) -> Result<Self, ControlError> {
        settings.validate()?;
        x.check_limits(&settings.limits)?;
        Ok(Self {
            drive: SegmentDrive::Excitation(MultisineSignal::new(x, settings.period)?),
            reference: None,
            settings: task,
            origin: None,
            start: None,
            stale_ticks: 0,
            failed_ticks: 0,
        })
    }

    /// The controller (its mode and switch count); `None` for the excitation.
    pub fn controller(&self) -> Option<&SegmentController> {
        match &self.drive {
            SegmentDrive::Closed(c) => Some(c),
            SegmentDrive::Excitation(_) => None,
        }
    }

    /// The task's gates.
    pub fn settings(&self) -> &TaskSettings {
        &self.settings
    }

    /// One tick at `now` (s) with the latest pose and measured pressures.
    pub fn step(&mut self, now: f64, pose: Option<Pose>, pressures: [f64; 3]) -> SegmentTaskOutput {
        let start = *self.start.get_or_insert(now);
        let t = now - start;
        let vent = [self.settings.p_vent; 3];
        let fresh = pose.filter(|p| now - p.received <= self.settings.pose_timeout);
        let sample = |origin: [f64; 2]| match &self.reference {
            Some(r) => r.sample(t, origin),
            None => SegmentRefSample { q: origin, ..SegmentRefSample::default() },
        };
        let Some(p) = fresh else {
            self.stale_ticks += 1;
            let reference = sample(self.origin.unwrap_or([0.0; 2]));
            return SegmentTaskOutput {
                command: vent,
                reference,
                t,
                q: None,
                telemetry: None,
                status: SegmentStatus::StalePose,
            };
        };
        let q = pose_to_q(p.theta, p.psi);
        let origin = *self.origin.get_or_insert(match self.settings.origin {
            ReferenceOrigin::FirstPose => q,
            ReferenceOrigin::Absolute => [0.0; 2],
        });
        let reference = sample(origin);
        let controller = match &mut self.drive {
            SegmentDrive::Closed(c) => c,
            SegmentDrive::Excitation(x) => {
                let command = x.pressures(t).unwrap_or(vent);
                return SegmentTaskOutput {
                    command,
                    reference,
                    t,
                    q: Some(q),
                    telemetry: None,
                    status: SegmentStatus::Ok,
                };
            }
        };
        match controller.step(&SegmentMeasurement { t: now, q, pressures }, &reference) {
            Ok(o) => SegmentTaskOutput {
                command: o.pressures,
                reference,
                t,
                q: Some(q),
                telemetry: Some(o.telemetry),
                status: SegmentStatus::Ok,
            },
            Err(e) => {
                self.failed_ticks += 1;
                SegmentTaskOutput {
                    command: vent,
                    reference,
                    t,
                    q: Some(q),
                    telemetry: None,
                    status: SegmentStatus::StepFailed(e),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    /// The 2-DOF detector discounts the bounds only: `discount = "trials"` is refused, naming the setting, and so is
    /// a `knee_ratio`.
    #[test]
    fn the_2dof_detector_refuses_the_trials_discount() {
        use crate::detector::{Detector, Discount};
        let mut s = crate::Settings::default();
        assert!(super::change_parameters(&s).is_ok());
        s.switching.detector =
            Detector::Change { memory_angle: 0.035, threshold: 0.015, discount: Discount::Trials, knee_ratio: None };
        match super::change_parameters(&s) {
            Err(crate::ControlError::InvalidSetting { field, .. }) => assert_eq!(field, "switching.detector.discount"),
            other => panic!("expected the discount refused, got {other:?}"),
        }
        // Nor has it the planar detector's input knee.
        s.switching.detector = Detector::change_with_knee(0.035, 0.015, 3.0);
        match super::change_parameters(&s) {
            Err(crate::ControlError::InvalidSetting { field, value, .. }) => {
                assert_eq!((field, value), ("switching.detector.knee_ratio", 3.0))
            }
            other => panic!("expected the knee refused, got {other:?}"),
        }
    }

    /// The α share from the baseline's history: α_m until the input has grown by the threshold; a strong
    /// actuator's history (τ̃ along the motion as the input grows, more than the damping error explains) gives 0;
    /// a weak one's, or a history the damping error explains, α_m; in between, the ratio less the damping's part.
    #[test]
    fn the_alpha_share_is_bounded_by_the_baselines_history() {
        let id = softsmart_model::Model::default().identified;
        let alpha_m = id.alpha_relative_bound();
        let share = |ratio: [f64; 3]| super::VectorChange { ratio, ..Default::default() }.alpha_share(&id, 0.015);
        assert_eq!(share([-0.02, 0.01, 0.0]), alpha_m, "too little growth to read");
        assert_eq!(share([-0.02, 0.04, 0.0]), 0.0, "a strong actuator");
        assert_eq!(share([0.04, 0.04, 0.0]), alpha_m, "a weak one, past the bound");
        assert_eq!(share([-0.02, 0.04, 0.02 / id.d]), 0.0, "the damping error explains the rise: (−0.02 + 0.02)/0.04");
        let part = share([-0.02, 0.04, 0.03 / id.d]);
        assert!((part - 0.25).abs() < 1e-12, "(−0.02 + 0.03)/0.04: {part}");
        let mid = share([0.004, 0.04, 0.0]);
        assert!((mid - 0.1).abs() < 1e-12 && mid < alpha_m, "{mid}");
    }

    /// Along a circle, a model error of fixed size along the bend (as a stiffness or gain error gives) turns with
    /// the bending direction: the baseline, turning with it, leaves no change (below 1e-5 N·m once the start has
    /// decayed, by 1 % a step here, over 1000 steps), while one left in the fixed axes would lag it by the memory
    /// angle (0.1 rad here: 0.01 N·m, most of the default threshold).
    #[test]
    fn the_baseline_turns_with_the_bending_direction() {
        let mut v = VectorChange::default();
        let (bend, memory) = (0.35, 0.035);
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let psi = 0.001 * f64::from(i);
            let (c, s) = (psi.cos(), psi.sin());
            v.motion = [-s, c];
            let change =
                v.follow([bend * c, bend * s], [0.1 * c, 0.1 * s], [[-s, c], [-s, c]], [[0.0; 2]; 2], memory, false);
            if i > 1000 {
                worst = worst.max(norm(change));
            }
        }
        assert!(worst < 1e-5, "largest change {worst} N·m");
    }

    use super::*;

    /// The damping's discount counts an arm slowing back to its target's speed after catching up, and not an arm
    /// falling behind its target's speed, as one stopped by a contact does.
    #[test]
    fn only_the_excess_speed_is_discounted() {
        let u = [0.6, 0.8];
        let along = |x: f64| [0.6 * x, 0.8 * x];
        // Caught up at 0.14 rad/s with a target at 0.09: slowing to 0.12 discounts 0.02, to 0.09 or below 0.05.
        let then = [along(0.14), along(0.09)];
        assert!((excess_slowing(u, then, [along(0.12), along(0.09)]) - 0.02).abs() < 1e-15);
        assert!((excess_slowing(u, then, [along(0.09), along(0.09)]) - 0.05).abs() < 1e-15);
        assert!((excess_slowing(u, then, [along(0.0), along(0.09)]) - 0.05).abs() < 1e-15);
        // Tracking at the target's speed, then stopped (a wall), or the target slowing with the arm: nothing.
        let tracking = [along(0.09), along(0.09)];
        assert_eq!(excess_slowing(u, tracking, [along(0.0), along(0.09)]), 0.0);
        assert_eq!(excess_slowing(u, tracking, [along(0.03), along(0.03)]), 0.0);
        // Motion across u does not count.
        assert_eq!(excess_slowing(u, [[0.8, -0.6], [0.0; 2]], [[0.0; 2], [0.0; 2]]), 0.0);
    }

    /// The wait after a transient ends when the residual |Δd|·v·e^(−k_w·t) it leaves in τ̃ is what the slowest
    /// transient ([`crate::detector::CHANGE_TRANSIENT_RATE`]) leaves after 3/k_w (to 1e-12 relative), whatever the
    /// peak: the planar detector's 3/k_w at that rate, longer for a faster one (and never shorter).
    #[test]
    fn a_faster_transient_waits_until_its_residual_is_the_slowest_ones() {
        let rate = crate::detector::CHANGE_TRANSIENT_RATE;
        for k_w in [5.0, 10.0, 40.0] {
            assert!((settling_time(rate, k_w) - 3.0 / k_w).abs() < 1e-12);
            assert_eq!(settling_time(0.0, k_w), settling_time(rate, k_w));
            for peak in [0.2, 1.0, 2.5, 10.0] {
                let t = settling_time(peak, k_w);
                let (residual, slowest) = (peak * (-k_w * t).exp(), rate * (-3.0f64).exp());
                assert!((residual / slowest - 1.0).abs() < 1e-12, "peak {peak} rad/s at k_w {k_w}: {t} s");
            }
        }
        // A snap at 2 rad/s waits 0.56 s at the default k_w.
        assert!((settling_time(2.0, 10.0) - 0.559).abs() < 1e-3);
    }

    /// The known force's discount: an arm moving at v = K/d_p (inertia neglected) holds (d − d_p)·v in τ̃, so a fall
    /// ΔK changes τ̃ by (d − d_p)·ΔK/d_p; over the plants within the bound that is largest at d_p = d − d_bound and
    /// equals the share there (to 1e-12), and the share is capped at 1 once d_bound ≥ d/2. Neglecting inertia holds:
    /// the segment's largest M(q) over d is below 5 ms at the default model, bent 20° toward any chamber.
    #[test]
    fn the_known_force_share_bounds_the_damping_error_it_explains() {
        let id = softsmart_model::Identified { d: 1.14, d_bound: 0.54, ..Default::default() };
        let share = known_share(&id);
        let explained = |d_p: f64| (id.d - d_p) / d_p;
        let worst = (0..=100)
            .map(|i| id.d - id.d_bound + 2.0 * id.d_bound * f64::from(i) / 100.0)
            .map(explained)
            .fold(f64::MIN, f64::max);
        assert!((worst - share).abs() < 1e-12 && (share - 0.54 / 0.60).abs() < 1e-12, "{worst} {share}");
        assert_eq!(known_share(&softsmart_model::Identified { d: 1.0, d_bound: 0.7, ..id }), 1.0);
        let model = softsmart_model::Model::default();
        for psi in [90f64, 210.0, 330.0, 30.0] {
            let q = [0.35 * psi.to_radians().cos(), 0.35 * psi.to_radians().sin()];
            let m = model.segment_dynamics(q, [0.0; 2]).terms.inertia;
            let largest = 0.5 * (m[0][0] + m[1][1]) + (0.25 * (m[0][0] - m[1][1]).powi(2) + m[0][1] * m[0][1]).sqrt();
            assert!(largest / model.identified.d < 5e-3, "M/d = {} s at ψ = {psi}°", largest / model.identified.d);
        }
    }

    /// The references' derivatives are those of their positions (central differences, step 1e-5 s; tolerance
    /// 1e-6 of the scale), and they start at the first pose.
    #[test]
    fn reference_derivatives_are_consistent() {
        let origin = [0.03, 0.05];
        let refs = [
            SegmentReferenceSpec::Circle { theta: 0.35, psi0: 0.5, period: 30.0, approach: 5.0, ramp: 3.0 },
            SegmentReferenceSpec::Reach { to: [0.3, -0.2], start: 1.0, duration: 4.0 },
        ];
        for r in refs {
            r.validate().unwrap();
            assert_eq!(r.sample(0.0, origin).q, origin);
            for t in [0.7, 2.0, 4.9, 5.5, 7.2, 9.0, 20.0] {
                let h = 1e-5;
                let (a, b, c) = (r.sample(t - h, origin), r.sample(t, origin), r.sample(t + h, origin));
                for i in 0..2 {
                    let v = (c.q[i] - a.q[i]) / (2.0 * h);
                    let acc = (c.q_dot[i] - a.q_dot[i]) / (2.0 * h);
                    assert!((v - b.q_dot[i]).abs() < 1e-6, "{r:?} t {t}: q̇ {} vs {v}", b.q_dot[i]);
                    assert!((acc - b.q_ddot[i]).abs() < 1e-5, "{r:?} t {t}: q̈ {} vs {acc}", b.q_ddot[i]);
                }
            }
        }
        // The circle sweeps at 2π/period after its ramp, at its bend.
        let c = refs[0].sample(12.0, origin);
        assert!((norm(c.q) - 0.35).abs() < 1e-12);
        assert!((norm(c.q_dot) - 0.35 * core::f64::consts::TAU / 30.0).abs() < 1e-12);
    }

    /// The controller has no preferred direction: rotating the measurement, the reference and the state by 120°
    /// (one chamber to the next) rotates the generalised force it asks for, with the chambers' pressures permuted,
    /// for the PCC model (whose offset does not break the symmetry); to 1e-9 MPa.
    #[test]
    fn the_law_is_symmetric_under_the_chambers_rotation() {
        let mut s = Settings::default();
        s.model.offset.triangle = softsmart_model::Triangle::Pcc;
        let rot = |v: [f64; 2], k: i32| {
            let a = (120.0 * k as f64).to_radians();
            [a.cos() * v[0] - a.sin() * v[1], a.sin() * v[0] + a.cos() * v[1]]
        };
        let run = |k: i32| {
            let mut c =
                SegmentController::new(ControllerKind::SmcNdob, &s, NullCriterion::MinimumPressure, None).unwrap();
            let mut out = [0.0; 3];
            for i in 0..20 {
                let t = 0.01 * i as f64;
                let q = rot([0.1 + 0.2 * t, 0.05], k);
                let r =
                    SegmentRefSample { q: rot([0.15 + 0.3 * t, 0.02], k), q_dot: rot([0.3, 0.0], k), q_ddot: [0.0; 2] };
                out = c.step(&SegmentMeasurement { t, q, pressures: [0.05, 0.02, 0.03] }, &r).unwrap().pressures;
            }
            out
        };
        let (p0, p1) = (run(0), run(1));
        // Rotating by +120° takes chamber 1's direction (−30°) to chamber 3's (90°), 3's to 2's (210°), 2's to 1's.
        let permuted = [p0[1], p0[2], p0[0]];
        for i in 0..3 {
            assert!((p1[i] - permuted[i]).abs() < 1e-9, "{p1:?} vs {permuted:?}");
        }
    }

    /// The excitation task sends the signal's commands at the time since its first tick, whatever the pose, vents
    /// without a fresh pose, and vents once the signal has ended; it has no controller.
    #[test]
    fn the_excitation_task_commands_the_signal_then_vents() {
        let x = Multisine::default();
        let signal = MultisineSignal::new(x, 0.01).unwrap();
        let settings = TaskSettings { p_vent: 0.006, ..TaskSettings::default() };
        let mut task = SegmentTask::excitation(x, &Settings::default(), settings).unwrap();
        assert!(task.controller().is_none());
        let pose = |t: f64, theta: f64| Some(Pose { received: t, theta, psi: 0.3 });
        let t0 = 100.0;
        for (i, theta) in [(0, -0.01), (700, -0.2), (2000, 0.1)] {
            let now = t0 + 0.01 * f64::from(i);
            let o = task.step(now, pose(now, theta), [0.1; 3]);
            assert_eq!(o.status, SegmentStatus::Ok);
            assert_eq!(o.command, signal.pressures(now - t0).unwrap());
            assert_eq!(o.q, Some(pose_to_q(theta, 0.3)));
        }
        let stale = task.step(t0 + 30.0, pose(t0 + 29.0, -0.1), [0.1; 3]);
        assert_eq!((stale.status, stale.command), (SegmentStatus::StalePose, [0.006; 3]));
        let ended = task.step(t0 + x.end(), pose(t0 + x.end(), -0.1), [0.1; 3]);
        assert_eq!((ended.status, ended.command), (SegmentStatus::Ok, [0.006; 3]));
        let refused = |x: Multisine| match SegmentTask::excitation(x, &Settings::default(), settings) {
            Err(ControlError::InvalidSetting { field, .. }) => field,
            other => panic!("expected an invalid setting, got {other:?}"),
        };
        assert_eq!(refused(Multisine { harmonics: 0, ..x }), "excitation.harmonics");
        // Beyond the controller's limits (0.006–0.275 MPa by default).
        assert_eq!(refused(Multisine { p_low: 0.001, ..x }), "excitation.p_low");
        assert_eq!(refused(Multisine { p_high: 0.3, ..x }), "excitation.p_high");
    }
}
