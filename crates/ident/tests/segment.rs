//! Identification of the 2-DOF segment from excitation of all three chambers (issue 13, item 7), on trials the
//! simulator's 2-DOF plant makes with the capture's and monitors' noise on: the fit recovers the plant's k, d and
//! α, which differ from the start by 20–45 %, to 3 %, and a model fitted on one trial predicts another.

use softsmart_ident::segment_fit::{SegmentTrial, fit_segment, simulate_segment};
use softsmart_model::Model;
use softsmart_sim::capture::CaptureParams;
use softsmart_sim::segment_plant::SegmentPlant;

fn plant(k: f64, d: f64, alpha: f64) -> SegmentPlant {
    let mut model = Model::default();
    model.offset.vertex_rounding = 10f64.to_radians();
    (model.identified.k, model.identified.d, model.identified.alpha) = (k, d, alpha);
    // A constant damping, so that the model class holds the truth.
    SegmentPlant { model, fast_damping: d, ..SegmentPlant::default() }
}

#[test]
fn the_fit_recovers_the_segment_and_predicts_a_new_trial() {
    let truth = plant(0.62, 0.55, 1.55);
    let capture = CaptureParams::default();
    let trials: Vec<SegmentTrial> =
        (0..2).map(|s| SegmentTrial::from(("excitation", truth.excitation(8.0, 0.2, &capture, 11 + s)))).collect();
    // The start: the paper's nominal parameters, on the same geometry.
    let start = Model { identified: Model::default().identified, ..truth.model };
    let fit = fit_segment(&trials[..1], &start);
    for (got, want, name) in [(fit.k, 0.62, "k"), (fit.d, 0.55, "d"), (fit.alpha, 1.55, "alpha")] {
        assert!((got / want - 1.0).abs() < 0.03, "{name}: {got} against {want} ({fit:?})");
    }
    assert!(fit.fit_percent[0].iter().all(|&f| f > 90.0), "{fit:?}");
    // The fitted model on the trial it did not see.
    let mut m = start;
    (m.identified.k, m.identified.d, m.identified.alpha) = (fit.k, fit.d, fit.alpha);
    let sim = simulate_segment(&trials[1], &m);
    let rms = (sim.iter().zip(&trials[1].q).map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sum::<f64>()
        / sim.len() as f64)
        .sqrt();
    assert!(rms < 2e-3, "prediction RMS {rms} rad");
    // The excitation moves the segment in both directions.
    let span = |c: usize| {
        let v: Vec<f64> = trials[1].q.iter().map(|q| q[c]).collect();
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    assert!(span(0) > 0.1 && span(1) > 0.1, "θx span {} rad, θy span {} rad", span(0), span(1));
}
