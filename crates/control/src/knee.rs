//! The input's knee along the arm's path: the `change` detector's second test (`knee_ratio`).
//!
//! While θ_d moves, the input torque the nominal model credits to the command, I = M·b·u
//! ([`crate::detector::DetectorInput::input_torque`]), rises with the arm's path at the rate the plant's own spring
//! asks for: in quasi-steady free motion eq. 4 (SPEC §2) leaves α·u = k·θ + G + d·θ̇, so dI/dθ = (α₀/α)(k + G′)
//! whatever the plant's k and α. An obstacle adds its stiffness to that rate. The knee statistic is the input's
//! growth toward θ_d's motion beyond what its rate over the path before predicts:
//!
//! κ = dir·(I − I₁ − σ·(y − y₁)), σ = (I₁ − I₂)/(y₁ − y₂),
//!
//! where y is the play operator's output on θ (half-width [`crate::detector::CHANGE_PLAY`], as the `change`
//! baseline's path), (y₁, I₁) the sample a memory angle Θ of path back and (y₂, I₂) the one 2Θ back. Because σ is
//! the plant's own rate, measured on this ramp, the test needs no bound on the model's error: an actuator strong
//! for its spring, which hides a soft contact's resistance in τ̂ (README, "By obstacle stiffness"), still shows the
//! knee in its input. It is zero while θ_d holds, while the arm has moved less than 2Θ in θ_d's current direction
//! (a ramp's start, where the regulators' lag lets the input grow ahead of the motion), when σ ≤ 0 (the input not
//! rising with the path, so no spring's rate to extrapolate; in the detection study's free trials, without this
//! gate, the largest κ came from such stretches of the return toward rest) and while chamber 1 is at p_min (the
//! input clamped); a change of θ_d's direction or a floor restarts it.

use crate::detector::CHANGE_PLAY;

/// Samples held: 2Θ of path at [`SAMPLES_PER_MEMORY_ANGLE`] a memory angle, and room for the spacing's rounding.
const RING: usize = 2 * SAMPLES_PER_MEMORY_ANGLE + 8;

/// Samples taken per memory angle Θ of path: a sample every Θ/32 (0.0625° at the default 2°), so that the point Θ
/// back is found to within 3 % of Θ.
const SAMPLES_PER_MEMORY_ANGLE: usize = 32;

/// The knee's state: the path's samples in θ_d's current direction, in a fixed ring (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knee {
    /// θ_d's direction of motion (±1; 0 before it first moves).
    direction: f64,
    /// The play operator's output on θ (rad), once started.
    frontier: Option<f64>,
    /// The path length since the restart (rad).
    path: f64,
    /// (path, y, I, τ̃) samples, oldest overwritten first.
    samples: [(f64, f64, f64, f64); RING],
    /// How many are held, and where the next goes.
    held: usize,
    next: usize,
}

impl Default for Knee {
    fn default() -> Self {
        Self { direction: 0.0, frontier: None, path: 0.0, samples: [(0.0, 0.0, 0.0, 0.0); RING], held: 0, next: 0 }
    }
}

impl Knee {
    /// Forgets the path (a new direction of θ_d, the input at its floor).
    fn restart(&mut self) {
        *self = Self { direction: self.direction, ..Self::default() };
    }

    /// The latest sample at or before path length `s`: (y, I, τ̃).
    fn at(&self, s: f64) -> Option<(f64, f64, f64)> {
        (0..self.held)
            .map(|k| self.samples[(self.next + RING - 1 - k) % RING])
            .find(|p| p.0 <= s)
            .map(|p| (p.1, p.2, p.3))
    }

