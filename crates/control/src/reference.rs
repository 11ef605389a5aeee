//! Reference trajectories θ_d(t) with θ̇_d and θ̈_d (SPEC §8).
//!
//! Piecewise-linear shapes (trapezoid, ramp, steps, CSV) have θ̈_d = 0 between corners: the corners are
//! velocity steps (the paper's trapezoid), reported as θ̇_d from the segment on the right of t.

use core::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::{ControlError, RefSample};

/// One sinusoid of a sum of sines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    /// Amplitude (rad).
    pub amplitude: f64,
    /// Frequency (Hz).
    pub frequency: f64,
    /// Phase (rad).
    pub phase: f64,
}

/// A reference as written in settings and scenario files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// The paper's trapezoid: hold θ0 for `delay`, move by `amplitude` in `ramp`, hold `hold`, move back in
    /// `ramp_back`, hold `final_hold`. The `0531` runs: amplitude −15° (−1°/s for 15 s), hold 20 s,
    /// back in 15 s, hold 20 s.
    Trapezoid {
        /// Start angle θ0 (rad).
        theta0: f64,
        /// Signed excursion (rad).
        amplitude: f64,
        /// Initial hold (s).
        #[serde(default)]
        delay: f64,
        /// Duration of the first ramp (s).
        ramp: f64,
        /// Hold at θ0 + amplitude (s).
        hold: f64,
        /// Duration of the return ramp (s).
        ramp_back: f64,
        /// Final hold at θ0 (s).
        final_hold: f64,
    },
    /// θ0 + rate·(t − start) after `start`, θ0 before.
    Ramp {
        /// Start angle (rad).
        theta0: f64,
        /// Rate (rad/s).
        rate: f64,
        /// Start time (s).
        #[serde(default)]
        start: f64,
    },
    /// Piecewise-constant: `initial` until the first step, then each step's angle from its time on.
    Steps {
        /// Angle before the first step (rad).
        initial: f64,
        /// (time s, angle rad) pairs in increasing time.
        steps: Vec<(f64, f64)>,
    },
    /// offset + Σ amplitude·sin(2π·frequency·t + phase).
    SumOfSines {
        /// Offset (rad).
        offset: f64,
        /// The sinusoids.
        components: Vec<Sine>,
    },
    /// Linear interpolation between (time s, angle rad) points; constant outside them.
    Piecewise {
        /// Points in strictly increasing time.
        points: Vec<(f64, f64)>,
    },
}

/// A validated reference, ready to sample. Sampling does not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    spec: ReferenceSpec,
}

fn bad(message: String) -> ControlError {
    ControlError::InvalidReference { message }
}

fn finite(name: &str, v: f64) -> Result<(), ControlError> {
    if v.is_finite() { Ok(()) } else { Err(bad(format!("{name} = {v}: expected a finite number"))) }
}

fn increasing(name: &str, pts: &[(f64, f64)]) -> Result<(), ControlError> {
    for (i, &(t, th)) in pts.iter().enumerate() {
        finite(&format!("{name}[{i}].time"), t)?;
        finite(&format!("{name}[{i}].angle"), th)?;
        if i > 0 && t <= pts[i - 1].0 {
            return Err(bad(format!("{name}[{i}] at t = {t} s: expected times strictly after {} s", pts[i - 1].0)));
        }
    }
    Ok(())
}

impl ReferenceSpec {
    /// Parses a piecewise-linear reference from CSV text (`csv` crate): two numeric columns `t,theta`
    /// (s, rad), an optional header line, `#` comments. `source` labels errors, which name the line.
    pub fn piecewise_from_csv(source: &str, text: &str) -> Result<Self, ControlError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let mut points = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                bad(format!("{source}:{line}: {e}: expected lines `t,theta` (s, rad)"))
            })?;
            let line = rec.position().map_or(0, |p| p.line());
            if rec.iter().all(str::is_empty) {
                continue;
            }
            let num = |i: usize| rec.get(i).and_then(|x| x.parse::<f64>().ok());
            match (num(0), num(1), rec.len()) {
                (Some(t), Some(th), 2) => points.push((t, th)),
                (None, _, _) if points.is_empty() => continue, // header
                _ => {
                    let row = rec.iter().collect::<Vec<_>>().join(",");
                    return Err(bad(format!("{source}:{line}: {row:?}: expected two numbers `t,theta` (s, rad)")));
                }
            }
        }
        if points.is_empty() {
            return Err(bad(format!("{source}: no points: expected lines `t,theta` (s, rad)")));
        }
        let spec = ReferenceSpec::Piecewise { points };
        Reference::new(spec.clone()).map_err(|e| bad(format!("{source}: {e}")))?;
        Ok(spec)
    }
}

