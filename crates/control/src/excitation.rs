//! The identification excitation of the three chambers (issue 13, item 7): what the rig's 2-DOF controller commands
//! in a `controller = "open-loop"` scenario, so that a lab records the logs `softsmart identify --dof 2` fits.
//!
//! Chamber c (0, 1, 2) carries a multisine of N harmonics of f₀ = 1/`period`, interleaved between the chambers:
//! h = 3j + c + 1, j = 0 … N − 1. No two chambers share a frequency, so over a whole period their commands are
//! orthogonal (uncorrelated), and every bending direction is excited. The phases are Schroeder's,
//! φ_j = −π·j·(j + 1)/N (Schroeder 1970), which keep the crest factor low without any random draw (the rig's build
//! carries no random-number generator), so the run is the same on every machine.
//!
//! p_c(t) = p̄ + a·w(t)·s_c(t)/ŝ_c, with p̄ and a the middle and half-width of [`Multisine::p_low`,
//! `p_high`], s_c(t) = Σ_j cos(2π·h·f₀·t + φ_j), and ŝ_c a bound on |s_c| over all t: its largest value on a grid
//! of M = 64·3N points per period plus K·Δt²/8, K = Σ_j (2π·h·f₀)² the bound on |s_c″| and Δt = period/M (at a
//! maximum t*, s_c′(t*) = 0 and the nearest grid point is within Δt/2). So p_c stays within [p_low, p_high] with no
//! clamp. w(t) is 0 during the `rest` (the chambers at p̄, equal pressures: no bending, the log's first pose at
//! rest), rises as a raised cosine over `fade`, is 1, and falls over the last `fade` of the `periods` periods; the
//! chambers are then vented (the task's vent pressure).

use serde::{Deserialize, Serialize};

use crate::ControlError;

/// The excitation's settings (a scenario's `[excitation]` table; unknown fields rejected).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Multisine {
    /// Period of the multisine (s); its lowest frequency is 1/period.
    pub period: f64,
    /// Harmonics per chamber, N; the highest frequency is 3N/period.
    pub harmonics: u32,
    /// Whole periods excited (the fades inside them).
    pub periods: u32,
    /// Lowest pressure commanded (MPa).
    pub p_low: f64,
    /// Highest pressure commanded (MPa).
    pub p_high: f64,
    /// Time at the middle pressure before the excitation (s).
    pub rest: f64,
    /// Raised-cosine fade in at the start and out at the end (s).
    pub fade: f64,
}

impl Default for Multisine {
    /// 30-s period, six harmonics per chamber (0.033–0.6 Hz: the paper's arm settles in d/k ≈ 1.8 s and its
    /// regulators in 0.4–0.9 s), two periods, 0.02–0.18 MPa, 2 s of rest and 3-s fades: 62 s in all.
    fn default() -> Self {
        Self { period: 30.0, harmonics: 6, periods: 2, p_low: 0.02, p_high: 0.18, rest: 2.0, fade: 3.0 }
    }
}

/// Which tables a 2-DOF scenario's drive needs: a closed loop (`open_loop` false) a `[reference]` and no
/// `[excitation]`, the open-loop excitation the other way round. The error says what is wrong, for the scenario's
/// readers (the simulator's and the rig's) to prefix with the file.
pub fn check_drive_tables(open_loop: bool, reference: bool, excitation: bool) -> Result<(), &'static str> {
    match (open_loop, reference, excitation) {
        (false, true, false) | (true, false, true) => Ok(()),
        (false, _, true) => Err("[excitation]: only controller = \"open-loop\" runs one"),
        (false, false, false) => Err("a closed-loop scenario needs a [reference]"),
        (true, true, _) => Err("[reference]: an open-loop excitation tracks no reference"),
        (true, false, false) => Err("controller = \"open-loop\" needs an [excitation] table"),
    }
}

/// Largest harmonics per chamber.
pub const MAX_HARMONICS: u32 = 64;

