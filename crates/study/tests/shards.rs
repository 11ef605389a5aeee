//! The study's shards: trial draws that do not depend on the sharding, four merged shards equal to one run,
//! and clear refusals of shards that do not belong together.

use softsmart_model::Model;
use softsmart_study::{Shard, ShardFile, StudySpec, aggregate, merge, run};

fn spec(trials: u32, seed: u64) -> StudySpec {
    // The paper's model with half its bounds (k 0.49 ± 0.22, d 0.86 ± 0.33, α 1.26 ± 0.51).
    let mut model = Model::default();
    model.identified.k_bound *= 0.5;
    model.identified.d_bound *= 0.5;
    model.identified.alpha_bound *= 0.5;
    StudySpec {
        trials,
        seed,
        settings: Default::default(),
        model,
        plants: Default::default(),
        free_share: 0.3,
        plant: None,
    }
}

#[test]
fn four_merged_shards_equal_one_run_and_draws_ignore_the_sharding() {
    let s = spec(24, 7);
    let all = run(&s, Shard::ALL, &|| {}).unwrap();
    let one = aggregate(&s, "1/1", &all);
    let shards: Vec<(String, ShardFile)> = (1..=4)
        .map(|i| {
            let sh = Shard { index: i, count: 4 };
            (format!("s{i}"), ShardFile::new(s.clone(), sh, run(&s, sh, &|| {}).unwrap()))
        })
        .collect();
    let (spec_m, recs) = merge(&shards).unwrap();
    let merged = aggregate(&spec_m, "1/1", &recs);
    assert_eq!(merged, one);
    // Trial 5 is drawn the same whether alone in shard 2/4 or among all.
    assert_eq!(s.draw(5), spec(24, 7).draw(5));
    assert_ne!(s.draw(5), spec(24, 8).draw(5), "another seed, another trial");
    // Both kinds of trial are there, and the default point is one of the sweep's.
    let d = &one.default;
    assert!(d.point.contact_trials > 0 && d.point.free_trials > 0, "{d:?}");
    assert_eq!(d.point.contact_trials + d.point.free_trials, 24);
    // SMART's own pass covers the same trials.
    assert_eq!((one.smart.contact_trials, one.smart.free_trials), (d.point.contact_trials, d.point.free_trials));
    assert!(one.smart.detected + one.smart.false_detections <= 24 && one.smart.back_in_tracking <= 24);
    // Every point carries the exact bounds of its own counts, and 24 trials bound little: a detection probability
    // of at most 1 − 0.05^{1/n} below the estimate, a false-detection rate well above 0 per hour.
    use softsmart_study::bounds::{CONFIDENCE, proportion_lower, proportion_upper};
    for p in one.detectors.iter().flat_map(|d| &d.operating_points) {
        assert_eq!(p.detected_lower95, Some(proportion_lower(p.detected, p.contact_trials, CONFIDENCE)));
        // The latency's intervals bracket its quantiles where the sample gives both ends.
        let iv = p.latency_interval95_s.unwrap();
        for ((lo, hi), q) in [(iv.p50, p.latency_s.p50), (iv.p90, p.latency_s.p90)] {
            if let (Some(lo), Some(hi), Some(q)) = (lo, hi, q) {
                assert!(lo <= q && q <= hi, "{p:?}");
            }
        }
        let hi = p.false_detections_per_hour_upper95.unwrap();
        assert!(hi > p.false_detections_per_hour && hi > 1.0, "{p:?}");
    }
    let m = &one.smart;
    assert_eq!(m.detected_lower95, Some(proportion_lower(m.detected, m.contact_trials, CONFIDENCE)));
    assert_eq!(m.false_detection_share_upper95, Some(proportion_upper(m.false_detections, 24, CONFIDENCE)));
    assert!(m.detected_lower95.unwrap() < 0.95, "{m:?}");
    // A record's free-motion peak is what its false detections follow: a detector fired before the contact (or in
    // free motion) at exactly the thresholds at or below its peak; and the study's floor is the largest peak.
    let sweeps = softsmart_study::sweeps();
    let mut falses = 0;
    for r in &all {
        for (k, sw) in sweeps.iter().enumerate() {
            for (j, th) in sw.thresholds.iter().enumerate() {
                let fired_falsely = r.fired[k][j].is_some_and(|t| r.free || t < 0.0);
                falses += u32::from(fired_falsely);
                assert_eq!(
                    fired_falsely,
                    r.free_peak[k].is_some_and(|p| p >= *th),
                    "trial {} {} {th}",
                    r.index,
                    sw.name
                );
            }
        }
    }
    assert!(falses > 0, "some point has a false detection, so the test tells the two apart");
    // The ROC curves: per detector, its points' expected false detections per hour (at least the count's rate) and
    // p90 latency, those under the plot's floor left out.
    let roc = one.roc();
    for ((name, pts), d) in roc.iter().zip(&one.detectors) {
        let want: Vec<(f64, f64)> = (d.operating_points.iter())
            .filter_map(|p| Some((p.expected_false_per_hour?, p.latency_s.p90?)))
            .filter(|p| p.0 >= softsmart_study::ROC_FLOOR_PER_HOUR)
            .collect();
        assert_eq!((name, pts), (&d.name, &want));
        for p in d.operating_points.iter().filter(|p| p.expected_false_per_hour.is_some()) {
            assert!(p.expected_false_per_hour.unwrap() >= p.false_detections_per_hour * (1.0 - 1e-12), "{p:?}");
        }
    }
    assert!(roc.iter().map(|c| c.1.len()).sum::<usize>() > 0);
    for (k, d) in one.detectors.iter().enumerate() {
        let top = all.iter().filter_map(|r| r.free_peak[k]).reduce(f64::max);
        assert_eq!(d.free_peak_max, top);
        let peaks: Vec<f64> = all.iter().filter_map(|r| r.free_peak[k]).collect();
        for p in &d.operating_points {
            assert_eq!(p.false_detections == 0, top.is_none_or(|t| p.threshold_nm > t), "{} {p:?}", d.name);
            assert_eq!(p.expected_false, Some(softsmart_study::tail::expected_false(&peaks, p.threshold_nm)));
            let (e, eu) = (p.expected_false.unwrap(), p.expected_false_upper95.unwrap());
            assert!(e >= f64::from(p.false_detections) && eu >= e, "{} {p:?}", d.name);
        }
    }
}

