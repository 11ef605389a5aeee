//! What the planar and the 2-DOF virtual rigs share in integrating their plants: ROS3's coefficients (SPEC §7),
//! the end of a step at the input horizon, the step-size control, and the steps' cubic Hermite interpolant.

use softsmart_nodes::{Nanos, secs};

use crate::plant::Regulator;

/// ROS3 (Sandu et al. 1997, the KPP `Ros3`) in the form of Hairer & Wanner (IV.7.25), the coefficients as
/// published (32 digits; f64 rounds them).
#[allow(clippy::excessive_precision)]
pub(crate) mod ros3 {
    /// γ: G = I − γhJ.
    pub const GAMMA: f64 = 0.435_866_521_508_458_999_416_019_451_193_56;
    /// c₂₁.
    pub const C21: f64 = -1.015_617_108_387_770_209_197_560_011_554_5;
    /// c₃₁.
    pub const C31: f64 = 4.075_995_645_253_769_982_480_583_535_806_7;
    /// c₃₂.
    pub const C32: f64 = 9.207_679_429_833_079_124_215_681_847_400_3;
    /// m₁, m₂, m₃: y⁺ = y + Σ mᵢkᵢ.
    pub const M: [f64; 3] =
        [1.0, 6.169_794_704_382_824_559_255_361_568_973_0, -0.427_722_565_432_185_733_262_383_738_065_14];
    /// e₁, e₂, e₃: the embedded second-order solution's difference Σ eᵢkᵢ, the local error estimate.
    pub const E: [f64; 3] =
        [0.5, -2.907_955_871_680_546_982_171_823_620_801_7, 0.223_540_698_978_115_696_273_609_092_761_99];
}

/// Local error tolerances of a ROS3 step: the bend (rad) and its rate (rad/s). A step above them is halved.
pub(crate) const TOL_THETA: f64 = 1e-7;
pub(crate) const TOL_THETA_DOT: f64 = 1e-4;
/// The shortest step the error control halves to (ns).
pub(crate) const MIN_STEP: Nanos = 10_000;

/// The end of the next step from `t_int` (ns): at the input horizon, the first of the next command's effect,
/// the next obstacle event, now + `delay` (the soonest a command not yet received can act) and `max_step` after
/// its start; and no further than the error control's `hint` (at least [`MIN_STEP`]).
pub(crate) fn step_end(
    t_int: Nanos,
    now: Nanos,
    [delay, max_step, hint]: [Nanos; 3],
    next_command: Option<Nanos>,
    next_event: Option<Nanos>,
) -> Nanos {
    let mut target = (now + delay).min(t_int + max_step);
    if let Some(c) = next_command {
        target = target.min(c);
    }
    if let Some(e) = next_event {
        target = target.min(e);
    }
    let target = target.max(t_int + 1);
    (t_int + hint.max(MIN_STEP)).min(target)
}

/// The error control after a step of `span` (ns) whose error estimate is `norm` times the tolerance: `Err` with
/// the halved hint when it is to be retried (above tolerance, and longer than [`MIN_STEP`]), else `Ok` with the
/// next hint: twice the step (within `max_step`) after an easy one (below a tenth of the tolerance), the same
/// otherwise.
pub(crate) fn control(norm: f64, span: Nanos, hint: Nanos, max_step: Nanos) -> Result<Nanos, Nanos> {
    if norm > 1.0 && span > MIN_STEP {
        return Err(span / 2);
    }
    Ok(if norm < 0.1 { (span * 2).max(hint).min(max_step) } else { span })
}

/// Whether a step of `span` (ns) that [`control`] accepted was above the tolerance (`norm` > 1): it was at
/// [`MIN_STEP`] and could not be halved again, so its local error exceeds the tolerance.
pub(crate) fn unresolved(norm: f64, span: Nanos) -> bool {
    norm > 1.0 && span <= MIN_STEP
}