    /// Steps κ with the measured θ (rad), the input torque I (N·m), the `change` detector's τ̃ (N·m), θ̇_d (rad/s),
    /// whether chamber 1 was at its floor, and the memory angle Θ (rad). Returns κ ≥ 0 (N·m) and τ̃ where the
    /// knee's window begins, a memory angle of path back (before the knee: what a contact it detects is read
    /// against, [`crate::detector::DetectorState::contact_torque`]).
    pub fn step(
        &mut self,
        [theta, input, tau]: [f64; 3],
        theta_d_dot: f64,
        at_floor: bool,
        memory_angle: f64,
    ) -> (f64, f64) {
        let none = (0.0, tau);
        if at_floor {
            self.restart();
            return none;
        }
        let moving = theta_d_dot.abs() > 1e-6;
        if moving && theta_d_dot.signum() != self.direction {
            self.direction = theta_d_dot.signum();
            self.restart();
        }
        if self.direction == 0.0 {
            return none;
        }
        let y = *self.frontier.get_or_insert(theta);
        let y_next = y.clamp(theta - CHANGE_PLAY, theta + CHANGE_PLAY);
        self.frontier = Some(y_next);
        self.path += (y_next - y).abs();
        let spacing = memory_angle / SAMPLES_PER_MEMORY_ANGLE as f64;
        let last = (self.held > 0).then(|| self.samples[(self.next + RING - 1) % RING].0);
        if last.is_none_or(|s| self.path - s >= spacing) {
            self.samples[self.next] = (self.path, y_next, input, tau);
            self.next = (self.next + 1) % RING;
            self.held = (self.held + 1).min(RING);
        }
        if !moving {
            return none;
        }
        let (Some((y1, i1, tau1)), Some((y2, i2, _))) =
            (self.at(self.path - memory_angle), self.at(self.path - 2.0 * memory_angle))
        else {
            return none;
        };
        // The arm went forward over the earlier window (not back and forth within the play): its rate is defined.
        if self.direction * (y1 - y2) < 0.5 * memory_angle {
            return none;
        }
        let sigma = (i1 - i2) / (y1 - y2);
        if sigma <= 0.0 {
            return none;
        }
        ((self.direction * (input - i1 - sigma * (y_next - y1))).max(0.0), tau1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THETA: f64 = 0.035;

    /// θ_d at −0.02 rad/s for `ticks` of 10 ms, the arm following it, with the input torque `input(θ)`.
    fn ramp(knee: &mut Knee, ticks: usize, input: impl Fn(f64) -> f64) -> Vec<f64> {
        (0..ticks)
            .map(|k| {
                let theta = -0.0002 * k as f64;
                knee.step([theta, input(theta), 0.0], -0.02, false, THETA).0
            })
            .collect()
    }

    #[test]
    fn an_input_linear_in_the_path_shows_no_knee_whatever_its_rate() {
        // The plant's own rate, anything from soft to stiff for its actuator: κ stays at rounding.
        for rate in [0.2, 0.6, 2.0] {
            let mut k = Knee::default();
            // I falls with θ (both toward the motion, dir = −1): σ = rate > 0, and κ is zero to rounding.
            let v = ramp(&mut k, 2000, |th| 0.01 + rate * th);
            assert!(v.iter().all(|&x| x < 1e-12), "rate {rate}: {:?}", v.iter().cloned().fold(0.0, f64::max));
        }
    }

    #[test]
    fn a_stiffer_path_shows_its_extra_growth_after_two_memory_angles() {
        // The input's rate toward the motion doubles at θ = −0.2 rad (an obstacle as stiff as the plant's spring).
        let knee_at = -0.2;
        let input = |th: f64| if th > knee_at { 0.5 * th } else { 0.5 * knee_at + 1.0 * (th - knee_at) };
        let mut k = Knee::default();
        let v = ramp(&mut k, 1500, input);
        // Nothing before the knee (the rate is the plant's own), once the window holds 2Θ.
        let before = (-knee_at / 0.0002) as usize;
        assert!(v[..before].iter().all(|&x| x < 1e-12));
        // Θ past the knee the extra growth is (1.0 − 0.5)·Θ, to the sampling's spacing (Θ/32) and the play.
        let at = before + (THETA / 0.0002) as usize;
        let expected = 0.5 * THETA;
        assert!((v[at] - expected).abs() < 0.5 * (THETA / 32.0 + CHANGE_PLAY), "{} against {expected}", v[at]);
        // Beyond 2Θ the earlier window holds the new rate too, and κ falls back toward zero.
        assert!(v[before + (2.2 * THETA / 0.0002) as usize] < 0.1 * expected);
    }

    #[test]
    fn the_hold_the_floor_the_return_and_a_ramp_start_show_nothing() {
        let stiff = |th: f64| if th > -0.1 { 0.5 * th } else { -0.05 + 2.0 * (th + 0.1) };
        // θ_d holding: nothing, however the input grows.
        let mut k = Knee::default();
        ramp(&mut k, 400, stiff);
        assert_eq!(k.step([-0.08, -1.0, 0.0], 0.0, false, THETA).0, 0.0);
        // Chamber 1 at its floor restarts it: 2Θ of path before it can show anything again.
        // (Here the floor comes at θ = −0.06 rad, the knee at −0.2 rad, 2Θ of path after the restart.)
        let later = |th: f64| if th > -0.2 { 0.5 * th } else { -0.1 + 2.0 * (th + 0.2) };
        let mut k = Knee::default();
        let v: Vec<f64> = (0..1400)
            .map(|i| {
                let th = -0.0002 * i as f64;
                k.step([th, later(th), 0.0], -0.02, i == 300, THETA).0
            })
            .collect();
        assert!(v[300..300 + (2.0 * THETA / 0.0002) as usize].iter().all(|&x| x == 0.0));
        assert!(v[1000 + (0.5 * THETA / 0.0002) as usize] > 0.0, "armed again after 2Θ, and sees the knee");
        // An input that does not rise with the path (σ ≤ 0), even with a knee in it: nothing to extrapolate.
        let mut k = Knee::default();
        let falling = |th: f64| if th < -0.2 { -0.5 * (th + 0.3) } else { 0.05 - 2.0 * (th + 0.2) };
        let back: Vec<f64> = (0..1500)
            .map(|i| k.step([-0.3 + 0.0002 * i as f64, falling(-0.3 + 0.0002 * i as f64), 0.0], 0.02, false, THETA).0)
            .collect();
        assert!(back.iter().all(|&x| x == 0.0));
        // A ramp's start, the arm standing while the input grows: nothing until it has moved 2Θ.
        let mut k = Knee::default();
        assert!((0..500).all(|i| k.step([0.0, -0.001 * i as f64, 0.0], -0.02, false, THETA).0 == 0.0));
    }
}
