//! The paper's published numbers (Qiao, Nguyen & Zhang, Front. Robot. AI 2022), in one place: every command,
//! default and report that quotes the paper takes them from here.

use crate::{BoundKind, Identified};

/// The identified model of Section 2 (k, d, α and the authors' Δ; SPEC §2).
pub const IDENTIFIED: Identified = Identified {
    k: 0.4897,
    d: 0.8616,
    alpha: 1.2634,
    k_bound: 0.4345,
    d_bound: 0.6600,
    alpha_bound: 1.0183,
    bound_kind: BoundKind::AuthorsMeanMinusCi,
    trial_spread: None,
};

/// One row of the paper's stiff-obstacle table: NCAP (normalised contact pressure) and MPO (release
/// overshoot, rad), mean of three trials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableRow {
    /// Normalised chamber pressure during contact.
    pub ncap: f64,
    /// Maximum overshoot after the release (rad).
    pub mpo_rad: f64,
}

/// The SMC row of the paper's table.
pub const TABLE_SMC: TableRow = TableRow { ncap: 0.9293, mpo_rad: 0.1511 };
/// The SMART row of the paper's table.
pub const TABLE_SMART: TableRow = TableRow { ncap: 0.7538, mpo_rad: 0.0427 };

/// The paper's detection threshold Δ_th1 (Section 3.3, N·m).
pub const DETECTION_THRESHOLD_NM: f64 = 0.5;
