//! SMART lets go of a contact once it is gone, and not before: on the default study's trials (seed 7) whose
//! plants are far from the nominal model, with small contacts — the two that stayed in compliance to the end
//! before the kinematic release (`DetectorState::released`) — and on one with a soft obstacle that the level
//! and halving tests hold through its whole contact.

use softsmart_control::Mode;
use softsmart_sim::scenario::Drive;
use softsmart_sim::{RunOptions, run_trial};
use softsmart_study::StudySpec;

/// SMART on trial `i` of the default study with seed 7: per tick (t, mode code), and when the obstacle goes (s).
fn smart_modes(i: u32) -> (Vec<(f64, u8)>, f64) {
    let spec = StudySpec::new(1000, 7, None, None);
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
