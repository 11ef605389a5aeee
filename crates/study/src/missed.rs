//! The trials of a study that missed one of SMART's targets, as scenario files that `softsmart simulate` runs: a
//! false detection (SMART switching without contact: in a free trial, or in a contact trial before its contact), a
//! contact SMART never detected, a contact trial not back in tracking at its end. Each file is the trial as the
//! study ran SMART switching on it (the drawn plant, regulator, capture noise and seed, obstacle and reference, the
//! study's settings and model), so its trace, figure and metrics are one command away:
//! `softsmart simulate DIR/trial-6115-false-detection.toml --out t`.

use crate::{StudyError, StudySpec, TrialRecord};

/// At most this many files of each kind are written, the first in index order: a study far from its targets
/// would otherwise write thousands.
pub const MOST: usize = 10;

/// Which target a trial missed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missed {
    /// SMART switched without contact.
    FalseDetection,
    /// A contact SMART never switched on.
    Undetected,
    /// A contact trial that did not end in tracking.
    NotBackInTracking,
}

impl Missed {
    /// Every kind, in the order the files are listed.
    pub const ALL: [Missed; 3] = [Missed::FalseDetection, Missed::Undetected, Missed::NotBackInTracking];

    /// Its name in a file's name and the report.
    pub fn tag(self) -> &'static str {
        match self {
            Missed::FalseDetection => "false-detection",
            Missed::Undetected => "undetected",
            Missed::NotBackInTracking => "not-back-in-tracking",
        }
    }

    /// Whether trial `r` missed it: what the study's SMART summary counts (`SmartSummary`) and the files name.
    pub fn of(self, r: &TrialRecord) -> bool {
        match self {
            Missed::FalseDetection => r.smart.fired.is_some_and(|t| r.free || t < 0.0),
            Missed::Undetected => !r.free && r.smart.latency().is_none(),
            Missed::NotBackInTracking => !r.free && !r.smart.back_in_tracking,
        }
    }
}

/// The trials of `records` that missed `kind`, in index order.
pub fn trials(records: &[TrialRecord], kind: Missed) -> Vec<u32> {
    let mut v: Vec<u32> = records.iter().filter(|r| kind.of(r)).map(|r| r.index).collect();
    v.sort_unstable();
    v
}

/// Trial `i` of `spec` as a scenario file (TOML) that `softsmart simulate` runs as the study ran SMART switching on
/// it (its trial 0 has the trial's seed), headed by where it came from.
pub fn scenario_file(spec: &StudySpec, i: u32, kind: Missed) -> Result<String, StudyError> {
    let mut ls = spec.scenario(i);
    ls.scenario.controller = softsmart_sim::Drive::Smart;
    let body = toml::to_string(&ls.scenario).map_err(|e| StudyError::Setting {
        field: "scenario",
        value: e.to_string(),
        expected: "a scenario that serialises as TOML",
    })?;
    Ok(format!(
        "# Trial {i} of the detection study of seed {} ({} trials), which SMART missed: {}. It is the trial as the study\n\
         # ran SMART switching on it; `softsmart simulate THIS_FILE --out DIR` writes its trace, figure and metrics.\n\n{body}",
        spec.seed,
        spec.trials,
        kind.tag().replace('-', " "),
    ))
}

/// The scenario files of the first [`MOST`] trials of each kind `records` missed: (file name, text).
pub fn files(spec: &StudySpec, records: &[TrialRecord]) -> Result<Vec<(String, String)>, StudyError> {
    let mut out = Vec::new();
    for kind in Missed::ALL {
        for i in trials(records, kind).into_iter().take(MOST) {
            out.push((format!("trial-{i}-{}.toml", kind.tag()), scenario_file(spec, i, kind)?));
        }
    }
    Ok(out)
}
