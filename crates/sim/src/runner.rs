//! The runner: owns time, the plant, the capture and the controller loop (100 Hz, zero-order hold).

use softsmart_control::{AnyController, Controller, Measurement, Mode, RefSample, reference::Reference};
use softsmart_data::{Metrics, MetricsSettings, Trace, TraceRow, compute_metrics};

use crate::capture::Noise;
use crate::error::SimError;
use crate::obstacle::Obstacle;
use crate::plant::{Inputs, State};
use crate::scenario::{LoadedScenario, PressureCommand};

/// Largest integration step (s): four per control tick.
pub const MAX_STEP: f64 = 0.0025;

/// The result of one trial.
#[derive(Debug, Clone)]
pub struct TrialResult {
    /// Trial number (0-based).
    pub trial: u32,
    /// Its seed.
    pub seed: u64,
    /// The trace.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
}

/// Options of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Largest integration step (s).
    pub max_step: f64,
    /// Metric definitions.
    pub metrics: MetricsSettings,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { max_step: MAX_STEP, metrics: MetricsSettings::default() }
    }
}

fn lerp_points(points: &[(f64, f64)], t: f64) -> f64 {
    let i = points.partition_point(|p| p.0 <= t);
    if i == 0 {
        points[0].1
    } else if i == points.len() {
        points[i - 1].1
    } else {
        let (a, b) = (points[i - 1], points[i]);
        a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
    }
}

