//! The study's chosen operating point as SMART's settings: what a lab runs on its robot after the study
//! (`simulate --settings`, `rig … --settings`, or the study again), instead of editing a threshold by hand.
//!
//! The point is evaluated off line on the sweep's run of each trial; SMART switching with these settings runs the
//! same trials with the same law and observer, so until its first switch it is the sweep's run, and its detections
//! and false detections on the study's trials are the point's (`tests/chosen.rs`).

use softsmart_control::Settings;
use softsmart_control::detector::Detector;

use crate::{DetectorPoints, Study, StudyError, StudySpec, TrialRecord};

/// `settings` switching with `detector` at `threshold`, in the detector's own unit: Δ_th1
/// (`tracking_to_compliance_tau`, N·m) for the paper's rule, the hold (s) for the stall test, the detector's
/// `threshold` (N·m·s for CUSUM, N·m for `change`) otherwise. The inverse of
/// [`softsmart_control::detector::DetectorState::threshold`]. Only the detection changes: the release (Δ_th2 for the
/// paper's rule, half the threshold for `change`; `softsmart_control::detector::release_level`) follows from the
/// settings as SMART makes it.
pub fn with_detector(settings: &Settings, detector: Detector, threshold: f64) -> Settings {
    let mut s = *settings;
    s.switching.detector = detector;
    match &mut s.switching.detector {
        Detector::Threshold => s.switching.tracking_to_compliance_tau = threshold,
        Detector::Cusum { threshold: t, .. } | Detector::Change { threshold: t, .. } => *t = threshold,
        Detector::Stall { hold, .. } => *hold = threshold,
    }
    s
}

impl Study {
    /// The chosen point's detector with its operating points, as the study swept it; an error if the study holds no
    /// detector of the point's name (a `study.json` edited, or of another version).
    fn chosen_detector(&self) -> Result<&DetectorPoints, StudyError> {
        let name = &self.default.detector;
        self.detectors.iter().find(|d| &d.name == name).ok_or_else(|| StudyError::Setting {
            field: "default.detector",
            value: name.clone(),
            expected: "one of the study's detectors",
        })
    }

    /// The study's settings (`spec`'s: its `--settings`, or the default, on the model file's nominal model) with the
    /// chosen point's detector and threshold. An error if the point is not one of the study's detectors or the
    /// settings it gives are not valid.
    pub fn chosen_settings(&self, spec: &StudySpec) -> Result<Settings, StudyError> {
        let th = self.default.point.threshold_nm;
        let s = with_detector(&spec.settings, self.chosen_detector()?.detector, th);
        s.validate().map_err(|e| StudyError::Setting {
            field: "default.threshold_nm",
            value: format!("{th} ({e})"),
            expected: "a threshold the detector accepts",
        })?;
        Ok(s)
    }

    /// What a study's folder holds besides its trials and figures: `study.json`, and for a whole study (not a shard,
    /// whose chosen point is that of its trials alone) `settings.toml` ([`Self::settings_file`]) and the scenario
    /// files of the trials of `records` that SMART missed a target on ([`crate::missed::files`]).
    pub fn files(&self, spec: &StudySpec, records: &[TrialRecord]) -> Result<Vec<(String, String)>, StudyError> {
        let json = serde_json::to_string_pretty(self).map_err(|e| StudyError::Setting {
            field: "study",
            value: e.to_string(),
            expected: "a study that serialises as JSON",
        })?;
        let mut files = vec![("study.json".to_string(), json)];
        if self.shard == "1/1" {
            files.push(("settings.toml".to_string(), self.settings_file(spec)?));
            files.extend(crate::missed::files(spec, records)?);
        }
        Ok(files)
    }

    /// [`Self::chosen_settings`] as a settings file (TOML), headed by the point, the rule and its figures on the
    /// study's trials.
    pub fn settings_file(&self, spec: &StudySpec) -> Result<String, StudyError> {
        let s = self.chosen_settings(spec)?;
        let (d, p) = (&self.default, &self.default.point);
        let seconds = |v: Option<f64>| crate::two_decimals(v, 1.0, " s");
        let met = p.detected == p.contact_trials && p.false_detections == 0;
        let caveat = if met { "" } else { " (no point detected every contact without a false detection)" };
        // How far the point sits above the free-motion floor, which the count of false detections cannot show.
        let margin = match self.chosen_detector()?.free_peak_max.filter(|&f| f > 0.0) {
            None => "# Its margin: no free-motion peak of its statistic to judge it by.\n".to_string(),
            Some(f) => {
                let tail = match (p.expected_false, p.expected_false_upper95) {
                    (Some(e), Some(u)) if u > 0.0 => format!(
                        "there the tail of those peaks expects {e:.2} false detections over these trials and cannot \
                         exclude {u:.2} (softsmart_study::tail)"
                    ),
                    _ => "the tail of those peaks gives no estimate there (fewer than two distinct peaks, or the \
                          threshold far beyond them)"
                        .to_string(),
                };
                let ratio = p.threshold_nm / f;
                format!(
                    "# Its margin: {ratio:.2} times the largest free-motion peak of its statistic ({f:.4} {}); {tail}.\n",
                    p.threshold_unit
                )
            }
        };
        let header = format!(
            "# SMART's settings at the detection study's chosen point{caveat}: `{}` at {} {}.\n\
             # The rule: {}.\n\
             # On the study's {} trials (seed {}, spec sha256 {}): {}/{} contacts detected, latency p50 {} p90 {}, \
             {} false detections in {} free trials.\n\
             {margin}\
             # Everything else is the study's settings, on the model file's nominal model. Run them with \
             `softsmart simulate SCENARIO --settings settings.toml`, on the rig with `--settings settings.toml` to each \
             node, or in the study again.\n",
            d.detector,
            p.threshold_nm,
            p.threshold_unit,
            d.rule,
            self.trials,
            self.seed,
            self.spec_sha256,
            p.detected,
            p.contact_trials,
            seconds(p.latency_s.p50),
            seconds(p.latency_s.p90),
            p.false_detections,
            p.free_trials,
        );
        let body = toml::to_string(&s).map_err(|e| StudyError::Setting {
            field: "settings",
            value: e.to_string(),
            expected: "settings that serialise as TOML",
        })?;
        Ok(header + &body)
    }
}

#[cfg(test)]
mod tests {
    use softsmart_control::detector::DetectorState;

    use super::*;
    use crate::sweeps_for;

    /// Each detector's threshold goes where `DetectorState::threshold` reads it, and nothing else changes but the
    /// detector.
    #[test]
    fn the_threshold_lands_in_the_detectors_own_field() {
        let base = crate::default_settings();
        for sw in sweeps_for(crate::Plants::Trials) {
            for &th in &sw.thresholds {
                let s = with_detector(&base, sw.detector, th);
                let read = DetectorState::threshold(&s.switching.detector, s.switching.tracking_to_compliance_tau);
                assert_eq!(read, th, "{}", sw.name);
                assert_eq!(s.switching.detector.discount(), sw.detector.discount(), "{}", sw.name);
                let mut back = s;
                back.switching.detector = base.switching.detector;
                back.switching.tracking_to_compliance_tau = base.switching.tracking_to_compliance_tau;
                assert_eq!(back, base, "{}: only the detector changes", sw.name);
            }
        }
    }
}
