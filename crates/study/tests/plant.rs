//! The study on a lab's plant (`study detection --plant`, the file `validate-sim --fit-plant` writes): the trials
//! are that plant, its regulator drawn in a band about its own, every other draw the default study's; and a study
//! on another plant is another study, whose shards do not merge with the default's.

use softsmart_sim::PlantParams;
use softsmart_study::{Draw, REGULATOR_HALF_WIDTHS, Shard, ShardFile, StudySpec, merge, run};

/// A plant unlike the default: a fast fill (its band cut at 0.05 s), a slow vent, a long delay, its own damping at
/// speed and bending plane.
fn lab_plant() -> PlantParams {
    let mut p = PlantParams::default();
    (p.fast_damping, p.damping_knee, p.psi) = (0.05, 0.4, 5.0);
    (p.regulator.tau_fill, p.regulator.tau_vent, p.regulator.delay) = (0.2, 1.3, 0.05);
    p
}

#[test]
fn the_trials_are_the_labs_plant_with_its_regulator_drawn_about_its_own() {
    let n = 300;
    let default = StudySpec::new(n, 7, None, None);
    let lab = default.clone().with_plant(Some(lab_plant()));
    lab.validate().unwrap();
    let (r, w) = (lab_plant().regulator, REGULATOR_HALF_WIDTHS);
    let bands = [(0.05, r.tau_fill + w[0]), (r.tau_vent - w[1], r.tau_vent + w[1]), (r.delay - w[2], r.delay + w[2])];
    let mut seen = [(f64::INFINITY, f64::NEG_INFINITY); 3];
    for i in 0..n {
        let (a, b) = (default.draw(i), lab.draw(i));
        // Every other draw is the default study's, trial for trial.
        assert_eq!(Draw { regulator: a.regulator, ..b }, a, "trial {i}");
        for (j, (lo, hi)) in bands.iter().enumerate() {
            assert!(b.regulator[j] >= *lo && b.regulator[j] < *hi, "trial {i}: {:?} outside {bands:?}", b.regulator);
            seen[j] = (seen[j].0.min(b.regulator[j]), seen[j].1.max(b.regulator[j]));
        }
        let (p, p0) = (lab.scenario(i).scenario.plant, default.scenario(i).scenario.plant);
        assert_eq!((p.fast_damping, p.damping_knee, p.psi), (0.05, 0.4, 5.0));
        assert_eq!([p.regulator.tau_fill, p.regulator.tau_vent, p.regulator.delay], b.regulator);
        // k, d, α and the robot are the model file's draws, as in the default study.
        assert_eq!(p.model, p0.model, "trial {i}");
    }
    // 300 uniform draws reach within 5 % of the band's width of either end (a miss has odds 0.95³⁰⁰ ≈ 2·10⁻⁷).
    for ((lo, hi), (min, max)) in bands.iter().zip(seen) {
        assert!(min - lo < 0.05 * (hi - lo) && hi - max < 0.05 * (hi - lo), "{min}..{max} in {lo}..{hi}");
    }
    // An invalid plant is refused, naming the field.
    let mut bad = lab_plant();
    bad.regulator.tau_vent = 0.0;
    let e = default.with_plant(Some(bad)).validate().unwrap_err().to_string();
    assert!(e.contains("plant") && e.contains("tau_vent"), "{e}");
}

#[test]
fn a_study_on_another_plant_is_another_study() {
    let default = StudySpec::new(6, 3, None, None);
    let lab = default.clone().with_plant(Some(lab_plant()));
    // The default spec's JSON is as it was before plants could be given; the lab's names its plant.
    let (j0, j1) = (serde_json::to_value(&default).unwrap(), serde_json::to_value(&lab).unwrap());
    assert!(j0.get("plant").is_none() && j1["plant"]["regulator"]["tau_vent"] == 1.3, "{j1}");
    let (s1, s2) = (Shard { index: 1, count: 2 }, Shard { index: 2, count: 2 });
    let a = ShardFile::new(default.clone(), s1, run(&default, s1, &|| {}).unwrap());
    let b = ShardFile::new(lab.clone(), s2, run(&lab, s2, &|| {}).unwrap());
    let e = merge(&[("default/1".into(), a), ("lab/2".into(), b)]).unwrap_err();
    assert!(e.to_string().contains("another study"), "{e}");
    // Its own two shards merge.
    let b1 = ShardFile::new(lab.clone(), s1, run(&lab, s1, &|| {}).unwrap());
    let b2 = ShardFile::new(lab.clone(), s2, run(&lab, s2, &|| {}).unwrap());
    let (spec, records) = merge(&[("lab/1".into(), b1), ("lab/2".into(), b2)]).unwrap();
    assert_eq!((spec, records.len()), (lab, 6));
}