impl Reference {
    /// Validates a spec.
    pub fn new(spec: ReferenceSpec) -> Result<Self, ControlError> {
        match &spec {
            ReferenceSpec::Trapezoid { theta0, amplitude, delay, ramp, hold, ramp_back, final_hold } => {
                finite("theta0", *theta0)?;
                finite("amplitude", *amplitude)?;
                for (n, v) in [("delay", delay), ("hold", hold), ("final_hold", final_hold)] {
                    if !(v.is_finite() && *v >= 0.0) {
                        return Err(bad(format!("{n} = {v}: expected a duration >= 0 s")));
                    }
                }
                for (n, v) in [("ramp", ramp), ("ramp_back", ramp_back)] {
                    if !(v.is_finite() && *v > 0.0) {
                        return Err(bad(format!("{n} = {v}: expected a duration > 0 s")));
                    }
                }
            }
            ReferenceSpec::Ramp { theta0, rate, start } => {
                finite("theta0", *theta0)?;
                finite("rate", *rate)?;
                finite("start", *start)?;
            }
            ReferenceSpec::Steps { initial, steps } => {
                finite("initial", *initial)?;
                increasing("steps", steps)?;
            }
            ReferenceSpec::SumOfSines { offset, components } => {
                finite("offset", *offset)?;
                for (i, c) in components.iter().enumerate() {
                    finite(&format!("components[{i}].amplitude"), c.amplitude)?;
                    finite(&format!("components[{i}].phase"), c.phase)?;
                    if !(c.frequency.is_finite() && c.frequency >= 0.0) {
                        return Err(bad(format!("components[{i}].frequency = {}: expected >= 0 Hz", c.frequency)));
                    }
                }
            }
            ReferenceSpec::Piecewise { points } => {
                if points.is_empty() {
                    return Err(bad("piecewise reference has no points".into()));
                }
                increasing("points", points)?;
            }
        }
        Ok(Self { spec })
    }

    /// The spec.
    pub fn spec(&self) -> &ReferenceSpec {
        &self.spec
    }

    /// Total duration of a trapezoid (s), if this is one.
    pub fn duration(&self) -> Option<f64> {
        match &self.spec {
            ReferenceSpec::Trapezoid { delay, ramp, hold, ramp_back, final_hold, .. } => {
                Some(delay + ramp + hold + ramp_back + final_hold)
            }
            ReferenceSpec::Piecewise { points } => points.last().map(|p| p.0),
            _ => None,
        }
    }

