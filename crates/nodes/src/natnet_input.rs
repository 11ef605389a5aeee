//! OptiTrack motion capture in: NatNet 3.x–4.1 frames (parsed by the `natnet` crate) to (θ, ψ) from the base
//! and top rigid bodies, in the camera's y-up frame (SPEC §9: base frame = (x, −z, y)), as SPEC §1's inverse.

use softsmart_model::{Frame, Geometry, OffsetModel, bend_from_positions};

/// Where the poses come from and how to read them.
#[derive(Debug, Clone, Copy)]
pub struct NatNetPoses {
    version: natnet::Version,
    /// Streaming id of the base plate's rigid body.
    pub base_id: i32,
    /// Streaming id of the top plate's rigid body.
    pub top_id: i32,
    geometry: Geometry,
    offset: OffsetModel,
}

/// Why a NatNet datagram gave no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NatNetError {
    /// The version is not one NatNet streams.
    #[error("NatNet version {0}: expected 3.0 to 4.1")]
    Version(String),
    /// The datagram does not parse.
    #[error("NatNet datagram: {0}")]
    Parse(String),
}

impl NatNetPoses {
    /// For a server streaming `major.minor` (e.g. 4.1), with the two rigid bodies' ids.
    pub fn new(major: u8, minor: u8, base_id: i32, top_id: i32) -> Result<Self, NatNetError> {
        let version = natnet::Version::new(major, minor, 0, 0);
        natnet::Decoder::new(version).map_err(|e| NatNetError::Version(format!("{major}.{minor} ({e})")))?;
        Ok(Self { version, base_id, top_id, geometry: Geometry::default(), offset: OffsetModel::default() })
    }

    /// The poses read with this robot's geometry and offset (the controller's model; the authors' robot by
    /// default): the offset's bend side gives θ its sign and ψ its half-plane, and r_s follows from both.
    pub fn with_model(self, geometry: Geometry, offset: OffsetModel) -> Self {
        Self { geometry, offset, ..self }
    }

