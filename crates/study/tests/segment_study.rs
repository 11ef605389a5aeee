//! The 2-DOF detection study (`softsmart_study::segment`): its trials do not depend on the sharding, its figures
//! are those of its records, and a model without bounds is refused.

use softsmart_model::Model;
use softsmart_sim::segment_run::run_segment_trial;
use softsmart_study::Shard;
use softsmart_study::segment::{aggregate, run_segment_study, scenario, segment_spec};

#[test]
fn two_shards_give_the_trials_of_one_run_and_the_figures_count_them() {
    let spec = segment_spec(8, 3, None, None);
    let whole = run_segment_study(&spec, Shard::ALL, &|| {}).unwrap();
    let mut parts: Vec<_> = [Shard { index: 1, count: 2 }, Shard { index: 2, count: 2 }]
        .iter()
        .flat_map(|&s| run_segment_study(&spec, s, &|| {}).unwrap().records)
        .collect();
    parts.sort_by_key(|r| r.trial);
    let mut all = whole.records.clone();
    all.sort_by_key(|r| r.trial);
    assert_eq!(parts, all, "trial i's draws and metrics come from (seed, i) alone");
    let merged = aggregate(&spec, "1/1", parts);
    assert_eq!(serde_json::to_value(&merged).unwrap()["false_detections"], serde_json::json!(whole.false_detections));

    // The figures are the records', counted here independently.
    let walls: Vec<_> = all.iter().filter(|r| !r.draw.free()).collect();
    assert!(!walls.is_empty() && walls.len() < all.len(), "both kinds of trial among 8: {}", walls.len());
    assert_eq!(whole.contact_trials as usize, walls.len());
    assert_eq!(whole.detected as usize, walls.iter().filter(|r| r.metrics.detection_latency_s.is_some()).count());
    assert_eq!(whole.false_detections, all.iter().map(|r| r.metrics.false_detections).sum::<u32>());
    let hours: f64 = all.iter().map(|r| r.duration_s).sum::<f64>() / 3600.0;
    assert!((whole.false_detections_per_hour - f64::from(whole.false_detections) / hours).abs() < 1e-9);
    // Each wall trial's contact is one: a plane across the reach, so every wall is touched and has a contact start.
    assert!(walls.iter().all(|r| r.metrics.contact_start_s.is_some()), "{walls:?}");
    assert!(all.iter().filter(|r| r.draw.free()).all(|r| r.metrics.contact_start_s.is_none()));
}

#[test]
fn a_model_without_bounds_is_refused() {
    let mut m = Model::default();
    (m.identified.k_bound, m.identified.d_bound, m.identified.alpha_bound) = (0.0, 0.0, 0.0);
    let e = run_segment_study(&segment_spec(2, 1, None, Some(m)), Shard::ALL, &|| {}).unwrap_err();
    let e = e.to_string();
    assert!(e.contains("model.k_bound = 0 (nominal 0.4897): expected a bound > 0 and below the nominal value"), "{e}");
}

