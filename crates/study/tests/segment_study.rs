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
