//! Open-loop identification trials made by the plant: the eq. 20 excitation (a sum of sines on chamber 1)
//! driven through the plant's own dynamics and regulators, sampled as the authors' logger samples, and written
//! as rows of their open-loop format ([`softsmart_data::synthetic`]). Identification can then be checked
//! against a forward model other than its own.

use softsmart_data::synthetic::SyntheticRow;
use softsmart_noise::Noise;

use crate::plant::{Inputs, PlantParams, State};

/// An eq. 20 excitation: p1 = Σ_j (a·sin(2π f_j t + φ_j) + a/2) psi over `components` frequencies
/// linspace(f_lo, f_hi), clipped to [1, 25] psi, for `duration` s, then 1 psi; p2 = p3 = 1 psi.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Amplitude of each sine (psi).
    pub amplitude_psi: f64,
    /// Lowest and highest frequency (Hz).
    pub band_hz: (f64, f64),
    /// Phases φ_j (rad), one per component.
    pub phases: Vec<f64>,
    /// Excited duration (s).
    pub duration: f64,
}

impl Excitation {
    /// Ten components over 0.001–0.1 Hz with phases drawn from `seed`, 60 s (the authors' protocol).
    pub fn eq20(amplitude_psi: f64, seed: u64) -> Self {
        let mut n = Noise::new(seed);
        let phases = (0..10).map(|_| n.uniform(0.0, core::f64::consts::TAU)).collect();
        Self { amplitude_psi, band_hz: (0.001, 0.1), phases, duration: 60.0 }
    }

    /// The chamber-1 command at `t` (MPa).
    pub fn p1(&self, t: f64) -> f64 {
        let psi = if t < self.duration {
            let n = self.phases.len();
            let (lo, hi) = self.band_hz;
            let a = self.amplitude_psi;
            (0..n)
                .map(|j| {
                    let f = if n > 1 { lo + (hi - lo) * j as f64 / (n - 1) as f64 } else { lo };
                    a * (core::f64::consts::TAU * f * t + self.phases[j]).sin() + 0.5 * a
                })
                .sum::<f64>()
                .clamp(1.0, 25.0)
        } else {
            1.0
        };
        psi * softsmart_data::MPA_PER_PSI
    }
}

/// Runs `plant` (its regulators, damping and geometry; no obstacle) under `x` from rest for `seconds`, with
/// steps of `step` s, and samples it every `1/rate` s: measured pressures are the chambers' (plus
/// `pressure_noise` MPa, seeded), θ the true angle plus `theta_noise` rad.
pub fn open_loop_rows(
    plant: &PlantParams,
    x: &Excitation,
    seconds: f64,
    rate: f64,
    theta_noise: f64,
    pressure_noise: f64,
    seed: u64,
) -> Vec<SyntheticRow> {
    let step = 1e-3;
    let bend = plant.bend();
    let p_low = 1.0 * softsmart_data::MPA_PER_PSI;
    let command = |t: f64| [x.p1(t), p_low, p_low].map(|p| p.clamp(plant.regulator.p_min, plant.regulator.p_max));
    let p0 = command(0.0);
    let rest = PlantParams { regulator: crate::Regulator { p_min: p0[0], ..plant.regulator }, ..*plant };
    let mut s = State { theta: rest.rest_angle(), theta_dot: 0.0, p: p0 };
    let mut noise = Noise::new(seed);
    let n = (seconds * rate).floor() as usize;
    let mut rows = Vec::with_capacity(n);
    let mut t = 0.0;
    for i in 0..n {
        let t_sample = i as f64 / rate;
        while t + 0.5 * step <= t_sample {
            let cmd = command((t - plant.regulator.delay).max(0.0));
            let inp = Inputs {
                command: cmd,
                obstacles: &[],
                t,
                bend: &bend,
                pressure_rate: None,
                hysteresis: Default::default(),
            };
            s = plant.ros2_step(&s, step, &inp);
            t += step;
        }
        let meas = s.p.map(|p| p + pressure_noise * noise.normal());
        rows.push(SyntheticRow {
            t: t_sample + 0.02,
            p_cmd: command(t_sample),
            p_meas: meas,
            theta: s.theta + theta_noise * noise.normal(),
            psi: plant.psi,
            closed: None,
        });
    }
    rows
}