/// A weak actuator held back past a vertex is no contact (README, the 2-DOF study): trial 979 of the 1000-trial
/// study of seed 1, a free circle on a plant with α 41 % and d 46 % below the controller's nominal (the study's
/// model, the nine shared trials' spread). Past the vertex of the triangle at +y gravity pulls the arm back and
/// the weak actuator cannot pull it through as the model expects: the arm falls more than 3° behind its target
/// along the path, and with a plant less damped than the model the observer's estimate points back along the path
/// by (d − d_p)·Δv, as a contact's would. The known force along the path fell meanwhile (gravity's tangential
/// part past the vertex, the chambers' lagging pressures), and the detector's damping discount counts that fall
/// (`known_share` in `softsmart_control::segment`): before it, this trial was detected as a contact at ψ = 86°
/// and the arm stayed latched in compliance to the end.
#[test]
fn a_weak_actuator_held_back_past_a_vertex_is_no_contact() {
    use softsmart_study::segment::scenario;
    let spec = segment_spec(1000, 1, None, None);
    let l = scenario(&spec, 979);
    let nominal = l.scenario.settings.model.identified;
    let plant = l.scenario.plant.model.identified;
    assert!(plant.alpha / nominal.alpha < 0.6 && plant.d / nominal.d < 0.55, "{plant:?} against {nominal:?}");
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    let angle = |y: f64, x: f64| y.atan2(x).to_degrees();
    let (lag, psi) = t
        .rows
        .iter()
        .filter(|r| r.t > 15.0 && r.t < 25.0)
        .map(|r| (angle(r.theta_y_d, r.theta_x_d) - angle(r.theta_y, r.theta_x), angle(r.theta_y, r.theta_x)))
        .fold((f64::MIN, 0.0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(lag > 3.0 && (psi - 90.0).abs() < 10.0, "the arm at most {lag:.2}° behind, at ψ = {psi:.1}°");
    assert_eq!((t.metrics.false_detections, t.metrics.switches), (0, 0), "{:?}", t.metrics);
    assert_eq!(t.metrics.final_mode, softsmart_control::Mode::Tracking);
}

/// The detector's threshold (N·m) in the trial's settings.
fn threshold(l: &softsmart_sim::segment_run::LoadedSegmentScenario) -> f64 {
    let switching = &l.scenario.settings.switching;
    softsmart_control::detector::DetectorState::threshold(&switching.detector, switching.tracking_to_compliance_tau)
}

/// The trial's smallest bend |q| during the circle's 5-s approach (rad).
fn nearest_to_straight(t: &softsmart_sim::segment_run::SegmentTrial) -> f64 {
    t.rows.iter().filter(|r| r.t < 5.0).map(|r| r.theta_x.hypot(r.theta_y)).fold(f64::MAX, f64::min)
}

/// The trial's largest speed |q̇| during the approach, from the rows' differences (rad/s).
fn fastest_approach(t: &softsmart_sim::segment_run::SegmentTrial) -> f64 {
    let approach: Vec<_> = t.rows.iter().filter(|r| r.t < 5.0).collect();
    approach
        .windows(2)
        .map(|w| (w[1].theta_x - w[0].theta_x).hypot(w[1].theta_y - w[0].theta_y) / (w[1].t - w[0].t))
        .fold(0.0, f64::max)
}

/// A snap through the straight pose is no contact: trial 412 of the same study, a free circle from ψ0 = 266° on a
/// plant with d 41 % above the nominal. The approach from the rest pose (toward +y) passes within 0.02 rad of the
/// straight pose, the cone of the offset's gravity (`softsmart_model::segment`) flips there faster than the
/// chambers' pressures can follow, and the arm snaps across at more than 1 rad/s. Such a transient leaves
/// (d − d_p)·v·e^(−k_w·t) of the damping error in τ̃, so the detector waits longer after a faster one
/// (`settling_time`): with the 3/k_w of the planar detector it fired 0.3 s after the second snap.
#[test]
fn a_snap_through_the_straight_pose_is_no_contact() {
    use softsmart_study::segment::scenario;
    let spec = segment_spec(1000, 1, None, None);
    let l = scenario(&spec, 412);
    let nominal = l.scenario.settings.model.identified;
    assert!(l.scenario.plant.model.identified.d / nominal.d > 1.35, "{:?}", l.scenario.plant.model.identified);
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    let (nearest, fastest) = (nearest_to_straight(&t), fastest_approach(&t));
    assert!(nearest < 0.02 && fastest > 1.0, "nearest {nearest} rad, fastest {fastest} rad/s");
    assert_eq!((t.metrics.false_detections, t.metrics.switches), (0, 0), "{:?}", t.metrics);
}

/// A catch-up after a snap is no contact (README, the 2-DOF study): trial 716 of the 1000-trial study of seed 2, a
/// free circle from ψ0 = 287° whose approach passes within 0.03 rad of the straight pose (0.022 rad with the
/// straight pose rounded, 0.02 without). The arm snaps across at more than 1 rad/s,
/// falls 0.05 rad behind its target, catches up and slows back to its speed; with that slowing discounted at
/// d_bound (the identified constant's spread), the statistic passed the threshold by 1 % as the arm slowed. The
/// plant's incremental damping near its knee is far below d, and the slowing is now discounted at d: the
/// approach's statistic peaks at 0.63 of the threshold (when written), no detection, no switch.
#[test]
fn a_catch_up_after_a_snap_is_told_from_a_contact() {
    use softsmart_study::segment::scenario;
    let spec = segment_spec(1000, 2, None, None);
    let l = scenario(&spec, 716);
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    let (nearest, fastest) = (nearest_to_straight(&t), fastest_approach(&t));
    assert!(nearest < 0.03 && fastest > 1.0, "nearest {nearest} rad, fastest {fastest} rad/s");
    assert_eq!((t.metrics.false_detections, t.metrics.switches), (0, 0), "{:?}", t.metrics);
    let peak = t.rows.iter().filter(|r| r.t < 5.0).map(|r| r.statistic).fold(f64::MIN, f64::max) / threshold(&l);
    eprintln!("approach: statistic at most {peak} of the threshold");
    assert!(peak < 0.9, "approach: statistic at most {peak} of the threshold");
}

/// The false detection the default still makes in 10⁴ trials of seed 1 (README): trial 3146, a free circle of a
/// strong actuator with little damping (α 31 % above the nominal, d 35 % below), detected on the approach and
/// held in compliance to the end (compliance lets go when the change falls, and the model error that made it
/// stays while the arm is held). This test fails once it goes; README then changes with it.
#[test]
fn a_strong_actuator_with_little_damping_still_makes_a_false_detection() {
    use softsmart_study::segment::{SegmentTrialKind, draw, scenario};
    let spec = segment_spec(10_000, 1, None, None);
    let d = draw(&spec, 3146);
    let id = spec.model.identified;
    assert!(d.kind == SegmentTrialKind::Circle, "{d:?}");
    assert_eq!(((100.0 * (d.alpha / id.alpha - 1.0)).round(), (100.0 * (d.d / id.d - 1.0)).round()), (31.0, -35.0));
    let t = softsmart_sim::segment_run::run_segment_trial(&scenario(&spec, 3146), 0).unwrap();
    let first = t.rows.iter().find(|r| r.mode == 1).expect("a detection");
    assert!(first.t < 5.0, "detected at {} s", first.t);
    assert_eq!(t.metrics.false_detections, 1, "{:?}", t.metrics);
    assert_eq!(t.metrics.final_mode, softsmart_control::Mode::Compliance);
}

/// The study's trial kinds: circles at `free_share`, free reaches at [`FREE_REACH_SHARE`] of the rest, walls
/// otherwise; a free reach is its wall trial's reach and hold without the wall, every other draw the same.
#[test]
fn a_tenth_of_the_trials_reach_and_hold_with_no_wall() {
    use softsmart_study::segment::{FREE_REACH_SHARE, SegmentTrialKind, draw, scenario};
    let spec = segment_spec(3000, 5, None, None);
    let kinds: Vec<SegmentTrialKind> = (0..spec.trials).map(|i| draw(&spec, i).kind).collect();
    let share = |k: SegmentTrialKind| kinds.iter().filter(|&&x| x == k).count() as f64 / kinds.len() as f64;
    // Binomial standard errors over 3000 draws are under 0.009; the bounds are four of them.
    let reach = (1.0 - spec.free_share) * FREE_REACH_SHARE;
    assert!((share(SegmentTrialKind::Circle) - spec.free_share).abs() < 0.035, "{}", share(SegmentTrialKind::Circle));
    assert!(
        (share(SegmentTrialKind::Reach) - reach).abs() < 0.025,
        "{} against {reach}",
        share(SegmentTrialKind::Reach)
    );
    let i = kinds.iter().position(|&k| k == SegmentTrialKind::Reach).unwrap() as u32;
    let free = scenario(&spec, i);
    assert!(free.scenario.obstacles.is_empty() && draw(&spec, i).free());
    assert!(matches!(free.scenario.reference, Some(softsmart_control::segment::SegmentReferenceSpec::Reach { .. })));
    let w = kinds.iter().position(|&k| k == SegmentTrialKind::Wall).unwrap() as u32;
    assert_eq!(scenario(&spec, w).scenario.obstacles.len(), 1);
    assert!(!draw(&spec, w).free());
}

/// A soft wall is detected while the target moves: trial 44 of the 1000-trial study of seed 1 (a wall of 216 N/m, a
/// plant with α 31 % above the controller's nominal), 1.6 s after the contact began. Before the α share was read
/// from the baseline's history (`softsmart_control::segment`) it was detected at the hold, 5.1 s after; before the
/// detector read holds, never.
#[test]
fn a_soft_wall_pressed_by_a_strong_actuator_is_detected_in_the_reach() {
    use softsmart_study::segment::{SegmentTrialKind, draw, scenario};
    let spec = segment_spec(1000, 1, None, None);
    let d = draw(&spec, 44);
    let nominal = spec.model.identified.alpha;
    assert!(d.kind == SegmentTrialKind::Wall && d.stiffness < 250.0 && d.alpha / nominal > 1.25, "{d:?}");
    let t = softsmart_sim::segment_run::run_segment_trial(&scenario(&spec, 44), 0).unwrap();
    let m = &t.metrics;
    let (start, latency) = (m.contact_start_s.unwrap(), m.detection_latency_s.expect("detected"));
    // The reach of `segment::scenario` ends at 16 s.
    assert!(start + latency < 16.0 && latency < 2.0, "detected {latency} s after {start} s");
    assert!(m.contact_direction_error_rad.unwrap() < 10f64.to_radians() && m.false_detections == 0, "{m:?}");
    assert_eq!(m.final_mode, softsmart_control::Mode::Tracking);
}

/// The detector stays armed through a hold, against the target's last direction of motion, as the planar detector
/// does (it read nothing at a hold before): on the first free reach of the same study the statistic is read while
/// the target holds after the reach (16 s on), and stays below the threshold.
#[test]
fn the_hold_after_a_free_reach_is_watched() {
    use softsmart_study::segment::{SegmentTrialKind, draw, scenario};
    let spec = segment_spec(1000, 1, None, None);
    let i = (0..spec.trials).find(|&i| draw(&spec, i).kind == SegmentTrialKind::Reach).unwrap();
    let l = scenario(&spec, i);
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    let threshold = threshold(&l);
    let held: Vec<f64> = t.rows.iter().filter(|r| r.t > 16.5).map(|r| r.statistic).collect();
    let read = held.iter().filter(|&&x| x != 0.0).count();
    assert!(read > held.len() / 2, "trial {i}: the statistic read on {read} of {} held rows", held.len());
    assert!(held.iter().all(|&x| x < threshold) && t.metrics.false_detections == 0, "trial {i}: {:?}", t.metrics);
}

/// A soft wall pressed by a strong actuator (README, the 2-DOF study): trial 302 of seed 1, 206 N/m, α 40 % above
/// the controller's nominal. Its force builds slowly, and while the α share's sums read the baseline's history
/// during the onset (they waited only once the statistic, the share's discount included, stood at half the
/// threshold), the baseline's rise as the controller pushed harder read as a weak actuator's, the share rose to
/// α_m and discounted the contact: the statistic peaked at 0.67 times the threshold and the wall was missed,
/// pressed with 2.5 N. The sums now wait on the change less every discount but the share's own.
#[test]
fn a_soft_wall_pressed_by_a_strong_actuator_is_detected() {
    use softsmart_study::segment::{SegmentTrialKind, draw, scenario};
    let spec = segment_spec(1000, 1, None, None);
    let d = draw(&spec, 302);
    let nominal = spec.model.identified.alpha;
    assert!(d.kind == SegmentTrialKind::Wall, "{d:?}");
    assert_eq!((d.stiffness.round(), (100.0 * (d.alpha / nominal - 1.0)).round()), (206.0, 40.0), "{d:?}");
    let t = softsmart_sim::segment_run::run_segment_trial(&scenario(&spec, 302), 0).unwrap();
    let m = t.metrics;
    // 1.85 s, 1.11 N and 0.35° when written.
    assert!(m.detection_latency_s.is_some_and(|l| l < 2.0), "{m:?}");
    assert!(m.peak_force_n < 1.2 && m.contact_direction_error_rad.is_some_and(|e| e.to_degrees() < 1.0), "{m:?}");
}

/// The wall the default misses in 10⁴ trials of seed 1 (README): trial 8502, 214 N/m at 77 % of the reach, α 21 %
/// above the nominal. The arm reaches its target through the soft wall, pressing 1.2 N; the statistic stays just
/// below the threshold through the reach and the hold (at most 0.96 of it), and once the arm is at its target it is
/// no longer behind it, which detection asks. This test fails once the detector finds it; README then changes
/// with it.
#[test]
fn a_soft_wall_near_the_reach_end_is_still_missed() {
    use softsmart_study::segment::{SegmentTrialKind, draw, scenario};
    let spec = segment_spec(10_000, 1, None, None);
    let d = draw(&spec, 8502);
    assert!(d.kind == SegmentTrialKind::Wall && d.stiffness.round() == 214.0, "{d:?}");
    let l = scenario(&spec, 8502);
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    assert!(t.metrics.detection_latency_s.is_none() && t.metrics.switches == 0, "{:?}", t.metrics);
    let peak = t.rows.iter().map(|r| r.statistic).fold(f64::MIN, f64::max) / threshold(&l);
    eprintln!("peak statistic {peak} of the threshold, force {} N", t.metrics.peak_force_n);
    assert!((0.85..1.0).contains(&peak) && (1.1..1.25).contains(&t.metrics.peak_force_n), "{peak}, {:?}", t.metrics);
}

/// The cone's Coriolis terms grow as 1/|q| at the straight pose (`softsmart_model::segment_dynamics` with
/// `offset.straight_rounding = 0`): on it, a circle whose approach from the rest pose passes within 10⁻⁴ rad of the
/// straight pose at 1.6 rad/s (trial 52 of seed 1) has steps the error control cannot bring under its tolerance at
/// the shortest step. They are counted, in its metrics and the study's figures, and the summary says so. With the
/// default rounding (1°) the same trial has none, nor does a trial that keeps away (a wall, trial 12), and then the
/// summary is silent.
#[test]
fn steps_unresolved_near_the_straight_pose_are_counted_and_said() {
    let spec = segment_spec(300, 1, None, None);
    let mut cone = scenario(&spec, 52);
    cone.scenario.plant.model.offset.straight_rounding = 0.0;
    cone.scenario.settings.model.offset.straight_rounding = 0.0;
    let near = run_segment_trial(&cone, 0).unwrap().metrics;
    assert!(near.unresolved_steps > 0, "{near:?}");
    // The first of them where the cone is: on the approach, within 10⁻³ rad of the straight pose.
    let first = near.first_unresolved.expect("where the first unresolved step began");
    assert!(first.t_s < 5.0 && first.bend_rad < 1e-3, "{first:?}");
    let rounded = run_segment_trial(&scenario(&spec, 52), 0).unwrap().metrics;
    assert_eq!(rounded.unresolved_steps, 0, "{rounded:?}");
    let wall = run_segment_trial(&scenario(&spec, 12), 0).unwrap().metrics;
    assert_eq!(wall.unresolved_steps, 0, "{wall:?}");
    let rec = |trial: u32, metrics| softsmart_study::segment::SegmentRecord {
        trial,
        draw: softsmart_study::segment::draw(&spec, trial),
        metrics,
        duration_s: 30.0,
    };
    let said = aggregate(&spec, "1/1", vec![rec(52, near), rec(12, wall)]);
    assert_eq!(said.trials_with_unresolved_steps, 1);
    assert!(said.summary_line().ends_with("; 1 trials with integration steps unresolved at the shortest step"));
    let silent = aggregate(&spec, "1/1", vec![rec(12, wall)]);
    assert!(!silent.summary_line().contains("unresolved"), "{}", silent.summary_line());
}
