//! The 2-DOF detection study (`softsmart_study::segment`): its trials do not depend on the sharding, its figures
//! are those of its records, and a model without bounds is refused.

use softsmart_model::Model;
use softsmart_study::Shard;
use softsmart_study::segment::{aggregate, run_segment_study, segment_spec};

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
    let walls: Vec<_> = all.iter().filter(|r| !r.draw.free).collect();
    assert!(!walls.is_empty() && walls.len() < all.len(), "both kinds of trial among 8: {}", walls.len());
    assert_eq!(whole.contact_trials as usize, walls.len());
    assert_eq!(whole.detected as usize, walls.iter().filter(|r| r.metrics.detection_latency_s.is_some()).count());
    assert_eq!(whole.false_detections, all.iter().map(|r| r.metrics.false_detections).sum::<u32>());
    let hours: f64 = all.iter().map(|r| r.duration_s).sum::<f64>() / 3600.0;
    assert!((whole.false_detections_per_hour - f64::from(whole.false_detections) / hours).abs() < 1e-9);
    // Each wall trial's contact is one: a plane across the reach, so every wall is touched and has a contact start.
    assert!(walls.iter().all(|r| r.metrics.contact_start_s.is_some()), "{walls:?}");
    assert!(all.iter().filter(|r| r.draw.free).all(|r| r.metrics.contact_start_s.is_none()));
}

#[test]
fn a_model_without_bounds_is_refused() {
    let mut m = Model::default();
    (m.identified.k_bound, m.identified.d_bound, m.identified.alpha_bound) = (0.0, 0.0, 0.0);
    let e = run_segment_study(&segment_spec(2, 1, None, Some(m)), Shard::ALL, &|| {}).unwrap_err();
    assert!(e.to_string().contains("model.k_bound = 0: expected a bound > 0 and below the nominal value"), "{e}");
}

/// What a false detection of the 2-DOF default looks like (README, the 2-DOF study): trial 979 of the 1000-trial
/// study of seed 1, a free circle on a plant with α 41 % and d 46 % below the controller's nominal (the study's
/// model, the nine shared trials' spread). Before the vertex of the triangle at +y the arm runs ahead of its target
/// (gravity pulls it into the vertex's rounding); past it, gravity pulls it back and the weak actuator cannot pull
/// it through as the model expects: the arm falls more than 1° behind its target along the path, and the observer's
/// estimate points back along the path, as a contact's would. The detection comes within 10° of the vertex, its
/// direction within 20° of the path's reverse. This test fails once the detector tells the two apart; README then
/// changes with it.
#[test]
fn a_weak_actuator_held_back_past_a_vertex_is_detected_as_a_contact() {
    use softsmart_study::segment::scenario;
    let spec = segment_spec(1000, 1, None, None);
    let l = scenario(&spec, 979);
    let nominal = l.scenario.settings.model.identified;
    let plant = l.scenario.plant.model.identified;
    assert!(plant.alpha / nominal.alpha < 0.6 && plant.d / nominal.d < 0.55, "{plant:?} against {nominal:?}");
    let t = softsmart_sim::segment_run::run_segment_trial(&l, 0).unwrap();
    assert_eq!(t.metrics.false_detections, 1, "{:?}", t.metrics);
    let i = t.rows.iter().position(|r| r.mode == 1).expect("a detection");
    let r = &t.rows[i];
    let angle = |y: f64, x: f64| y.atan2(x).to_degrees();
    let (psi, psi_d) = (angle(r.theta_y, r.theta_x), angle(r.theta_y_d, r.theta_x_d));
    assert!((psi - 90.0).abs() < 10.0, "detected at ψ = {psi}°");
    assert!(psi_d - psi > 1.0, "the arm {:.2}° behind its target", psi_d - psi);
    // The path runs counterclockwise: its direction at ψ_d is ψ_d + 90°, its reverse ψ_d − 90°.
    let reverse = (angle(r.direction_y, r.direction_x) - (psi_d - 90.0) + 540.0) % 360.0 - 180.0;
    assert!(reverse.abs() < 20.0, "direction {reverse}° from the path's reverse");
    // Half a second before, past the vertex's rounding on the other side, the arm ran ahead of its target.
    let before = &t.rows[i - 50];
    assert!(angle(before.theta_y_d, before.theta_x_d) < angle(before.theta_y, before.theta_x), "{before:?}");
}
