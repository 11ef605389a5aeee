//! Plants drawn like the model file's trials (`--plants trials`): the per-trial fits' log-normal spread, k, d and α
//! moving together as the trials' do, against the bounds' independent draws.

use softsmart_model::{Model, TrialSpread};
use softsmart_study::{Plants, Shard, ShardFile, StudySpec, merge, run};

/// Nine trials whose k, d and α share a common scale, as the shared trials' fits do (their ln k and ln α correlate
/// at 0.98), each with a little of its own.
fn trials() -> Vec<[f64; 3]> {
    (0..9)
        .map(|i| {
            let scale = 1.0 + 0.12 * (i as f64 - 4.0);
            let own = 1.0 + 0.02 * ((i * 7 % 5) as f64 - 2.0);
            [0.58 * scale, 1.14 * scale * own, 1.72 * scale / own]
        })
        .collect()
}

fn spec(plants: Plants, trials: u32) -> StudySpec {
    let mut model = Model::default();
    model.identified.trial_spread = TrialSpread::of(&self::trials());
    StudySpec::new(trials, 11, None, Some(model)).with_plants(plants)
}

/// Sample mean and covariance of (ln k, ln d, ln α) over `n` draws.
fn moments(s: &StudySpec, n: u32) -> ([f64; 3], [[f64; 3]; 3]) {
    let x: Vec<[f64; 3]> = (0..n).map(|i| s.draw(i)).map(|d| [d.k.ln(), d.d.ln(), d.alpha.ln()]).collect();
    let mut mean = [0.0; 3];
    x.iter().for_each(|v| (0..3).for_each(|i| mean[i] += v[i] / n as f64));
    let mut cov = [[0.0; 3]; 3];
    for v in &x {
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += (v[i] - mean[i]) * (v[j] - mean[j]) / (n - 1) as f64;
            }
        }
    }
    (mean, cov)
}

/// 20 000 draws have the trials' log-normal spread: each mean within 4 standard errors (σ/√n), each variance and
/// covariance within 5 % of the diagonal's (the sample covariance's standard error is about √(2/n) = 1 % of it), so
/// ln k and ln α correlate as the trials' do (0.97), where the bounds' draws do not correlate at all (|r| < 0.03:
/// 4/√n).
#[test]
fn plants_like_the_trials_have_the_trials_spread_and_the_bounds_none() {
    let n = 20_000;
    let s = spec(Plants::Trials, n);
    s.validate().unwrap();
    let t = s.model.identified.trial_spread.unwrap();
    let (mean, cov) = moments(&s, n);
    for i in 0..3 {
        let se = (t.log_cov[i][i] / n as f64).sqrt();
        assert!((mean[i] - t.log_mean[i]).abs() < 4.0 * se, "mean {i}: {} against {}", mean[i], t.log_mean[i]);
        for j in 0..3 {
            let scale = (t.log_cov[i][i] * t.log_cov[j][j]).sqrt();
            assert!((cov[i][j] - t.log_cov[i][j]).abs() < 0.05 * scale, "cov ({i}, {j}): {cov:?} against {t:?}");
        }
    }
    let r = |c: &[[f64; 3]; 3]| c[0][2] / (c[0][0] * c[2][2]).sqrt();
    assert!(r(&t.log_cov) > 0.95 && (r(&cov) - r(&t.log_cov)).abs() < 0.01, "{} against {}", r(&cov), r(&t.log_cov));
    let (_, boxed) = moments(&spec(Plants::Bounds, n), n);
    assert!(r(&boxed).abs() < 0.03, "the bounds' draws correlate at {}", r(&boxed));
    // Every plant is a plant: k, d, α finite and positive.
    assert!((0..n).map(|i| s.draw(i)).all(|d| [d.k, d.d, d.alpha].iter().all(|v| v.is_finite() && *v > 0.0)));
}

/// The way of drawing is part of the study: the other draws of a trial are the same either way (the stream gives
/// the plant's three values first), a model file without the spread is refused with the field named, and shards
/// of the two ways do not merge.
#[test]
fn drawing_like_the_trials_is_another_study_and_needs_the_spread() {
    let (a, b) = (spec(Plants::Trials, 4), spec(Plants::Bounds, 4));
    let (da, db) = (a.draw(2), b.draw(2));
    assert_ne!((da.k, da.d, da.alpha), (db.k, db.d, db.alpha));
    assert_eq!((da.free, da.theta_noise, da.ramp, da.stiffness), (db.free, db.theta_noise, db.ramp, db.stiffness));
    let mut bare = a.clone();
    bare.model.identified.trial_spread = None;
    let e = bare.validate().unwrap_err().to_string();
    assert!(e.contains("model.identified.trial_spread") && e.contains("identify"), "{e}");
    let shard = |s: &StudySpec, i| {
        let sh = Shard { index: i, count: 2 };
        (format!("{:?}-{i}", s.plants), ShardFile::new(s.clone(), sh, run(s, sh, &|| {}).unwrap()))
    };
    let e = merge(&[shard(&a, 1), shard(&b, 2)]).unwrap_err().to_string();
    assert!(e.contains("another study"), "{e}");
    assert!(merge(&[shard(&a, 1), shard(&a, 2)]).is_ok());
}