/// Runs trial `trial` of a loaded scenario.
pub fn run_trial(ls: &LoadedScenario, trial: u32, opts: &RunOptions) -> Result<TrialResult, SimError> {
    let sc = &ls.scenario;
    let seed = sc.seed + trial as u64;
    let plant = &sc.plant;
    let cap = &sc.capture;
    let reg = &plant.regulator;
    let period = sc.settings.period;
    let mut noise = Noise::new(seed);
    let rest = sc.initial_theta.unwrap_or_else(|| plant.rest_angle());
    let reference = sc.reference.clone().map(|r| Reference::new(r).expect("validated at load"));
    let offset = if sc.reference_relative_to_rest { rest } else { 0.0 };
    let sample_ref = |t: f64| -> RefSample {
        match &reference {
            Some(r) => {
                let mut s = r.sample(t);
                s.theta += offset;
                s
            }
            None => RefSample { theta: rest, ..RefSample::default() },
        }
    };
    let mut controller = match sc.controller.controller() {
        Some(kind) => {
            Some(AnyController::new(kind, &sc.settings).map_err(|source| SimError::Controller { t: 0.0, source })?)
        }
        None => None,
    };
    let open_loop = |t: f64| -> f64 {
        match (&sc.pressure_command, &ls.command_points) {
            (Some(PressureCommand::Ramp { from, to, duration }), _) => {
                from + (to - from) * (t / duration).clamp(0.0, 1.0)
            }
            (Some(PressureCommand::File { .. }), Some(pts)) => lerp_points(pts, t),
            _ => reg.p_min,
        }
    };
    let bend = plant.bend();
    let mut obstacles: Vec<Obstacle> =
        sc.obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect();

    let p1_0 = if sc.initial_theta.is_some() { plant.holding_pressure(rest) } else { reg.p_min };
    let mut state = State { theta: rest, theta_dot: 0.0, p: [p1_0, reg.p_min, reg.p_min] };
    // Capture frames: (time, θ, ψ) of the latest frames, oldest first.
    let frame_dt = 1.0 / cap.rate;
    let mut frames: std::collections::VecDeque<(f64, f64, f64)> = std::collections::VecDeque::with_capacity(64);
    let take_frame = |t: f64,
                      s: &State,
                      noise: &mut Noise,
                      frames: &mut std::collections::VecDeque<(f64, f64, f64)>| {
        frames.push_back((t, s.theta + cap.theta_noise * noise.normal(), plant.psi + cap.psi_noise * noise.normal()));
        if frames.len() > 60 {
            frames.pop_front();
        }
    };
    take_frame(0.0, &state, &mut noise, &mut frames);
    let mut next_frame = 1usize;
    // Commands waiting out the transport delay: (time effective, clamped set points).
    let mut pending: std::collections::VecDeque<(f64, [f64; 3])> = std::collections::VecDeque::with_capacity(16);
    let mut applied = [p1_0, reg.p_min, reg.p_min];
    let clamp = |p: f64| p.clamp(reg.p_min, reg.p_max);

    let n_ticks = (sc.duration / period).round() as usize;
    let mut rows = Vec::with_capacity(n_ticks);
    let mut crushed_at = None;
    let mut events: Vec<f64> = Vec::with_capacity(16);
    for k in 0..n_ticks {
        let t = k as f64 * period;
        let available =
            frames.iter().rev().find(|f| f.0 + cap.latency <= t + 1e-12).or(frames.front()).copied().unwrap();
        let p_meas: [f64; 3] = core::array::from_fn(|i| state.p[i] + cap.pressure_noise * noise.normal());
        let r = sample_ref(t);
        let force_now = Inputs { command: applied, obstacles: &obstacles, t, bend: &bend, pressure_rate: None };
        let (_, contact_force) = plant.acceleration(&state, &force_now);
        let (command, tau_hat, mode, theta_a) = match controller.as_mut() {
            Some(c) => {
                let m = Measurement { t, theta: available.1, psi: available.2, pressures: p_meas };
                let out = c.step(&m, &r).map_err(|source| SimError::Controller { t, source })?;
                (out.command.pressures, out.telemetry.tau_hat, out.telemetry.mode, out.telemetry.theta_a)
            }
            None => ([open_loop(t), reg.p_min, reg.p_min], 0.0, Mode::Tracking, r.theta),
        };
        rows.push(TraceRow {
            t,
            theta: state.theta,
            theta_measured: available.1,
            theta_d: r.theta,
            theta_a,
            p1_cmd: command[0],
            p1: state.p[0],
            tau_hat,
            mode: mode.code(),
            contact_force: Some(contact_force),
        });
        pending.push_back((t + reg.delay, [clamp(command[0]), clamp(command[1]), clamp(command[2])]));

        // Integrate over [t, t + period) in segments bounded by command switches, frames and obstacle events.
        let t_end = t + period;
        events.clear();
        events.extend(pending.iter().map(|p| p.0).filter(|&x| x > t && x < t_end));
        let mut f = next_frame;
        while (f as f64) * frame_dt < t_end + 1e-9 {
            events.push(f as f64 * frame_dt);
            f += 1;
        }
        for o in &obstacles {
            events.extend(o.events(t, t_end));
        }
        events.push(t_end);
        events.sort_by(f64::total_cmp);
        let mut t0 = t;
        for &te in events.iter() {
            if te <= t0 + 1e-12 {
                continue;
            }
            while pending.front().is_some_and(|p| p.0 <= t0 + 1e-12) {
                applied = pending.pop_front().unwrap().1;
            }
            let n = ((te - t0) / opts.max_step).ceil().max(1.0) as usize;
            let h = (te - t0) / n as f64;
            // Inputs are constant over the segment: one Jacobian approximation W serves all its steps.
            let w = plant.jacobian(
                &state,
                &Inputs { command: applied, obstacles: &obstacles, t: t0 + 0.5 * h, bend: &bend, pressure_rate: None },
            );
            for j in 0..n {
                let ts = t0 + j as f64 * h;
                // Obstacle presence is evaluated at the step midpoint (events fall on step boundaries).
                let inp = Inputs {
                    command: applied,
                    obstacles: &obstacles,
                    t: ts + 0.5 * h,
                    bend: &bend,
                    pressure_rate: None,
                };
                let crushable = obstacles.iter().any(|o| o.spec.crush_force.is_some() && o.crushed_at.is_none());
                let f0 = if crushable { plant.acceleration(&state, &inp).1 } else { 0.0 };
                state = plant.ros2_step_with(&state, h, &inp, &w);
                if !(state.theta.is_finite() && state.theta_dot.is_finite()) {
                    return Err(SimError::Diverged { t: ts + h, theta: state.theta, theta_dot: state.theta_dot });
                }
                // Crushing, checked at every integration step, the time interpolated within it.
                for o in obstacles.iter_mut().filter(|_| crushable) {
                    if let (Some(limit), None) = (o.spec.crush_force, o.crushed_at) {
                        let (pos, jac) = crate::obstacle::tip_in_plane(
                            &plant.model,
                            state.theta,
                            plant.model.signed_offset(plant.psi, state.theta),
                        );
                        let (f1, _) = o.contact(ts + 0.5 * h, pos, jac, state.theta_dot);
                        if f1 >= limit {
                            let w = if f1 > f0 { ((limit - f0) / (f1 - f0)).clamp(0.0, 1.0) } else { 1.0 };
                            o.crushed_at = Some(ts + w * h);
                            crushed_at = o.crushed_at;
                        }
                    }
                }
            }
            t0 = te;
            if ((next_frame as f64) * frame_dt - te).abs() < 1e-9 {
                take_frame(te, &state, &mut noise, &mut frames);
                next_frame += 1;
            }
        }
    }
    let trace = Trace { rows, crushed_at, crushable: sc.obstacles.iter().any(|o| o.crush_force.is_some()) };
    let metrics = compute_metrics(&trace, &opts.metrics);
    Ok(TrialResult { trial, seed, trace, metrics })
}