    /// θ_d, θ̇_d, θ̈_d at time t (s).
    pub fn sample(&self, t: f64) -> RefSample {
        match &self.spec {
            ReferenceSpec::Trapezoid { theta0, amplitude, delay, ramp, hold, ramp_back, .. } => {
                let t1 = *delay;
                let t2 = t1 + ramp;
                let t3 = t2 + hold;
                let t4 = t3 + ramp_back;
                let (theta, theta_dot) = if t < t1 {
                    (*theta0, 0.0)
                } else if t < t2 {
                    let rate = amplitude / ramp;
                    (theta0 + rate * (t - t1), rate)
                } else if t < t3 {
                    (theta0 + amplitude, 0.0)
                } else if t < t4 {
                    let rate = -amplitude / ramp_back;
                    (theta0 + amplitude + rate * (t - t3), rate)
                } else {
                    (*theta0, 0.0)
                };
                RefSample { theta, theta_dot, theta_ddot: 0.0 }
            }
            ReferenceSpec::Ramp { theta0, rate, start } => {
                if t < *start {
                    RefSample { theta: *theta0, theta_dot: 0.0, theta_ddot: 0.0 }
                } else {
                    RefSample { theta: theta0 + rate * (t - start), theta_dot: *rate, theta_ddot: 0.0 }
                }
            }
            ReferenceSpec::Steps { initial, steps } => {
                let i = steps.partition_point(|s| s.0 <= t);
                let theta = if i == 0 { *initial } else { steps[i - 1].1 };
                RefSample { theta, theta_dot: 0.0, theta_ddot: 0.0 }
            }
            ReferenceSpec::SumOfSines { offset, components } => {
                let mut s = RefSample { theta: *offset, theta_dot: 0.0, theta_ddot: 0.0 };
                for c in components {
                    let w = TAU * c.frequency;
                    let (sn, cs) = (w * t + c.phase).sin_cos();
                    s.theta += c.amplitude * sn;
                    s.theta_dot += c.amplitude * w * cs;
                    s.theta_ddot -= c.amplitude * w * w * sn;
                }
                s
            }
            ReferenceSpec::Piecewise { points } => {
                let i = points.partition_point(|p| p.0 <= t);
                if i == 0 {
                    RefSample { theta: points[0].1, ..RefSample::default() }
                } else if i == points.len() {
                    RefSample { theta: points[i - 1].1, ..RefSample::default() }
                } else {
                    let (a, b) = (points[i - 1], points[i]);
                    let slope = (b.1 - a.1) / (b.0 - a.0);
                    RefSample { theta: a.1 + slope * (t - a.0), theta_dot: slope, theta_ddot: 0.0 }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trapezoid() -> Reference {
        Reference::new(ReferenceSpec::Trapezoid {
            theta0: -0.1,
            amplitude: -15f64.to_radians(),
            delay: 0.0,
            ramp: 15.0,
            hold: 20.0,
            ramp_back: 15.0,
            final_hold: 20.0,
        })
        .unwrap()
    }

    #[test]
    fn trapezoid_matches_the_0531_profile() {
        let r = trapezoid();
        assert_eq!(r.duration(), Some(70.0));
        let s = r.sample(7.5);
        assert!((s.theta_dot + 1f64.to_radians()).abs() < 1e-15);
        assert!((s.theta - (-0.1 - 7.5f64.to_radians())).abs() < 1e-15);
        assert!((r.sample(25.0).theta - (-0.1 - 15f64.to_radians())).abs() < 1e-15);
        assert!((r.sample(42.5).theta_dot - 1f64.to_radians()).abs() < 1e-15);
        assert!((r.sample(69.0).theta + 0.1).abs() < 1e-15);
    }

    #[test]
    fn derivatives_are_consistent_with_finite_differences() {
        let sines = Reference::new(ReferenceSpec::SumOfSines {
            offset: -0.3,
            components: vec![
                Sine { amplitude: 0.05, frequency: 0.1, phase: 0.3 },
                Sine { amplitude: 0.02, frequency: 0.7, phase: -1.0 },
            ],
        })
        .unwrap();
        for r in [trapezoid(), sines] {
            for k in 1..600 {
                let t = k as f64 * 0.117 + 0.013;
                let h = 1e-6;
                let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
                if (a.theta_dot - c.theta_dot).abs() > 1e-3 {
                    continue; // a corner of the trapezoid
                }
                assert!(((c.theta - a.theta) / (2.0 * h) - b.theta_dot).abs() < 1e-6);
                assert!(((c.theta_dot - a.theta_dot) / (2.0 * h) - b.theta_ddot).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn steps_and_piecewise() {
        let s = Reference::new(ReferenceSpec::Steps { initial: 0.0, steps: vec![(1.0, -0.2), (2.0, -0.4)] }).unwrap();
        assert_eq!(s.sample(0.5).theta, 0.0);
        assert_eq!(s.sample(1.0).theta, -0.2);
        assert_eq!(s.sample(5.0).theta, -0.4);
        let p = ReferenceSpec::piecewise_from_csv("x.csv", "t,theta\n0,0\n# c\n2,-0.2\n4,-0.2\n").unwrap();
        let p = Reference::new(p).unwrap();
        let m = p.sample(1.0);
        assert!((m.theta + 0.1).abs() < 1e-15 && (m.theta_dot + 0.1).abs() < 1e-15);
        assert_eq!(p.sample(10.0).theta, -0.2);
        assert_eq!(p.duration(), Some(4.0));
    }

    #[test]
    fn invalid_references_are_refused_with_the_field() {
        let e = ReferenceSpec::piecewise_from_csv("x.csv", "0,0\n1,abc\n").unwrap_err();
        assert!(e.to_string().contains("x.csv:2"), "{e}");
        let e = ReferenceSpec::piecewise_from_csv("x.csv", "0,0\n0,1\n").unwrap_err();
        assert!(e.to_string().contains("strictly after"), "{e}");
        assert!(ReferenceSpec::piecewise_from_csv("x.csv", "").is_err());
        let e = Reference::new(ReferenceSpec::Ramp { theta0: f64::NAN, rate: 0.0, start: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("theta0"));
    }
}
