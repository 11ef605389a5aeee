//! SMART's switch in closed loop on a synthetic plant (issue 3, item 7).

use crate::common;

use common::*;
use softsmart_control::{Mode, RefSample, Settings, Smart};
use softsmart_model::{Identified, Model, PressureLimits, pressure_map};

/// θ_d: −0.1 rad, down at 0.02 rad/s for 20 s, then held at −0.5 rad.
fn ramp_and_hold(t: f64) -> RefSample {
    if t < 20.0 {
        RefSample { theta: -0.1 - 0.02 * t, theta_dot: -0.02, theta_ddot: 0.0 }
    } else {
        RefSample { theta: -0.5, theta_dot: 0.0, theta_ddot: 0.0 }
    }
}

/// θ_d: −0.1 rad, down at 0.01 rad/s for 20 s, then held at −0.3 rad (an 11.5° trapezoid flank).
fn gentle_ramp(t: f64) -> RefSample {
    if t < 20.0 {
        RefSample { theta: -0.1 - 0.01 * t, theta_dot: -0.01, theta_ddot: 0.0 }
    } else {
        RefSample { theta: -0.3, theta_dot: 0.0, theta_ddot: 0.0 }
    }
}

/// Two walls in turn: at −0.2 rad until 12 s, then at −0.3 rad from 13 s to 25 s (the arm, recovering from
/// the first at 2°/s, meets the second before it is back on θ_d).
fn two_contacts() -> Box<Torque> {
    let a = wall(-0.2, 20.0, |t| t < 12.0);
    let b = wall(-0.3, 20.0, |t| (13.0..25.0).contains(&t));
    Box::new(move |t, th, w| a(t, th, w) + b(t, th, w))
}

#[test]
fn scripted_contact_and_release_visits_the_modes_in_order() {
    let s = Settings::default();
    let mut plant = Plant::new(s.model, -0.1);
    let mut c = Smart::new(&s).unwrap();
    let log = run(&mut c, &mut plant, 45.0, &ramp_and_hold, &*two_contacts());
    let seq = mode_sequence(&log);
    use Mode::*;
    assert_eq!(seq, [Tracking, Compliance, Recovery, Compliance, Recovery, Tracking], "modes visited: {seq:?}");
    // Each compliance interval lies within a contact, and the arm ends on θ_d.
    for t in &log {
        if t.out.telemetry.mode == Compliance {
            assert!(t.t < 12.5 || (13.0..25.5).contains(&t.t), "compliance at {} s without a wall", t.t);
        }
    }
    let last = log.last().unwrap();
    assert!((last.theta + 0.5).abs() < 1f64.to_radians(), "final θ {}", last.theta);
    // While compliant against the first wall the contact force stays bounded by the torque budget.
    let peak = log.iter().map(|t| t.tau_ext).fold(0.0, f64::max);
    let budget = s.model.identified.alpha * pressure_map(PSI)[0].abs() * (s.limits.p_max - s.limits.p_min);
    assert!(peak <= budget * 1.05, "peak contact torque {peak:.3} N·m, budget {budget:.3}");
}

/// A reference every plant of the test can hold statically with p1 ∈ [p_min, p_max] (p2 = p3 = p_min):
/// k·θ + G(θ) = α·u with u ∈ [R1·(p_max − p_min), 0], checked along the path with a 20 % margin.
fn reachable(model: &Model, limits: &PressureLimits, path: &[f64]) -> bool {
    let u_min = pressure_map(PSI)[0] * (limits.p_max - limits.p_min);
    path.iter().all(|&th| {
        let r_s = model.signed_offset(PSI, th);
        let need = (model.identified.k * th + model.dynamics(th, 0.0, r_s).gravity_torque) / model.identified.alpha;
        need <= 0.0 && need >= 0.8 * u_min
    })
}