impl Multisine {
    /// Checks every field, and that the highest frequency is below the Nyquist frequency of `control_period` (s).
    pub fn validate(&self, control_period: f64) -> Result<(), ControlError> {
        let bad = |field: &'static str, value: f64, expected: &'static str| {
            Err(ControlError::InvalidSetting { field, value, expected })
        };
        if !(self.period.is_finite() && self.period >= 1.0 && self.period <= 3600.0) {
            return bad("excitation.period", self.period, "a period in [1, 3600] s");
        }
        if !(1..=MAX_HARMONICS).contains(&self.harmonics) {
            return bad("excitation.harmonics", self.harmonics.into(), "1 to 64 harmonics per chamber");
        }
        if !(1..=100).contains(&self.periods) {
            return bad("excitation.periods", self.periods.into(), "1 to 100 periods");
        }
        if !(self.p_low.is_finite() && self.p_low >= 0.0) {
            return bad("excitation.p_low", self.p_low, "a pressure >= 0 MPa");
        }
        if !(self.p_high.is_finite() && self.p_high > self.p_low) {
            return bad("excitation.p_high", self.p_high, "a pressure above p_low (MPa)");
        }
        if !(self.rest.is_finite() && (0.0..=600.0).contains(&self.rest)) {
            return bad("excitation.rest", self.rest, "a time in [0, 600] s");
        }
        if !(self.fade.is_finite() && self.fade >= 0.0 && 2.0 * self.fade <= self.excited()) {
            return bad("excitation.fade", self.fade, "a time >= 0 s, at most half the excited time periods*period");
        }
        if self.highest_frequency() >= 0.5 / control_period {
            return bad(
                "excitation.harmonics",
                self.harmonics.into(),
                "a highest frequency 3*harmonics/period below the control rate's Nyquist frequency",
            );
        }
        Ok(())
    }

    /// The highest frequency commanded (Hz).
    pub fn highest_frequency(&self) -> f64 {
        3.0 * f64::from(self.harmonics) / self.period
    }

    /// Checks that [`Self::p_low`, `p_high`] lies within the controller's pressure limits.
    pub fn check_limits(&self, limits: &softsmart_model::PressureLimits) -> Result<(), ControlError> {
        if self.p_low < limits.p_min {
            return Err(ControlError::InvalidSetting {
                field: "excitation.p_low",
                value: self.p_low,
                expected: "a pressure at or above settings.limits.p_min (MPa)",
            });
        }
        if self.p_high > limits.p_max {
            return Err(ControlError::InvalidSetting {
                field: "excitation.p_high",
                value: self.p_high,
                expected: "a pressure at or below settings.limits.p_max (MPa)",
            });
        }
        Ok(())
    }

    /// The excited time, `periods`·`period` (s).
    pub fn excited(&self) -> f64 {
        f64::from(self.periods) * self.period
    }

    /// When the excitation ends (s from the first tick): rest plus the excited time.
    pub fn end(&self) -> f64 {
        self.rest + self.excited()
    }
}

/// The excitation's signal: the settings with each chamber's bound ŝ_c (module docs). Built once; `pressures`
/// neither allocates nor fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultisineSignal {
    settings: Multisine,
    bound: [f64; 3],
}

impl MultisineSignal {
    /// From validated settings (`control_period` in s, for the Nyquist check).
    pub fn new(settings: Multisine, control_period: f64) -> Result<Self, ControlError> {
        settings.validate(control_period)?;
        let mut x = Self { settings, bound: [1.0; 3] };
        let n = settings.harmonics as usize;
        let m = 64 * 3 * n;
        let dt = settings.period / m as f64;
        for c in 0..3 {
            let peak = (0..m).map(|i| x.sum(c, i as f64 * dt).abs()).fold(0.0, f64::max);
            let curvature: f64 = (0..n).map(|j| (x.omega(c, j)).powi(2)).sum();
            x.bound[c] = peak + curvature * dt * dt / 8.0;
        }
        Ok(x)
    }

    /// The settings.
    pub fn settings(&self) -> &Multisine {
        &self.settings
    }

    /// ŝ_c, the bound on |s_c| (module docs).
    pub fn bound(&self) -> [f64; 3] {
        self.bound
    }

    /// 2π·h·f₀ of chamber `c`'s harmonic `j` (rad/s).
    fn omega(&self, c: usize, j: usize) -> f64 {
        core::f64::consts::TAU * (3 * j + c + 1) as f64 / self.settings.period
    }

    /// s_c(τ) = Σ_j cos(ω_j·τ + φ_j), φ_j = −π·j·(j + 1)/N.
    pub fn sum(&self, c: usize, tau: f64) -> f64 {
        let n = self.settings.harmonics as usize;
        (0..n)
            .map(|j| {
                let phase = -core::f64::consts::PI * (j * (j + 1)) as f64 / n as f64;
                (self.omega(c, j) * tau + phase).cos()
            })
            .sum()
    }

