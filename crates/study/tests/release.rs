//! SMART lets go of a contact once it is gone, and not before: on the default study's trials (seed 7) whose
//! plants are far from the nominal model, with small contacts — the two that stayed in compliance to the end
//! before the kinematic release (`DetectorState::released`) — and on one with a soft obstacle that the level
//! and halving tests hold through its whole contact; and on the five trials of seed 1's 10⁴ whose arm, back in
//! tracking after its release, was detected again with no obstacle there as θ_d turned back.

use softsmart_control::Mode;
use softsmart_sim::scenario::Drive;
use softsmart_sim::{RunOptions, run_trial};
use softsmart_study::StudySpec;

/// SMART on trial `i` of the default study with seed 7: per tick (t, mode code), and when the obstacle goes (s).
fn smart_modes(i: u32) -> (Vec<(f64, u8)>, f64) {
    smart_modes_of(1000, 7, i)
}

/// [`smart_modes`] of trial `i` of a study of `trials` trials with `seed`.
fn smart_modes_of(trials: u32, seed: u64, i: u32) -> (Vec<(f64, u8)>, f64) {
    let spec = StudySpec::new(trials, seed, None, None);
    let mut ls = spec.scenario(i);
    ls.scenario.controller = Drive::Smart;
    let removed = ls.scenario.obstacles[0].remove_at.expect("the study removes its obstacles");
    let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
    let modes = r.trace.rows.iter().map(|row| (row.t, row.mode)).collect();
    (modes, removed)
}

#[test]
fn compliance_holds_while_the_contact_lasts_and_lets_go_once_it_is_gone() {
    let (tracking, compliance, recovery) = (Mode::Tracking.code(), Mode::Compliance.code(), Mode::Recovery.code());
    for i in [218, 675, 678] {
        let (modes, removed) = smart_modes(i);
        let first_compliance = modes.iter().find(|m| m.1 == compliance).expect("detected").0;
        assert!(first_compliance < removed, "trial {i}: detected at {first_compliance} s, before {removed} s");
        // Every compliance → recovery switch comes after the obstacle went, within 3 s, and the trial ends in
        // tracking.
        let releases: Vec<f64> =
            modes.windows(2).filter(|w| w[0].1 == compliance && w[1].1 == recovery).map(|w| w[1].0).collect();
        assert!(!releases.is_empty(), "trial {i}: never released");
        for t in &releases {
            assert!(
                *t > removed && *t < removed + 3.0,
                "trial {i}: released at {t} s, the obstacle gone at {removed} s"
            );
        }
        assert_eq!(modes.last().unwrap().1, tracking, "trial {i} ends in mode {}", modes.last().unwrap().1);
    }
}

/// Seed 1's 10⁴ trials 4037, 4833, 5617, 7915 and 8986: plants at the box's soft, damped, weak corner (k ≈ 0.44,
/// d ≈ 1.65, α ≈ 1.05). Back in tracking after the release, the arm overshot the hold while its regulator vented,
/// was carried on past θ_d as θ_d turned back, and was detected there with no obstacle, then held in compliance to
/// the end. The `change` detector now waits out an arm still carried on the way it went before θ_d turned: each
/// trial detects its contact before the obstacle goes, enters compliance only then, and ends in tracking.
#[test]
fn an_arm_carried_on_past_the_turn_is_not_detected_again() {
    let (tracking, compliance) = (Mode::Tracking.code(), Mode::Compliance.code());
    for i in [4037, 4833, 5617, 7915, 8986] {
        let (modes, removed) = smart_modes_of(10_000, 1, i);
        let entries: Vec<f64> =
            modes.windows(2).filter(|w| w[0].1 != compliance && w[1].1 == compliance).map(|w| w[1].0).collect();
        assert!(!entries.is_empty(), "trial {i}: never detected");
        assert!(
            entries.iter().all(|&t| t < removed),
            "trial {i}: compliance entered at {entries:?} s, the obstacle gone at {removed} s"
        );
        assert_eq!(modes.last().unwrap().1, tracking, "trial {i} ends in mode {}", modes.last().unwrap().1);
    }
}