#[test]
fn no_mode_change_without_contact_when_the_plant_is_off_by_up_to_the_paper_bounds() {
    // Plants with k, d, α at the nominal value or at nominal ± the paper's bounds (Δk = 0.4345, Δd = 0.66,
    // Δα = 1.0183), all 27 combinations, on an 11.5° ramp. Plants that cannot hold the reference at all are
    // left out by `reachable` and reported: with k − Δk = 0.055 gravity pulls the arm past −0.1 rad with p1
    // already at p_min (chamber 1 can only bend further), and with α − Δα = 0.245 the whole torque budget is
    // 0.06 N·m. That leaves the 12 plants k ∈ {k0, k0 + Δk} × d ∈ {d0 − Δd, d0, d0 + Δd} × α ∈ {α0, α0 + Δα}.
    // The paper's detector never switches on them; the default `change`, chosen by the detection study over the
    // narrower identified spread (±30–45 %), switches on some of these corners (up to +88 % in k), counted and
    // stated in README.
    let mut s = Settings::default();
    let change = s.switching.detector;
    s.switching.detector = softsmart_control::detector::Detector::Threshold;
    let mut change_false = Vec::new();
    let id = Identified::default();
    let path: Vec<f64> = (0..=60).map(|i| gentle_ramp(i as f64 * 0.5).theta).collect();
    let (mut tested, mut skipped) = (0, Vec::new());
    for dk in [-1.0, 0.0, 1.0] {
        for dd in [-1.0, 0.0, 1.0] {
            for da in [-1.0, 0.0, 1.0] {
                let plant_id = Identified {
                    k: id.k + dk * id.k_bound,
                    d: id.d + dd * id.d_bound,
                    alpha: id.alpha + da * id.alpha_bound,
                    ..id
                };
                let model = Model { identified: plant_id, ..s.model };
                if !reachable(&model, &s.limits, &path) {
                    skipped.push((plant_id.k, plant_id.d, plant_id.alpha));
                    continue;
                }
                tested += 1;
                let mut plant = Plant::new(model, -0.1);
                let mut c = Smart::new(&s).unwrap();
                let log = run(&mut c, &mut plant, 30.0, &gentle_ramp, &*no_torque());
                let seq = mode_sequence(&log);
                assert_eq!(
                    seq,
                    [Mode::Tracking],
                    "plant k {} d {} alpha {}: {seq:?}",
                    plant_id.k,
                    plant_id.d,
                    plant_id.alpha
                );
                let worst = log.iter().skip(200).map(|t| (t.theta - t.reference.theta).abs()).fold(0.0, f64::max);
                assert!(worst < 1f64.to_radians(), "plant {plant_id:?}: tracking error {worst:.4} rad");
                let sc = Settings {
                    switching: softsmart_control::settings::SwitchSettings { detector: change, ..s.switching },
                    ..s
                };
                let mut plant = Plant::new(model, -0.1);
                let mut c = Smart::new(&sc).unwrap();
                let log = run(&mut c, &mut plant, 30.0, &gentle_ramp, &*no_torque());
                if mode_sequence(&log) != [Mode::Tracking] {
                    change_false.push((plant_id.k, plant_id.d, plant_id.alpha));
                }
            }
        }
    }
    eprintln!("tested {tested} plants; unreachable (left out): {skipped:?}; `change` switches on {change_false:?}");
    assert_eq!(tested, 12, "plants tested");
    let stated = format!("the default `change` switches on {} of them", change_false.len());
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    assert!(readme.replace('\n', " ").contains(&stated), "README should state: {stated}");
}

#[test]
fn paper_threshold_never_triggers_with_the_applied_input_observer() {
    // SPEC §5: with the paper's signs and the applied-input observer τ̂ estimates the true disturbance, which
    // the torque budget caps near 0.31 N·m: the paper's Δ_th1 = 0.5 N·m never triggers against a stiff wall.
    let s = Settings { switching: softsmart_control::settings::SwitchSettings::paper(), ..Settings::default() };
    let mut plant = Plant::new(s.model, -0.1);
    let mut c = Smart::new(&s).unwrap();
    let w = wall(-0.2, 20.0, |_| true);
    let log = run(&mut c, &mut plant, 30.0, &ramp_and_hold, &*w);
    assert_eq!(mode_sequence(&log), [Mode::Tracking]);
    let peak = log.iter().map(|t| t.out.telemetry.tau_hat.abs()).fold(0.0, f64::max);
    assert!(peak < 0.35 && peak > 0.2, "peak τ̂ {peak:.3} N·m");
}

/// The longest run of consecutive recovery ticks in which θ_a is still ramping (θ_a ≠ θ_d), as (t, θ_a).
fn longest_ramp(log: &[Tick]) -> Vec<(f64, f64)> {
    let mut best: Vec<(f64, f64)> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for t in log {
        let ramping =
            t.out.telemetry.mode == Mode::Recovery && (t.out.telemetry.theta_a - t.reference.theta).abs() > 1e-9;
        if ramping {
            cur.push((t.t, t.out.telemetry.theta_a));
        } else if !cur.is_empty() {
            if cur.len() > best.len() {
                best = std::mem::take(&mut cur);
            }
            cur.clear();
        }
    }
    if cur.len() > best.len() { cur } else { best }
}