#[test]
fn a_higher_contact_torque_is_reached_later_and_by_fewer_contacts() {
    // The plant's contact torque is continuous from zero at touch-down: in every contact trial it reaches a
    // level no sooner than any lower level, so over the trials the count of contacts reaching a level cannot
    // grow with the level, and neither can the median time shrink (nearest rank over nested samples).
    let s = spec(40, 3);
    let recs = run(&s, Shard::ALL, &|| {}).unwrap();
    for r in recs.iter().filter(|r| !r.free) {
        let t: Vec<f64> = r.torque_reached_s.iter().map_while(|x| *x).collect();
        assert!(t.windows(2).all(|w| w[0] <= w[1]), "trial {}: {t:?}", r.index);
        assert!(r.torque_reached_s[t.len()..].iter().all(Option::is_none), "trial {}: a gap", r.index);
        assert!(t.first().is_none_or(|&x| x >= 0.0), "trial {}: reached before the contact", r.index);
    }
    let study = aggregate(&s, "1/1", &recs);
    let levels = &study.contact_torque_reached;
    assert!(levels.windows(2).all(|w| w[1].reached <= w[0].reached), "{levels:?}");
}

#[test]
fn bad_shards_and_specs_are_refused() {
    for bad in ["0/4", "5/4", "a/b", "3", "1/0"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
    assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
    let a = spec(8, 1);
    let b = spec(8, 2);
    let ra = run(&a, Shard { index: 1, count: 2 }, &|| {}).unwrap();
    let rb = run(&b, Shard { index: 2, count: 2 }, &|| {}).unwrap();
    let e = merge(&[
        ("a".into(), ShardFile::new(a.clone(), Shard { index: 1, count: 2 }, ra.clone())),
        ("b".into(), ShardFile::new(b, Shard { index: 2, count: 2 }, rb)),
    ])
    .unwrap_err();
    assert!(e.to_string().contains("another study"), "{e}");
    let e = merge(&[("a".into(), ShardFile::new(a.clone(), Shard { index: 1, count: 2 }, ra))]).unwrap_err();
    assert!(e.to_string().contains("in no shard"), "{e}");
    let mut no_bounds = spec(8, 1);
    no_bounds.model.identified.k_bound = 0.0;
    let e = run(&no_bounds, Shard::ALL, &|| {}).unwrap_err();
    assert!(e.to_string().contains("model.k_bound"), "{e}");
}

/// A study of another robot (`--model` of a 0.25-m, 0.5-kg segment of the hysteresis class): every trial's plant is
/// that robot, its geometry, offset and class, with k, d, α drawn within the file's bounds, planar and 2-DOF alike
/// (the plants were the authors' robot with the drawn k, d, α).
#[test]
fn the_plants_are_the_model_files_robot() {
    let mut model = spec(4, 3).model;
    model.geometry = softsmart_model::Geometry { mass: 0.5, length: 0.25, ..Default::default() };
    model.terms = softsmart_model::Terms { k_h: 0.05, play: 0.02, ..Default::default() };
    let s = StudySpec::new(4, 3, None, Some(model));
    for i in 0..4 {
        let planar = s.scenario(i).scenario.plant.model;
        assert_eq!((planar.geometry, planar.terms, planar.offset), (model.geometry, model.terms, model.offset));
        let d = s.draw(i);
        assert_eq!((planar.identified.k, planar.identified.d, planar.identified.alpha), (d.k, d.d, d.alpha));
        let seg =
            softsmart_study::segment::scenario(&softsmart_study::segment::segment_spec(4, 3, None, Some(model)), i);
        let m = seg.scenario.plant.model;
        assert_eq!((m.geometry, m.terms, m.offset.triangle), (model.geometry, model.terms, model.offset.triangle));
    }
}

/// Shard `i` of 2 of the study `s`, run.
fn half(s: &StudySpec, i: u32) -> ShardFile {
    let sh = Shard { index: i, count: 2 };
    ShardFile::new(s.clone(), sh, run(s, sh, &|| {}).unwrap())
}

/// Shards written by a version before the free-motion peaks (records without them) do not merge with this version's:
/// the peaks' figures would come from some of the trials only. Each is named.
#[test]
fn shards_with_and_without_free_motion_peaks_do_not_merge() {
    let s = spec(8, 7);
    let shard = |i: u32| half(&s, i);
    let mut old = shard(2);
    old.records.iter_mut().for_each(|r| r.free_peak.clear());
    let old = ShardFile::new(old.spec, old.shard, old.records);
    let e = merge(&[("new".into(), shard(1)), ("old".into(), old.clone())]).unwrap_err().to_string();
    assert!(e.starts_with("old: ") && e.contains("with and without free-motion peaks"), "{e}");
    // Two shards of the earlier version merge, as before, with figures that have no peaks to read.
    let mut old1 = shard(1);
    old1.records.iter_mut().for_each(|r| r.free_peak.clear());
    let old1 = ShardFile::new(old1.spec, old1.shard, old1.records);
    let (spec_m, recs) = merge(&[("a".into(), old1), ("b".into(), old)]).unwrap();
    assert!(aggregate(&spec_m, "1/1", &recs).detectors.iter().all(|d| d.free_peak_max.is_none()));
}

/// Shards of a version that swept other detectors (before `change-2deg-knee`: its column missing) do not merge with
/// this version's, nor alone: their columns would be read against this version's detectors. The shard is named.
#[test]
fn shards_of_another_versions_detectors_do_not_merge() {
    let s = spec(8, 7);
    let shard = |i: u32| half(&s, i);
    let knee = softsmart_study::sweeps().iter().position(|d| d.name == "change-2deg-knee").unwrap();
    let mut old = shard(2);
    for r in &mut old.records {
        r.fired.remove(knee);
        r.peak_force_n.remove(knee);
        r.free_peak.remove(knee);
    }
    let old = ShardFile::new(old.spec, old.shard, old.records);
    let n = softsmart_study::sweeps().len();
    for shards in [vec![("new".into(), shard(1)), ("old".into(), old.clone())], vec![("old".into(), old)]] {
        let e = merge(&shards).unwrap_err().to_string();
        assert!(
            e.starts_with("old: ")
                && e.contains(&format!("records of {} detectors, where this version sweeps {n}", n - 1)),
            "{e}"
        );
    }
}

/// SMART per band of obstacle stiffness: the bands partition the contact trials by their drawn stiffness, with
/// SMART's own detections, latencies and forces; the contact torque's time to SMART's threshold is the records'.
/// That a stiffer obstacle loads the threshold sooner is checked at 1000 trials, where the bands hold enough
/// contacts (`crates/cli/tests/readme.rs`, `detection_study_figures`).
#[test]
fn the_stiffness_bands_partition_the_contacts_by_their_draws() {
    let s = spec(40, 5);
    let recs = run(&s, Shard::ALL, &|| {}).unwrap();
    let study = aggregate(&s, "1/1", &recs);
    let bands = &study.smart_by_stiffness;
    let edges = softsmart_study::STIFFNESS_BANDS;
    assert_eq!(bands.len(), edges.len() - 1);
    let sum = |f: fn(&softsmart_study::StiffnessBand) -> u32| bands.iter().map(f).sum::<u32>();
    assert_eq!(sum(|b| b.contact_trials), study.smart.contact_trials);
    assert_eq!(sum(|b| b.detected), study.smart.detected);
    // SMART's default threshold (0.015 N·m) is one of the torque levels: every band says when it was reached.
    let level = softsmart_study::TORQUE_LEVELS.iter().position(|&l| l == 0.015).expect("a torque level");
    for (b, e) in bands.iter().zip(edges.windows(2)) {
        assert_eq!(b.stiffness_n_per_m, [e[0], e[1]]);
        let mine: Vec<_> = recs
            .iter()
            .filter(|r| !r.free)
            .filter(|r| {
                (e[0]..=e[1]).contains(&s.draw(r.index).stiffness) && (e[1] == 2e4 || s.draw(r.index).stiffness < e[1])
            })
            .collect();
        assert_eq!(b.contact_trials as usize, mine.len(), "{b:?}");
        let latest = mine.iter().filter_map(|r| r.smart.fired.filter(|&t| t >= 0.0)).reduce(f64::max);
        assert_eq!(b.latency_s.max, latest);
        let force = mine.iter().map(|r| r.smart.peak_force_n).reduce(f64::max);
        assert_eq!(b.peak_force_n.max, force);
        let torque = mine.iter().filter_map(|r| r.torque_reached_s[level]).reduce(f64::max);
        assert_eq!(b.torque_at_threshold_s.as_ref().map(|t| t.max), Some(torque));
    }
    assert!(bands.iter().filter(|b| b.contact_trials > 0).count() >= 3, "{bands:?}");
    // A detector whose statistic is not a torque has no such level.
    let mut stall = s.clone();
    stall.settings.switching.detector =
        softsmart_control::detector::Detector::Stall { stall_rate: 0.02, reference_rate: 0.05, hold: 1.0 };
    let b = aggregate(&stall, "1/1", &recs).smart_by_stiffness;
    assert!(b.iter().all(|b| b.torque_at_threshold_s.is_none()));
}