    /// The window w at `tau` s after the rest (module docs).
    pub fn window(&self, tau: f64) -> f64 {
        let s = &self.settings;
        let total = s.excited();
        if !(0.0..total).contains(&tau) {
            return 0.0;
        }
        let edge = tau.min(total - tau);
        if edge >= s.fade { 1.0 } else { 0.5 * (1.0 - (core::f64::consts::PI * edge / s.fade).cos()) }
    }

    /// The three commands at `t` s from the first tick (MPa); `None` once the excitation has ended.
    pub fn pressures(&self, t: f64) -> Option<[f64; 3]> {
        let s = &self.settings;
        if t >= s.end() {
            return None;
        }
        let (mid, half) = (0.5 * (s.p_low + s.p_high), 0.5 * (s.p_high - s.p_low));
        let tau = t - s.rest;
        let w = self.window(tau);
        if w == 0.0 {
            return Some([mid; 3]);
        }
        Some(core::array::from_fn(|c| mid + half * w * self.sum(c, tau) / self.bound[c]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(s: Multisine) -> MultisineSignal {
        MultisineSignal::new(s, 0.01).unwrap()
    }

    /// Over one whole period at full window, sampled uniformly (M points, M above twice the highest harmonic, so
    /// the discrete sums of cosines are exactly orthogonal), the chambers' deviations from p̄ are uncorrelated
    /// (|correlation| < 1e-12) and each chamber's power sits at its own harmonics alone: the discrete Fourier
    /// coefficient of chamber c at harmonic h is a/ŝ_c·M/2 in magnitude at h = 3j + c + 1 and below 1e-9 of that
    /// at every other harmonic up to M/2.
    #[test]
    fn the_chambers_are_orthogonal_with_interleaved_spectra() {
        let s = Multisine { periods: 3, ..Multisine::default() };
        let x = signal(s);
        let m = 720;
        let mid = 0.5 * (s.p_low + s.p_high);
        let start = s.rest + s.period; // the middle period: w = 1
        let dev: Vec<[f64; 3]> = (0..m)
            .map(|i| {
                let p = x.pressures(start + s.period * i as f64 / m as f64).unwrap();
                p.map(|v| v - mid)
            })
            .collect();
        let dot = |a: usize, b: usize| dev.iter().map(|d| d[a] * d[b]).sum::<f64>();
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            let r = dot(a, b) / (dot(a, a) * dot(b, b)).sqrt();
            assert!(r.abs() < 1e-12, "chambers {a}, {b}: correlation {r}");
        }
        let half = 0.5 * (s.p_high - s.p_low);
        for c in 0..3 {
            let full = half / x.bound()[c] * m as f64 / 2.0;
            for h in 1..m / 2 {
                let (re, im) = dev.iter().enumerate().fold((0.0, 0.0), |(re, im), (i, d)| {
                    let a = core::f64::consts::TAU * (h * i) as f64 / m as f64;
                    (re + d[c] * a.cos(), im - d[c] * a.sin())
                });
                let mag = re.hypot(im);
                let own = (h - 1) % 3 == c && (h - 1) / 3 < s.harmonics as usize;
                if own {
                    assert!((mag / full - 1.0).abs() < 1e-9, "chamber {c}, harmonic {h}: {mag} against {full}");
                } else {
                    assert!(mag < 1e-9 * full, "chamber {c}, harmonic {h}: {mag}");
                }
            }
        }
    }

    /// The bound ŝ_c holds: on a grid ten times finer than the one it was taken on, every chamber's |s_c| stays
    /// below it, and within 1 % of it (the grid's margin is small), for 1 to 64 harmonics; the commands never leave
    /// [p_low, p_high].
    #[test]
    fn the_bound_holds_between_the_grid_points() {
        for n in [1, 2, 3, 6, 13, 64] {
            let s = Multisine { harmonics: n, period: 200.0, periods: 1, ..Multisine::default() };
            let x = signal(s);
            let m = 640 * 3 * n as usize;
            for c in 0..3 {
                let peak = (0..m).map(|i| x.sum(c, s.period * i as f64 / m as f64).abs()).fold(0.0, f64::max);
                assert!(peak <= x.bound()[c], "N = {n}, chamber {c}: {peak} above {}", x.bound()[c]);
                assert!(peak > 0.99 * x.bound()[c], "N = {n}, chamber {c}: {peak} against {}", x.bound()[c]);
            }
            for i in 0..m {
                let p = x.pressures(s.rest + s.period * i as f64 / m as f64).unwrap();
                assert!(p.iter().all(|v| (s.p_low..=s.p_high).contains(v)), "N = {n}: {p:?}");
            }
        }
    }

    /// Schroeder's phases keep the crest factor (peak over RMS; the RMS of N unit cosines is √(N/2)) near 2 for
    /// the default six harmonics (below 2.1 on every chamber), where equal phases give √(2N) ≈ 3.46.
    #[test]
    fn schroeder_phases_keep_the_crest_factor_low() {
        let x = signal(Multisine::default());
        let rms = (6.0f64 / 2.0).sqrt();
        for c in 0..3 {
            let crest = x.bound()[c] / rms;
            assert!(crest < 2.1, "chamber {c}: crest factor {crest}");
        }
    }

    /// The schedule: the middle pressure during the rest, a continuous start (w rises from 0), the full signal
    /// after the fade, and nothing once the excitation has ended.
    #[test]
    fn rest_fade_and_end() {
        let s = Multisine::default();
        let x = signal(s);
        let mid = 0.5 * (s.p_low + s.p_high);
        assert_eq!(x.pressures(0.0), Some([mid; 3]));
        assert_eq!(x.pressures(s.rest - 1e-9), Some([mid; 3]));
        let just_after = x.pressures(s.rest + 1e-3).unwrap();
        assert!(just_after.iter().all(|p| (p - mid).abs() < 1e-6), "{just_after:?}");
        assert!((x.window(0.5 * s.fade) - 0.5).abs() < 1e-15);
        assert_eq!(x.window(s.fade), 1.0);
        assert!((x.window(s.excited() - 0.5 * s.fade) - 0.5).abs() < 1e-15);
        assert!(x.pressures(s.end() - 1e-9).is_some());
        assert_eq!(x.pressures(s.end()), None);
        assert!((s.end() - 62.0).abs() < 1e-12);
    }

    /// A closed loop takes a reference and no excitation, the open loop the other way round; each other case says
    /// which table is wrong.
    #[test]
    fn the_drive_takes_its_own_table() {
        assert_eq!(check_drive_tables(false, true, false), Ok(()));
        assert_eq!(check_drive_tables(true, false, true), Ok(()));
        let err = |o, r, x| check_drive_tables(o, r, x).unwrap_err();
        assert!(
            err(false, true, true).starts_with("[excitation]") && err(false, false, true).starts_with("[excitation]")
        );
        assert!(err(false, false, false).contains("needs a [reference]"));
        assert!(err(true, true, true).starts_with("[reference]") && err(true, true, false).starts_with("[reference]"));
        assert!(err(true, false, false).contains("needs an [excitation] table"));
    }

    #[test]
    fn bad_settings_name_their_field() {
        let field = |s: Multisine, period: f64| match MultisineSignal::new(s, period) {
            Err(ControlError::InvalidSetting { field, .. }) => field,
            other => panic!("expected an invalid setting, got {other:?}"),
        };
        let d = Multisine::default();
        assert_eq!(field(Multisine { period: 0.5, ..d }, 0.01), "excitation.period");
        assert_eq!(field(Multisine { harmonics: 0, ..d }, 0.01), "excitation.harmonics");
        assert_eq!(field(Multisine { periods: 0, ..d }, 0.01), "excitation.periods");
        assert_eq!(field(Multisine { p_low: -0.1, ..d }, 0.01), "excitation.p_low");
        assert_eq!(field(Multisine { p_high: 0.01, ..d }, 0.01), "excitation.p_high");
        assert_eq!(field(Multisine { rest: f64::NAN, ..d }, 0.01), "excitation.rest");
        assert_eq!(field(Multisine { fade: 31.0, ..d }, 0.01), "excitation.fade");
        // 18 harmonics over 30 s reach 0.6 Hz: above the Nyquist frequency of a 1-s control period.
        assert_eq!(field(d, 1.0), "excitation.harmonics");
    }
}