/// Issue 9, item 1: the recovery ramp advances once per tick, at the configured rate (within 1 %), for both
/// switch timings. It ran at twice the rate with `SwitchTiming::Current` (advanced twice a tick).
#[test]
fn recovery_ramp_moves_theta_a_at_the_configured_rate() {
    use softsmart_control::settings::{Recovery, SwitchTiming};
    for timing in [SwitchTiming::Current, SwitchTiming::Authors0531] {
        for rate in [0.01, 0.05] {
            let mut s = Settings::default();
            s.switching.recovery = Recovery::Ramp { rate, arrival: 0.0 };
            s.switching.timing = timing;
            // The authors' timing has only the paper's detector.
            s.switching.detector = softsmart_control::detector::Detector::Threshold;
            let mut plant = Plant::new(s.model, -0.1);
            let mut c = Smart::new(&s).unwrap();
            // One wall at −0.2 rad until 12 s; θ_d holds −0.5 rad from 20 s, so the ramp has ≥ 0.3 rad to go.
            let log = run(&mut c, &mut plant, 45.0, &ramp_and_hold, &*wall(-0.2, 20.0, |t| t < 12.0));
            let ramp = longest_ramp(&log);
            assert!(ramp.len() >= 20, "{timing:?} rate {rate}: no recovery ramp (modes {:?})", mode_sequence(&log));
            let (a, b) = (ramp[0], ramp[ramp.len() - 1]);
            let slope = ((b.1 - a.1) / (b.0 - a.0)).abs();
            assert!((slope - rate).abs() <= 0.01 * rate, "{timing:?}: θ_a slope {slope:.5} rad/s, configured {rate}");
        }
    }
}

/// Issue 11, item 3: each detector is a setting of SMART; on the scripted wall (met at 5 s, when θ_d passes
/// −0.2 rad) each detects the contact within 3 s, is back in tracking after the wall goes (12 s), and without the
/// wall none fires.
#[test]
fn each_detector_detects_the_wall_and_nothing_in_free_motion() {
    use softsmart_control::detector::Detector;
    let detectors: [(&str, Detector); 4] = [
        ("threshold", Detector::Threshold),
        ("cusum", Detector::Cusum { drift: 0.03, threshold: 0.02 }),
        ("stall", Detector::Stall { stall_rate: 0.005, reference_rate: 0.01, hold: 0.5 }),
        ("change", Settings::default().switching.detector),
    ];
    let mut firsts = Vec::new();
    for (name, d) in detectors {
        let text = match d {
            Detector::Threshold => "[switching.detector]\nkind = \"threshold\"\n".to_string(),
            Detector::Cusum { drift, threshold } => {
                format!("[switching.detector]\nkind = \"cusum\"\ndrift = {drift}\nthreshold = {threshold}\n")
            }
            Detector::Stall { stall_rate, reference_rate, hold } => format!(
                "[switching.detector]\nkind = \"stall\"\nstall_rate = {stall_rate}\nreference_rate = {reference_rate}\nhold = {hold}\n"
            ),
            Detector::Change { memory_angle, threshold, .. } => format!(
                "[switching.detector]\nkind = \"change\"\nmemory_angle = {memory_angle}\nthreshold = {threshold}\n"
            ),
        };
        let s: Settings = toml::from_str(&text).unwrap();
        assert_eq!(s.switching.detector, d, "{name} from TOML");
        let mut plant = Plant::new(s.model, -0.1);
        let mut c = Smart::new(&s).unwrap();
        let log = run(&mut c, &mut plant, 30.0, &ramp_and_hold, &*wall(-0.2, 20.0, |t| t < 12.0));
        let last = log.last().map(|t| t.out.telemetry.mode);
        assert_eq!(last, Some(Mode::Tracking), "{name}: not back in tracking, modes {:?}", mode_sequence(&log));
        let first = log.iter().find(|t| t.out.telemetry.mode == Mode::Compliance).map(|t| t.t);
        let first = first.unwrap_or_else(|| panic!("{name}: no detection, modes {:?}", mode_sequence(&log)));
        eprintln!("{name}: detected at {first:.2} s (the wall is met at 5 s)");
        assert!((5.0..8.0).contains(&first), "{name}: detected at {first:.2} s");
        firsts.push(first);
        let mut plant = Plant::new(s.model, -0.1);
        let mut c = Smart::new(&s).unwrap();
        let free = run(&mut c, &mut plant, 30.0, &ramp_and_hold, &*no_torque());
        assert_eq!(mode_sequence(&free), [Mode::Tracking], "{name}: a detection without contact");
    }
    // README states these times.
    let stated = format!("they detect at {:.2}, {:.2}, {:.2} and {:.2} s", firsts[0], firsts[1], firsts[2], firsts[3]);
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    assert!(readme.replace('\n', " ").contains(&stated), "README should state: {stated}");
    // The authors' timing only had the threshold.
    let mut s =
        Settings { switching: softsmart_control::settings::SwitchSettings::authors_0531(), ..Settings::default() };
    s.switching.detector = Detector::Cusum { drift: 0.03, threshold: 0.02 };
    assert!(s.validate().is_err());
}