/// The 2-DOF study draws its plants the same way: a trial's k, d, α are those of the planar study's same trial (one
/// draw, after the first uniform of the trial's stream), and so differ from the bounds' draws; its spec says how.
#[test]
fn the_2dof_study_draws_plants_like_the_trials_too() {
    let planar = spec(Plants::Trials, 8);
    let seg = softsmart_study::segment::segment_spec(8, 11, None, Some(planar.model)).with_plants(Plants::Trials);
    let bounds = seg.clone().with_plants(Plants::Bounds);
    for i in 0..8 {
        let (a, b, c) =
            (softsmart_study::segment::draw(&seg, i), planar.draw(i), softsmart_study::segment::draw(&bounds, i));
        assert_eq!((a.k, a.d, a.alpha), (b.k, b.d, b.alpha), "trial {i}");
        assert_ne!((a.k, a.d, a.alpha), (c.k, c.d, c.alpha), "trial {i}");
    }
}

/// On plants drawn like the trials the study also sweeps `change` discounting the trials' spread
/// (`discount = "trials"`); on the bounds' plants it does not. The trials' discount is smaller here (the trials
/// move together), so on every trial and threshold it fires no later than the bounds' (an invariant: it subtracts
/// less from the same statistic); what is not given is how it does: on these 60 trials SMART switching with it
/// detects more contacts than with the bounds' discount, and fires in no free trial.
#[test]
fn the_trials_discount_is_swept_on_plants_like_the_trials() {
    use softsmart_control::detector::{Detector, Discount};
    let names = |p| softsmart_study::sweeps_for(p).iter().map(|s| s.name).collect::<Vec<_>>();
    assert_eq!(names(Plants::Bounds), softsmart_study::sweeps().iter().map(|s| s.name).collect::<Vec<_>>());
    let base = softsmart_study::sweeps().len();
    assert_eq!(names(Plants::Trials)[base..], ["change-1deg-trials", "change-2deg-trials"]);
    let s = spec(Plants::Trials, 60);
    let recs = run(&s, Shard { index: 1, count: 1 }, &|| {}).unwrap();
    let sweeps = softsmart_study::sweeps_for(Plants::Trials);
    let at = |name: &str| sweeps.iter().position(|s| s.name == name).unwrap();
    for (bounds, trials) in
        [(at("change-1deg"), at("change-1deg-trials")), (at("change-2deg"), at("change-2deg-trials"))]
    {
        assert_eq!(sweeps[trials].detector.discount(), Discount::Trials);
        for r in &recs {
            for (b, t) in r.fired[bounds].iter().zip(&r.fired[trials]) {
                assert!(t.is_some() || b.is_none(), "trial {}: the bounds' fired, the trials' not", r.index);
                if let (Some(b), Some(t)) = (b, t) {
                    assert!(t <= b, "trial {}: {t} after {b}", r.index);
                }
            }
        }
    }
    let smart = |discount| {
        let mut settings = s.settings;
        if let Detector::Change { discount: d, .. } = &mut settings.switching.detector {
            *d = discount;
        }
        let spec = StudySpec::new(60, 11, Some(settings), Some(s.model)).with_plants(Plants::Trials);
        let recs = run(&spec, Shard { index: 1, count: 1 }, &|| {}).unwrap();
        softsmart_study::aggregate(&spec, "1/1", &recs).smart
    };
    let (bounds, trials) = (smart(Discount::Bounds), smart(Discount::Trials));
    assert_eq!(trials.detector.discount(), Discount::Trials);
    assert!(trials.detected > bounds.detected && trials.false_detections == 0, "{bounds:?} against {trials:?}");
    eprintln!(
        "SMART detects {}/{} discounting the bounds, {}/{} the trials",
        bounds.detected, bounds.contact_trials, trials.detected, trials.contact_trials
    );
}

/// `settings/change-trials.toml` is SMART's default detector with only the discount changed, checked against the
/// model it runs on: with a model file carrying the trials' spread it loads; with one without, it is refused,
/// naming the settings file and the setting.
#[test]
fn the_trials_discount_settings_need_a_model_with_the_spread() {
    use softsmart_control::detector::{Detector, Discount};
    use softsmart_study::StudyFiles;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let settings = root.join("settings/change-trials.toml");
    let dir = std::env::temp_dir().join(format!("softsmart-trials-discount-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (with, without) = (dir.join("with.toml"), dir.join("without.toml"));
    let model = spec(Plants::Trials, 1).model;
    std::fs::write(&with, toml::to_string(&model).unwrap()).unwrap();
    let bare = softsmart_model::Model {
        identified: softsmart_model::Identified { trial_spread: None, ..model.identified },
        ..model
    };
    std::fs::write(&without, toml::to_string(&bare).unwrap()).unwrap();
    fn files<'a>(settings: &'a std::path::Path, model: &'a std::path::Path) -> StudyFiles<'a> {
        StudyFiles { settings: Some(settings), model: Some(model), plant: None, plants: Plants::Trials }
    }
    let s = StudySpec::from_files(10, 1, files(&settings, &with)).unwrap();
    let default = softsmart_study::default_settings();
    assert_eq!(s.settings.switching.detector.discount(), Discount::Trials);
    let Detector::Change { memory_angle, threshold, .. } = s.settings.switching.detector else { panic!() };
    assert_eq!(Detector::change(memory_angle, threshold), default.switching.detector);
    assert_eq!(s.settings.observer, default.observer);
    let e = StudySpec::from_files(10, 1, StudyFiles { plants: Plants::Bounds, ..files(&settings, &without) })
        .unwrap_err()
        .to_string();
    assert!(e.contains("change-trials.toml") && e.contains("switching.detector.discount"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
