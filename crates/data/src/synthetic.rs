//! Small logs in the authors' formats (SPEC §9), made from a known motion: for tests that must run without the
//! authors' data, and for trying the readers, metrics and identification on a log whose truth is known.
//!
//! Poses are written in the camera frame (y up) from the forward kinematics of the given θ and ψ, pressures in
//! psi, with every number in full precision, so the reader recovers θ and ψ to rounding.

use softsmart_model::{Geometry, OffsetModel, top_position};

use crate::{ClosedLoopColumns, MPA_PER_PSI};

/// One row to write (SI units: MPa, rad, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticRow {
    /// Time since the start (s).
    pub t: f64,
    /// Commanded pressures (MPa).
    pub p_cmd: [f64; 3],
    /// Measured pressures (MPa).
    pub p_meas: [f64; 3],
    /// Bending angle (rad).
    pub theta: f64,
    /// Bending-plane angle (rad).
    pub psi: f64,
    /// The controller's columns, for a closed-loop log (`p1_unclamped` in MPa).
    pub closed: Option<ClosedLoopColumns>,
}

/// The base plate's position in the camera frame (m).
pub const BASE_CAMERA: [f64; 3] = [0.1378, 0.0196, -0.0981];

/// The text of a log: 32 columns when the rows carry controller columns, 21 otherwise, `|`-separated with a
/// trailing `|`, as the authors' logger writes.
pub fn authors_log_text(rows: &[SyntheticRow], geometry: &Geometry, offset: &OffsetModel) -> String {
    let mut s = String::new();
    for r in rows {
        let top = top_position(geometry.length, r.psi, r.theta, offset.signed_offset(geometry, r.psi, r.theta));
        // Base frame (x, −z, y) of the camera's (x, y, z): camera = (x_b, z_b, −y_b), offset by the base.
        let cam = [BASE_CAMERA[0] + top[0], BASE_CAMERA[1] + top[2], BASE_CAMERA[2] - top[1]];
        let psi = |p: f64| p / MPA_PER_PSI;
        let mut v: Vec<f64> = vec![r.t];
        v.extend(r.p_cmd.map(psi));
        v.extend(r.p_meas.map(psi));
        v.extend(BASE_CAMERA);
        v.extend([1.0, 0.0, 0.0, 0.0]);
        v.extend(cam);
        v.extend([1.0, 0.0, 0.0, 0.0]);
        if let Some(c) = r.closed {
            v.extend([c.theta_d, c.theta, psi(c.p1_unclamped)]);
            v.extend(c.u);
            v.extend([c.tau_hat_outer, c.theta_a, f64::from(c.mode), c.tau_hat]);
        }
        for x in v {
            s.push_str(&format!("{x:e}|"));
        }
        s.push('\n');
    }
    s
}

/// A contact and its release as a closed-loop log at 100 Hz (t from 0.02 s): θ_d ramps from 0 to −0.5 rad
/// over 10 s; the arm is held at −0.2 rad from 4 to 8 s with p1 = 0.2 MPa (0.1 MPa otherwise), compliance
/// entered at 4.5 s and left at 8 s; it springs 0.1 rad past θ_d for 0.1 s at 8 s, then follows. Its release
/// overshoot is 0.1 rad and it holds one detection and no false one.
pub fn contact_and_release() -> Vec<SyntheticRow> {
    (0..1200)
        .map(|k| {
            let t = k as f64 * 0.01;
            let theta_d = -0.05 * t.min(10.0);
            let (theta, p1) = if (4.0..8.0).contains(&t) {
                (-0.2, 0.2)
            } else if (8.0..8.1).contains(&t) {
                (theta_d - 0.1, 0.1)
            } else {
                (theta_d, 0.1)
            };
            let mode = u8::from((4.5..8.0).contains(&t));
            SyntheticRow {
                t: t + 0.02,
                p_cmd: [p1, 0.0069, 0.0069],
                p_meas: [p1, 0.0069, 0.0069],
                theta,
                psi: 5.3,
                closed: Some(ClosedLoopColumns {
                    theta_d,
                    theta,
                    p1_unclamped: p1,
                    u: [0.0; 4],
                    tau_hat_outer: 0.0,
                    theta_a: theta_d,
                    mode,
                    tau_hat: if mode == 1 { 0.12 } else { 0.0 },
                }),
            }
        })
        .collect()
}
