//! The integrator (ROS3): its order of convergence, and the default step against a fine-step reference.

use std::path::PathBuf;

use softsmart_sim::{LoadedScenario, RunOptions, run_trial};

fn scenario(name: &str) -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let mut ls = LoadedScenario::load(&p).unwrap();
    // Deterministic: no sensor noise, so runs at different steps see the same measurements.
    ls.scenario.capture.theta_noise = 0.0;
    ls.scenario.capture.psi_noise = 0.0;
    ls.scenario.capture.pressure_noise = 0.0;
    ls
}

fn thetas(ls: &LoadedScenario, max_step: f64) -> Vec<f64> {
    let r = run_trial(ls, 0, &RunOptions { max_step, ..RunOptions::default() }).unwrap();
    r.trace.rows.iter().map(|x| x.theta).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn third_order_convergence_open_loop() {
    // Open-loop pressure ramp (the model-validation experiment, first 20 s): halving the step divides the
    // error by about 8. Reference: 1e-4 s.
    let mut ls = scenario("ramp.toml");
    ls.scenario.duration = 20.0;
    let reference = thetas(&ls, 1e-4);
    let steps = [1e-2, 5e-3, 2.5e-3, 1.25e-3];
    let errs: Vec<f64> = steps.iter().map(|&h| max_diff(&thetas(&ls, h), &reference)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("steps {steps:?}: errors {errs:?}, orders {orders:?}");
    // The ramp's ends are kinks the steps do not always meet (the command is a ramp sampled by the controller's
    // period, not a step boundary), so the observed order scatters about 3: every ratio within [2.5, 3.5].
    assert!(orders.iter().all(|o| (2.5..=3.5).contains(o)), "orders {orders:?}");
    // README states these orders.
    let o: Vec<String> = orders.iter().map(|x| format!("{x:.2}")).collect();
    let stated = format!("the observed order on the pressure ramp is {} between steps 10 → 1.25 ms", o.join(", "));
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    assert!(readme.contains(&stated), "README should state: {stated}");
}

#[test]
fn ros3_is_third_order_on_a_smooth_motion() {
    // The stepper alone on a smooth problem: the arm at rest as chamber 1 fills toward a constant set point
    // through the regulator's lag (no kink: the pressure stays below it), 2 s, against h = 1e-5 s. Halving h divides the
    // largest error over the run (at every 20 ms) by about 2³: every observed order within 3 ± 0.4.
    use softsmart_sim::PlantParams;
    use softsmart_sim::plant::{Inputs, State};
    let plant = PlantParams::default();
    let bend = plant.bend();
    let inp = Inputs {
        command: [0.15, 0.01, 0.01],
        obstacles: &[],
        t: 0.0,
        bend: &bend,
        pressure_rate: None,
        hysteresis: Default::default(),
    };
    let p_min = plant.regulator.p_min;
    let y0 = State { theta: plant.rest_angle(), theta_dot: 0.0, p: [p_min; 3] };
    let inp = Inputs { command: [0.15, p_min, p_min], ..inp };
    // θ at every 20 ms over 2 s.
    let run = |h: f64| {
        let per = (0.02 / h).round() as usize;
        let mut y = y0;
        (0..100)
            .map(|_| {
                for _ in 0..per {
                    y = plant.ros3_step_evaluated(&y, h, &inp).0;
                }
                y.theta
            })
            .collect::<Vec<f64>>()
    };
    let reference = run(1e-5);
    let steps = [2e-2, 1e-2, 5e-3, 2.5e-3];
    let errs: Vec<f64> = steps.iter().map(|&h| max_diff(&run(h), &reference)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("smooth motion: steps {steps:?}, errors {errs:?}, orders {orders:?}");
    assert!(orders.iter().all(|o| (2.6..=3.4).contains(o)), "orders {orders:?}");
}

fn worst(ls: &LoadedScenario) -> f64 {
    max_diff(&thetas(ls, softsmart_sim::runner::MAX_STEP), &thetas(ls, 1e-4))
}

#[test]
fn default_step_stays_within_a_tenth_of_a_micro_radian_of_the_fine_reference_for_60_s() {
    // The default 10-ms step against 1e-4 s: |Δθ| ≤ 1e-7 rad at every tick over 60 s (ROS2 at 2.5 ms kept 1e-6), open loop (the
    // identification excitation) and closed loop (SMART tracking the trapezoid without contact). With contact
    // or a switching law the comparison would test the switch, not the integrator: a 1e-9 difference can move
    // a mode change or a sign(σ) flip by one tick, after which the two runs differ by the physics of that
    // switch (see `contact_onset_is_resolved`).
    let mut ex = scenario("excitation.toml");
    ex.scenario.duration = 60.0;
    let d = worst(&ex);
    eprintln!("excitation: {d:e} rad");
    assert!(d <= 1e-7, "excitation: {d:e} rad");
    let mut free = scenario("free-smart.toml");
    free.scenario.duration = 60.0;
    let d = worst(&free);
    eprintln!("free-smart: {d:e} rad");
    assert!(d <= 1e-7, "free-smart: {d:e} rad");
}

#[test]
fn contact_onset_is_resolved() {
    // Stiff plate (2000 N/m, θ-stiffness ≈ 16 N·m/rad) until just before SMART's first mode change: the
    // contact transient at the default step is within 1e-5 rad of the fine-step run.
    let mut ls = scenario("stiff-smart.toml");
    ls.scenario.duration = 7.0;
    let d = worst(&ls);
    eprintln!("stiff contact onset: {d:e} rad");
    assert!(d <= 1e-5, "stiff contact onset: {d:e} rad");
}

/// The plate made stiffer. The steps in which the contact begins or ends are halved until the contact's torque
/// over them is below the rate tolerance: at 3·10⁶ N/m the default step's peak force is the 1-ms step's to 10⁻⁴
/// (a 5-ms step into the plate gave 13.7 N and a bounce before), and the quasi-static force converges as the
/// plate becomes rigid (10⁵ against 10⁷ N/m: within 0.5 %). At 10⁸ N/m the contact is shorter than the shortest
/// step (10 µs): the trial stops with `SimError::Unresolved` instead of going on above the tolerance.
#[test]
fn a_stiff_contact_is_resolved_and_one_too_stiff_stops_the_trial() {
    let peak = |k: f64, max_step: f64| {
        let mut ls = scenario("stiff-smart.toml");
        ls.scenario.duration = 8.0;
        ls.scenario.obstacles[0].stiffness = k;
        let opts = RunOptions { max_step, ..RunOptions::default() };
        run_trial(&ls, 0, &opts).map(|r| r.metrics.peak_contact_force_n.expect("a contact"))
    };
    let (default, fine) = (peak(3e6, 0.01).unwrap(), peak(3e6, 0.001).unwrap());
    assert!((default / fine - 1.0).abs() < 1e-4, "peak force at 3e6 N/m: {default} N, 1-ms steps {fine} N");
    let (soft, stiff) = (peak(1e5, 0.01).unwrap(), peak(1e7, 0.01).unwrap());
    assert!((stiff / soft - 1.0).abs() < 5e-3, "peak force {soft} N at 1e5 N/m, {stiff} N at 1e7 N/m");
    match peak(1e8, 0.01) {
        Err(softsmart_sim::SimError::Unresolved { t, norm, .. }) => {
            assert!(norm > 1.0 && (4.0..8.0).contains(&t), "t {t} s, norm {norm}")
        }
        other => panic!("expected the trial to stop unresolved, got {other:?}"),
    }
}

#[test]
fn release_overshoot_is_converged_at_the_default_step() {
    // The release of the stiff-obstacle SMC run is the fastest motion of the scenarios (the arm springs back
    // with the damping 15 times lower at speed). Without error control a 10-ms ROS3 step put its overshoot at
    // 0.168 rad against 0.144 rad converged; with it the default step's MPO is within 1e-6 rad of a 0.1-ms run.
    let ls =
        LoadedScenario::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join("stiff-smc.toml"))
            .unwrap();
    let mpo = |h: f64| {
        run_trial(&ls, 0, &RunOptions { max_step: h, ..RunOptions::default() }).unwrap().metrics.mpo_rad.unwrap()
    };
    let (coarse, fine) = (mpo(softsmart_sim::runner::MAX_STEP), mpo(1e-4));
    eprintln!("stiff-smc MPO: default step {coarse}, 0.1 ms {fine}");
    assert!((coarse - fine).abs() <= 1e-6, "MPO {coarse} vs {fine}");
}

#[test]
fn a_pressure_step_acts_after_the_transport_delay_as_the_first_order_lag() {
    // Open loop, chamber 1 commanded to 0.1 MPa from t = 0 (from p_min): the regulator holds p_min until the
    // transport delay d has passed, then p1 = c + (p_min − c)·e^(−(t − d)/τ_fill) exactly. The virtual rig's
    // steps must end at the command's effect (its input horizon) for the pressure to start at d and not at the
    // step around it; the reports read the steps' Hermite interpolant. At the default step the error is the
    // integrator's (≤ 2e-9 MPa), and it falls with the step as order 3 does (≥ 100× at a tenth of the step): a
    // pressure starting at the wrong instant would leave an error the step cannot shrink.
    let mut ls = scenario("ramp.toml");
    ls.scenario.duration = 5.0;
    ls.scenario.pressure_command =
        Some(softsmart_sim::scenario::PressureCommand::Ramp { from: 0.1, to: 0.1, duration: 1.0 });
    let reg = ls.scenario.plant.regulator;
    let (c, p0, d, tau) = (0.1, reg.p_min, reg.delay, reg.tau_fill);
    let worst = |max_step: f64| {
        let r = run_trial(&ls, 0, &RunOptions { max_step, ..RunOptions::default() }).unwrap();
        assert!(r.trace.rows.len() >= 400, "{} rows", r.trace.rows.len());
        r.trace
            .rows
            .iter()
            .map(|row| {
                let want = if row.t <= d { p0 } else { c + (p0 - c) * (-(row.t - d) / tau).exp() };
                (row.p1 - want).abs()
            })
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (worst(softsmart_sim::runner::MAX_STEP), worst(softsmart_sim::runner::MAX_STEP / 10.0));
    eprintln!("pressure step: largest error {coarse:e} MPa at the default step, {fine:e} at a tenth");
    assert!(coarse <= 2e-9, "largest error {coarse:e} MPa");
    assert!(fine * 100.0 <= coarse, "{coarse:e} → {fine:e} MPa");
}

fn segment(name: &str) -> softsmart_sim::segment_run::LoadedSegmentScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let mut l = softsmart_sim::segment_run::load_if_segment(&p).unwrap().unwrap();
    l.scenario.capture.theta_noise = 0.0;
    l.scenario.capture.pressure_noise = 0.0;
    l
}

fn segment_qs(l: &softsmart_sim::segment_run::LoadedSegmentScenario, max_step: f64) -> Vec<[f64; 2]> {
    use softsmart_sim::segment_run::{SegmentRunOptions, run_segment_graph};
    let opts = SegmentRunOptions { max_step, ..SegmentRunOptions::default() };
    run_segment_graph(l, 0, &opts).unwrap().trial.rows.iter().map(|r| [r.theta_x, r.theta_y]).collect()
}

fn segment_worst(l: &softsmart_sim::segment_run::LoadedSegmentScenario, max_step: f64) -> f64 {
    let (a, b) = (segment_qs(l, max_step), segment_qs(l, 1e-4));
    assert_eq!(a.len(), b.len());
    a.iter().zip(&b).map(|(x, y)| (x[0] - y[0]).hypot(x[1] - y[1])).fold(0.0, f64::max)
}

/// The 2-DOF rig's default step (ROS3 up to 10 ms with the planar rig's error control, frames and reports on the
/// steps' Hermite interpolants) against steps of at most 0.1 ms, noise off, at every tick: SMART on the whole
/// circle (45 s) and the open-loop excitation of all three chambers (64 s) within 5e-7 rad, 300 times below the
/// capture's noise (2.3e-7 and 9.8e-8 rad when written), and the wall's contact until SMART's detection within
/// 1e-6 rad (7.7e-8). The planar rig keeps 1e-7. On the circle the rows and the frames the controller reads are
/// the steps' interpolants. The rig locates the edges of the vertices' rounding, where r″ and with it C jump
/// (`segment_rig::Segment::edge_crossing`): before it did, the error control saw such a jump only when a step's second
/// stage landed past it, and the two ran 2.8e-6 and 1.0e-5 rad apart, the error rising at each edge the
/// excitation swept across a few degrees off the straight pose.
#[test]
fn the_2dof_default_step_stays_within_microradians_of_the_fine_reference() {
    let max = softsmart_sim::segment_rig::MAX_STEP;
    for (name, bound) in [("circle-smart.toml", 5e-7), ("excitation-segment.toml", 5e-7)] {
        let d = segment_worst(&segment(name), max);
        eprintln!("{name}: {d:e} rad");
        assert!(d <= bound, "{name}: {d:e} rad");
    }
    let mut wall = segment("wall-east-smart.toml");
    wall.scenario.duration = 9.2;
    let d = segment_worst(&wall, max);
    eprintln!("wall-east-smart to 9.2 s: {d:e} rad");
    assert!(d <= 1e-6, "wall-east-smart: {d:e} rad");
}

/// The 2-DOF rig's chambers follow the regulators' first-order lags from each command's effect, the regulator's
/// transport delay after the controller sent it: on the open-loop excitation (noise off, 20 s), every tick's true
/// pressures are the exact solution p = c + (p₀ − c)·e^(−(t − t_c)/τ) (τ_fill or τ_vent by the sign of c − p₀)
/// chained over the commands of the trace, within 2e-8 MPa at the default step (1.3e-8 when written: ROS3's and
/// the reports' interpolants' error, 1e-4 of the capture's pressure noise), and at least 100 times closer at a
/// tenth of it. A command taking effect at the wrong instant, or a step across an effect, would leave an error
/// of the pressure's rate times that error, which no step shrinks.
#[test]
fn the_2dof_chambers_follow_their_lags_from_each_commands_effect() {
    use softsmart_sim::segment_run::{SegmentRunOptions, run_segment_graph};
    let mut l = segment("excitation-segment.toml");
    l.scenario.duration = 20.0;
    let reg = l.scenario.plant.regulator;
    let initial = l.scenario.initial_state().unwrap().p;
    let lag = |c: f64, p: f64, dt: f64| {
        let tau = if c > p { reg.tau_fill } else { reg.tau_vent };
        c + (p - c) * (-dt / tau).exp()
    };
    let worst = |max_step: f64| {
        let opts = SegmentRunOptions { max_step, ..SegmentRunOptions::default() };
        let rows = run_segment_graph(&l, 0, &opts).unwrap().trial.rows;
        assert!(rows.len() >= 1900, "{} rows", rows.len());
        // The commands in order of their effect: each row's command from its tick plus the delay.
        let effects: Vec<(f64, [f64; 3])> = rows
            .iter()
            .map(|r| (r.t + reg.delay, [r.p1_cmd, r.p2_cmd, r.p3_cmd].map(|c| c.clamp(reg.p_min, reg.p_max))))
            .collect();
        let (mut p, mut at, mut c, mut next) = (initial, 0.0, initial, 0);
        let mut worst: f64 = 0.0;
        for r in &rows {
            while next < effects.len() && effects[next].0 <= r.t + 1e-12 {
                p = core::array::from_fn(|i| lag(c[i], p[i], effects[next].0 - at));
                (at, c) = effects[next];
                next += 1;
            }
            let want: [f64; 3] = core::array::from_fn(|i| lag(c[i], p[i], r.t - at));
            for (i, got) in [r.p1, r.p2, r.p3].iter().enumerate() {
                worst = worst.max((got - want[i]).abs());
            }
        }
        worst
    };
    let max = softsmart_sim::segment_rig::MAX_STEP;
    let (coarse, fine) = (worst(max), worst(max / 10.0));
    eprintln!("largest pressure error {coarse:e} MPa at the default step, {fine:e} at a tenth");
    assert!(coarse <= 2e-8, "largest pressure error {coarse:e} MPa");
    assert!(fine * 100.0 <= coarse, "{coarse:e} → {fine:e} MPa");
}