/// Issue 11: the default recovery ramp (`arrival` = 1 s) starts from rest and arrives at rest: θ̇_a rises and falls
/// by about rate/arrival·dt a tick at most (the paper's ramp steps it by the whole rate), never exceeds the rate, and
/// recovery hands over to tracking only once θ_a has reached θ_d — here a θ_d that moves (0.01 rad/s), which the
/// ramp closes on at its speed relative to θ_d.
#[test]
fn recovery_ramp_starts_and_arrives_at_rest_and_reaches_a_moving_reference() {
    use softsmart_control::settings::Recovery;
    let s = Settings::default();
    let Recovery::Ramp { rate, arrival } = s.switching.recovery else { panic!("the default recovery is a ramp") };
    assert!(arrival > 0.0);
    let dt = s.period;
    // θ_d moves on at −0.01 rad/s throughout; a wall at −0.2 rad (met at 10 s) until 20 s holds the arm back.
    let moving_on = |t: f64| RefSample { theta: -0.1 - 0.01 * t, theta_dot: -0.01, theta_ddot: 0.0 };
    let mut worsts = Vec::new();
    // The square-root profile of the stop, discretised, changes θ̇_a by up to 6 % more than a·dt near its end.
    for (arrival, step_limit) in [(arrival, 1.1 * rate / arrival * dt), (0.0, f64::INFINITY)] {
        let mut s = s;
        s.switching.recovery = Recovery::Ramp { rate, arrival };
        let mut plant = Plant::new(s.model, -0.1);
        let mut c = Smart::new(&s).unwrap();
        let log = run(&mut c, &mut plant, 40.0, &moving_on, &*wall(-0.2, 20.0, |t| t < 20.0));
        let seq = mode_sequence(&log);
        assert!(seq.contains(&Mode::Recovery) && seq.last() == Some(&Mode::Tracking), "arrival {arrival}: {seq:?}");
        // θ̇_a relative to θ_d, tick by tick, while recovery ramps.
        let rel: Vec<f64> = log
            .windows(2)
            .filter(|w| w.iter().all(|t| t.out.telemetry.mode == Mode::Recovery))
            .map(|w| (w[1].out.telemetry.theta_a - w[0].out.telemetry.theta_a) / dt - w[1].reference.theta_dot)
            .collect();
        let steps = rel.windows(2).map(|v| (v[1] - v[0]).abs()).fold(0.0, f64::max);
        let fastest = rel.iter().map(|v| v.abs()).fold(0.0, f64::max);
        if arrival > 0.0 {
            assert!(steps <= step_limit, "θ̇_a changed by {steps:.2e} rad/s in one tick");
            assert!(fastest <= rate * 1.000_001, "θ̇_a − θ̇_d reached {fastest}");
            // It starts from rest, and arrives with under a tenth of the rate left (the paper's: all of it).
            assert!(rel.first().unwrap().abs() <= step_limit, "starts at {:?}", rel.first());
            assert!(rel.last().unwrap().abs() <= 0.1 * rate, "arrives at {:?}", rel.last());
        } else {
            // The paper's ramp moves at its rate from the start (absolute: it does not carry θ̇_d = −0.01 rad/s).
            assert!((rel.first().unwrap() - 0.01).abs() >= 0.99 * rate, "the paper's ramp starts at {:?}", rel.first());
        }
        // Once in tracking again the arm follows θ_d: within 1° after the default ramp's hand-over; the paper's
        // hands over with the arm moving at its rate, and the overshoot passes 1°.
        let back = log.iter().rposition(|t| t.out.telemetry.mode != Mode::Tracking).unwrap();
        let worst = log[back + 1..].iter().map(|t| (t.theta - t.reference.theta).abs()).fold(0.0, f64::max);
        worsts.push(worst);
    }
    assert!(worsts[0] < 1f64.to_radians() && worsts[1] > worsts[0], "tracking errors after recovery {worsts:?} rad");
}