    /// (θ, ψ) from one datagram; `Ok(None)` for other messages or when either body is not tracked this frame.
    pub fn pose(&self, datagram: &[u8]) -> Result<Option<(f64, f64)>, NatNetError> {
        let d = natnet::Decoder::new(self.version).map_err(|e| NatNetError::Parse(e.to_string()))?;
        let msg = d.parse(datagram).map_err(|e| NatNetError::Parse(e.to_string()))?;
        let natnet::Message::FrameOfData(frame) = msg.message() else {
            return Ok(None);
        };
        let find = |id: i32| {
            frame.rigid_bodies.iter().find(|b| b.id == id && b.tracking_valid()).map(|b| b.position.map(f64::from))
        };
        let (Some(base), Some(top)) = (find(self.base_id), find(self.top_id)) else {
            return Ok(None);
        };
        Ok(bend_from_positions(&self.geometry, &self.offset, base, top, Frame::CameraYUp)
            .ok()
            .map(|s| (s.theta, s.psi)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use natnet::{PlannedBody, SyntheticServer, Version};

    #[test]
    fn a_synthetic_frame_gives_the_logged_bend() {
        // The first row of an authors' log (camera frame): base and top positions; x1 logged −0.1249 rad.
        let server = SyntheticServer::new(Version::V4_1, 1_000_000);
        let q = [0.0, 0.0, 0.0, 1.0];
        let base = PlannedBody::tracked(1, [0.119968, 0.002363, -0.079658], q);
        let top = PlannedBody::tracked(2, [0.126967, 0.180106, -0.07102], q);
        let wire = server.datagram(7, 0.5, &[base, top]).unwrap();
        let n = NatNetPoses::new(4, 1, 1, 2).unwrap();
        let (theta, psi) = n.pose(&wire).unwrap().expect("both bodies tracked");
        assert!((theta + 0.1249).abs() < 0.01 && psi > 4.5 && psi < 6.0, "{theta} {psi}");
        // A body lost this frame gives no pose; garbage is an error, not a panic.
        let lost = server.datagram(8, 0.51, &[base, PlannedBody::dropout(2)]).unwrap();
        assert_eq!(n.pose(&lost).unwrap(), None);
        assert!(!matches!(n.pose(b"not natnet"), Ok(Some(_))), "garbage never gives a pose");
        assert!(NatNetPoses::new(9, 9, 1, 2).is_err());
    }

    /// A robot that bends to positive θ (`offset.bend_side = "positive"`): its poses read with its own model give
    /// its θ and ψ back to 1e-5 rad; read with the authors' model (θ ≤ 0), θ comes back negated and ψ turned by π.
    #[test]
    fn poses_are_read_with_the_robots_own_model() {
        use softsmart_model::{BendSide, Geometry, OffsetModel};
        let server = SyntheticServer::new(Version::V4_1, 1_000_000);
        let g = Geometry { length: 0.25, ..Geometry::default() };
        let o = OffsetModel { bend_side: BendSide::Positive, ..OffsetModel::default() };
        let own = NatNetPoses::new(4, 1, 1, 2).unwrap().with_model(g, o);
        let authors = NatNetPoses::new(4, 1, 1, 2).unwrap();
        let rot = [0.0, 0.0, 0.0, 1.0];
        let base = [0.1f64, 0.02, -0.08];
        let (theta, psi) = (0.4f64, 2.1f64);
        let top = softsmart_model::top_position(g.length, psi, theta, o.signed_offset(&g, psi, theta));
        let cam = [base[0] + top[0], base[1] + top[2], base[2] - top[1]];
        let bodies =
            [PlannedBody::tracked(1, base.map(|v| v as f32), rot), PlannedBody::tracked(2, cam.map(|v| v as f32), rot)];
        let wire = server.datagram(1, 0.1, &bodies).unwrap();
        let (t, p) = own.pose(&wire).unwrap().unwrap();
        assert!((t - theta).abs() < 1e-5 && (p - psi).abs() < 1e-5, "{t} {p}");
        let (t, p) = authors.pose(&wire).unwrap().unwrap();
        assert!((t + theta).abs() < 1e-5 && (p - (psi + std::f64::consts::PI)).abs() < 1e-5, "{t} {p}");
    }

    /// The 2-DOF segment's pose from NatNet: the top plate of the segment at q, in the camera's Y-up frame, gives
    /// (θ, ψ), which the 2-DOF task reads as q = −θ·d(ψ) (`softsmart_control::segment::pose_to_q`): q again, to
    /// 1e-5 rad (NatNet carries positions as f32, 1e-8 m at 0.2 m), in every direction.
    #[test]
    fn natnet_gives_the_segment_its_two_angles() {
        let server = SyntheticServer::new(Version::V4_1, 1_000_000);
        let n = NatNetPoses::new(4, 1, 1, 2).unwrap();
        let (g, o) = (softsmart_model::Geometry::default(), softsmart_model::OffsetModel::default());
        let rot = [0.0, 0.0, 0.0, 1.0];
        let base = [0.1f64, 0.02, -0.08];
        for k in 0..12 {
            let psi = (30.0 * k as f64 + 7.0).to_radians();
            let q = [0.3 * psi.cos(), 0.3 * psi.sin()];
            let top = softsmart_model::SegmentKinematics::new(&g, &o, q).top;
            // Base frame (x, y, z up) to the camera's (x, y up, z): the inverse of `Frame::CameraYUp.to_base`.
            let cam = [base[0] + top[0], base[1] + top[2], base[2] - top[1]];
            let bodies = [
                PlannedBody::tracked(1, base.map(|v| v as f32), rot),
                PlannedBody::tracked(2, cam.map(|v| v as f32), rot),
            ];
            let wire = server.datagram(k, 0.1 * k as f64, &bodies).unwrap();
            let (theta, psi_m) = n.pose(&wire).unwrap().expect("both bodies tracked");
            let got = softsmart_control::segment::pose_to_q(theta, psi_m);
            assert!((got[0] - q[0]).abs() < 1e-5 && (got[1] - q[1]).abs() < 1e-5, "{got:?} vs {q:?}");
        }
    }
}