/// The cubic Hermite interpolant on a step of `h` (s) at its fraction `s` ∈ [0, 1]: the basis and its derivative.
pub(crate) struct Hermite {
    h: f64,
    basis: [f64; 4],
    slope: [f64; 4],
}

impl Hermite {
    /// The interpolant of the step from `t0` to `t1` (ns) at `at`; `None` at or past its end, or for a step of no
    /// length (the state at its end is then the value).
    pub(crate) fn within(t0: Nanos, t1: Nanos, at: Nanos) -> Option<Self> {
        if at >= t1 || t1 == t0 {
            return None;
        }
        debug_assert!(at >= t0, "sample at {at} before the step's start {t0}");
        let h = secs(t1 - t0);
        Some(Self::new((secs(at.max(t0) - t0) / h).clamp(0.0, 1.0), h))
    }

    pub(crate) fn new(s: f64, h: f64) -> Self {
        let (s2, s3) = (s * s, s * s * s);
        Self {
            h,
            basis: [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2],
            slope: [6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s],
        }
    }

    /// The value between y₀ (rate ẏ₀) at the step's start and y₁ (ẏ₁) at its end.
    #[inline]
    pub(crate) fn value(&self, [y0, dy0]: [f64; 2], [y1, dy1]: [f64; 2]) -> f64 {
        let (b, h) = (&self.basis, self.h);
        b[0] * y0 + b[1] * h * dy0 + b[2] * y1 + b[3] * h * dy1
    }

    /// The chambers' pressures between `p0` and `p1`, each with its regulator's rate toward `command`.
    pub(crate) fn pressures(&self, reg: &Regulator, command: [f64; 3], p0: [f64; 3], p1: [f64; 3]) -> [f64; 3] {
        core::array::from_fn(|k| self.value([p0[k], reg.rate(command[k], p0[k])], [p1[k], reg.rate(command[k], p1[k])]))
    }

    /// Its rate.
    #[inline]
    pub(crate) fn rate(&self, [y0, dy0]: [f64; 2], [y1, dy1]: [f64; 2]) -> f64 {
        let d = &self.slope;
        (d[0] * y0 + d[2] * y1) / self.h + d[1] * dy0 + d[3] * dy1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolant is exact on cubics (value and rate), and the control halves, keeps or doubles the step.
    #[test]
    fn the_interpolant_is_exact_on_cubics_and_the_control_steps() {
        let f = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t - 3.0 * t * t * t;
        let df = |t: f64| -2.0 + t - 9.0 * t * t;
        let (t0, h) = (0.3, 0.02);
        for s in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let i = Hermite::new(s, h);
            let (a, b) = ([f(t0), df(t0)], [f(t0 + h), df(t0 + h)]);
            assert!((i.value(a, b) - f(t0 + s * h)).abs() < 1e-14);
            assert!((i.rate(a, b) - df(t0 + s * h)).abs() < 1e-12);
        }
        assert_eq!(control(2.0, 1_000_000, 1_000_000, 10_000_000), Err(500_000));
        assert_eq!(control(2.0, MIN_STEP, MIN_STEP, 10_000_000), Ok(MIN_STEP));
        // That one is accepted above the tolerance: unresolved. Below it, or longer (halved instead), it is not.
        assert!(unresolved(2.0, MIN_STEP) && !unresolved(1.0, MIN_STEP) && !unresolved(2.0, 2 * MIN_STEP));
        assert_eq!(control(0.5, 1_000_000, 1_000_000, 10_000_000), Ok(1_000_000));
        assert_eq!(control(0.05, 8_000_000, 8_000_000, 10_000_000), Ok(10_000_000));
        // Steps end at the first input change, the horizon, or the hint.
        assert_eq!(step_end(0, 0, [15, 100, 50], Some(10), None), 10);
        assert_eq!(step_end(0, 0, [15, 100, 50_000], None, Some(12)), 12);
        assert_eq!(step_end(0, 0, [15, 100, 50_000], None, None), 15);
    }
}
