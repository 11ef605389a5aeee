//! The offset r(ψ) of the inextensible layer and its signed form r_s (SPEC §1, eq. 1).

use core::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use crate::Geometry;

/// Which triangle describes the inextensible layer (SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Triangle {
    /// The authors' code: circumradius √3/6·l_tri + w, vertices at 90°, 210°, 330°. Preferred by the
    /// chord fit of the shared logs (rms 2.1 mm against 3.8 mm), hence the default.
    #[default]
    Authors,
    /// The paper's eq. 1: inradius l_tri/(2√3), ψ0 = −π.
    Paper,
    /// No offset: the conventional piecewise-constant-curvature (PCC) model, r = 0.
    Pcc,
}

impl core::str::FromStr for Triangle {
    type Err = String;
    /// `authors`, `paper` or `pcc`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "authors" => Ok(Self::Authors),
            "paper" => Ok(Self::Paper),
            "pcc" => Ok(Self::Pcc),
            other => Err(format!("{other:?}: expected authors, paper or pcc")),
        }
    }
}

impl Triangle {
    /// Inradius a (m) and phase ψ0 (rad) of r(ψ) = a / cos(((ψ − ψ0) mod 2π/3) − π/3).
    pub fn inradius_and_phase(self, geometry: &Geometry) -> (f64, f64) {
        let sqrt3 = 3f64.sqrt();
        match self {
            // Edge normals at 30°, 150°, 270° (midway between the vertices): ψ0 + π/3 = π/6.
            Triangle::Authors => ((sqrt3 / 6.0 * geometry.l_tri + geometry.width) / 2.0, -PI / 6.0),
            Triangle::Paper => (geometry.l_tri / (2.0 * sqrt3), -PI),
            Triangle::Pcc => (0.0, 0.0),
        }
    }

    /// Unsigned offset r(ψ) ≥ 0 (m): distance from the plate centre to the triangle along ψ (eq. 1).
    /// Between a/1 (at an edge normal) and 2a (at a vertex); finite for every finite ψ.
    pub fn offset(self, geometry: &Geometry, psi: f64) -> f64 {
        let (a, psi0) = self.inradius_and_phase(geometry);
        if a == 0.0 {
            return 0.0;
        }
        let sector = sector_of(psi - psi0);
        // rem_euclid can return exactly 2π/3 after rounding; cos is symmetric so the value is right anyway.
        a / (sector - PI / 3.0).cos()
    }
}

/// `x.rem_euclid(y)` for y = 2π/3 (as a double), bit for bit, without `fmod`'s division loop where −y < x < 3y.
/// There `fmod`'s exact result is x, x − y (y ≤ x < 2y) or x − 2y (2y ≤ x, with x − 2y < y tested on the exact
/// difference rather than against a rounded 3y), and these subtractions are exact (Sterbenz: b/2 ≤ a ≤ 2b); for
/// −y < x < 0 `rem_euclid` adds y to `fmod`'s x, the same rounded sum. Elsewhere, and for NaN or ±∞, it is
/// `rem_euclid`. `fmod` was 1.5 % of a simulated trial's instructions: the controller finds the offset at every
/// tick, ψ − ψ0 lying near 5.8 rad there.
#[inline]
pub(crate) fn sector_of(x: f64) -> f64 {
    const Y: f64 = TAU / 3.0;
    if (0.0..Y).contains(&x) {
        x
    } else if (Y..2.0 * Y).contains(&x) {
        x - Y
    } else if (2.0 * Y..=4.0 * Y).contains(&x) && x - 2.0 * Y < Y {
        x - 2.0 * Y
    } else if x > -Y && x < 0.0 {
        x + Y
    } else {
        x.rem_euclid(Y)
    }
}

/// Sign of the offset relative to the bending direction (SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OffsetSign {
    /// r_s = sign(θ)·r(ψ): the layer on the inner side of the bend. Confirmed by the chord fit
    /// (κ = +0.98) and by the grey-box fit of the sum-of-sines trials. The default.
    #[default]
    Signed,
    /// r_s = −sign(θ)·r(ψ): the sign the authors' controller used (its r0 ≈ +0.02 m on θ < 0 logs).
    /// A replay quirk, never a default.
    Opposite,
}

/// Which side the actuator bends to: sign(θ) at θ = 0 exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BendSide {
    /// θ ≤ 0, as on the authors' rig (inflating chamber 1 bends to negative θ). The default.
    #[default]
    Negative,
    /// θ ≥ 0.
    Positive,
}

/// How the signed offset r_s is obtained from ψ and θ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OffsetModel {
    /// Half-width δ (rad) over which each vertex of r(ψ) is rounded: within δ of a vertex, r is the parabola in ψ
    /// that meets the triangle's r and r′ at ±δ (C¹). 0, the default, keeps the paper's sharp vertices. The
    /// segment bending in any direction needs it: at a sharp vertex r′ jumps, so gravity's tangential force and M
    /// jump there, a detent no controller can compensate within the capture's noise (`segment_plant` tests).
    pub vertex_rounding: f64,
    /// Bend θ_r (rad) over which the segment's offset fades in from the straight pose: the segment bending in any
    /// direction ([`crate::segment`]) takes r_s(ψ)·φ(θ), φ = 1 − e^(−θ²/θ_r²), for r_s(ψ). 0 keeps the cone of
    /// the paper's offset: the height L + r_s(ψ)·θ + O(θ²) has a kink through the straight pose, and the Coriolis
    /// terms grow as 1/θ there ([`crate::segment_dynamics`]): a motion through it is a blow no controller can
    /// answer and no integrator resolves. With θ_r > 0 the offset's height term is O(θ³) and the terms stay
    /// bounded. The default, [`Self::STRAIGHT_ROUNDING`], 1°. The planar arm ignores it.
    pub straight_rounding: f64,
    /// Which triangle gives r(ψ).
    pub triangle: Triangle,
    /// Sign convention of r_s relative to sign(θ).
    pub sign: OffsetSign,
    /// sign(θ) used at θ = 0 exactly.
    pub bend_side: BendSide,
}

impl Default for OffsetModel {
    fn default() -> Self {
        Self {
            vertex_rounding: 0.0,
            straight_rounding: Self::STRAIGHT_ROUNDING,
            triangle: Triangle::default(),
            sign: OffsetSign::default(),
            bend_side: BendSide::default(),
        }
    }
}

impl OffsetModel {
    /// The default [`Self::straight_rounding`] (rad): 1°. The rounding is a choice of the model where the paper's
    /// offset is a cone; it should leave every bend a segment is held at as the cone has it. The smallest the
    /// 2-DOF scenarios hold is the reaches' start, 3°, where φ = 1 − e^(−9) = 1 − 1.2·10⁻⁴ at 1°; 1.14° is the
    /// largest θ_r that keeps φ(3°) within 10⁻³ of 1.
    pub const STRAIGHT_ROUNDING: f64 = 0.017_453_292_519_943_295;

    /// Signed offset r_s (m) for the state (ψ, θ).
    ///
    /// At θ = 0 the sign is that of [`BendSide`]: for a one-sided actuator such as the authors'
    /// (θ ≤ 0 throughout), r_s = −r(ψ) on the whole working range and the model is analytic through
    /// θ = 0. Across θ = 0 into the other side, r_s jumps from −r to +r (the neutral layer moves to
    /// the other edge): M and l are continuous there, h and M′ are not.
    pub fn signed_offset(&self, geometry: &Geometry, psi: f64, theta: f64) -> f64 {
        let side = if theta > 0.0 {
            1.0
        } else if theta < 0.0 {
            -1.0
        } else {
            match self.bend_side {
                BendSide::Negative => -1.0,
                BendSide::Positive => 1.0,
            }
        };
        self.kappa() * side * self.offset(geometry, psi)
    }

    /// r(ψ) (m) with the vertices rounded ([`Self::vertex_rounding`]); exactly [`Triangle::offset`] when δ = 0.
    #[inline]
    pub fn offset(&self, geometry: &Geometry, psi: f64) -> f64 {
        if self.vertex_rounding == 0.0 { self.triangle.offset(geometry, psi) } else { self.radial(geometry, psi)[0] }
    }

    /// r(ψ), r′(ψ), r″(ψ) (m, m/rad, m/rad²) with the vertices rounded. Outside the rounding r = a/cos s,
    /// r′ = a·sin s/cos² s, r″ = a·(1 + sin² s)/cos³ s (s = ((ψ − ψ0) mod 2π/3) − π/3, vertices at s = ±π/3); within δ of a
    /// vertex, at v = ψ − ψ_vertex, r = c − g·v²/(2δ), c = r(δ) + g·δ/2, g = |r′(δ)|.
    pub fn radial(&self, geometry: &Geometry, psi: f64) -> [f64; 3] {
        let (a, psi0) = self.triangle.inradius_and_phase(geometry);
        if a == 0.0 {
            return [0.0; 3];
        }
        let s = sector_of(psi - psi0) - PI / 3.0;
        let delta = self.vertex_rounding;
        let edge = |s: f64| {
            let (sn, c) = s.sin_cos();
            [a / c, a * sn / (c * c), a * (1.0 + sn * sn) / (c * c * c)]
        };
        if delta > 0.0 && PI / 3.0 - s.abs() < delta {
            let [rb, g, _] = edge(PI / 3.0 - delta);
            let v = if s > 0.0 { s - PI / 3.0 } else { s + PI / 3.0 };
            [rb + 0.5 * g * delta - 0.5 * g * v * v / delta, -g * v / delta, -g / delta]
        } else {
            edge(s)
        }
    }

    /// Which smooth piece of r(ψ) ψ lies on, 0 to 5: a vertex's rounding or the edge between two roundings. With
    /// rounded vertices r″ jumps where the piece changes (the rounding is C¹); without, r′ jumps at each vertex,
    /// which is where the piece changes then.
    pub fn piece(&self, psi: f64) -> u8 {
        let psi0 = match self.triangle {
            Triangle::Authors => -PI / 6.0,
            Triangle::Paper => -PI,
            Triangle::Pcc => return 0,
        };
        // Vertices at ψ0 + 2πk/3; w is ψ's angle from the nearest.
        let u = psi - psi0 + PI / 3.0;
        let k = (u / (TAU / 3.0)).floor();
        let w = u - k * (TAU / 3.0) - PI / 3.0;
        let vertex = 2 * (k.rem_euclid(3.0) as u8);
        if w.abs() < self.vertex_rounding {
            vertex
        } else if w > 0.0 {
            vertex + 1
        } else {
            (vertex + 5) % 6
        }
    }

    /// Largest [`Self::straight_rounding`] accepted (rad): beyond it the fade reaches into the bends the segment
    /// works at (φ(0.3 rad) = 0.30 at θ_r = 0.5 rad).
    pub const MAX_STRAIGHT_ROUNDING: f64 = 0.5;

    /// Checks the roundings: δ ∈ [0, π/3) rad, θ_r ∈ [0, [`Self::MAX_STRAIGHT_ROUNDING`]] rad.
    pub fn validate(&self) -> Result<(), crate::ModelError> {
        let d = self.vertex_rounding;
        if !(d.is_finite() && (0.0..PI / 3.0).contains(&d)) {
            return Err(crate::ModelError::InvalidParameter {
                field: "offset.vertex_rounding",
                value: d,
                expected: "a half-width in [0, pi/3) rad",
            });
        }
        let t = self.straight_rounding;
        if !(t.is_finite() && (0.0..=Self::MAX_STRAIGHT_ROUNDING).contains(&t)) {
            return Err(crate::ModelError::InvalidParameter {
                field: "offset.straight_rounding",
                value: t,
                expected: "a bend in [0, 0.5] rad",
            });
        }
        Ok(())
    }

    /// κ of r_s = κ·sign(θ)·r(ψ): 1 for [`OffsetSign::Signed`], −1 for [`OffsetSign::Opposite`].
    #[inline]
    pub fn kappa(&self) -> f64 {
        match self.sign {
            OffsetSign::Signed => 1.0,
            OffsetSign::Opposite => -1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// The sector of any angle is `rem_euclid`'s, to the bit; near the branch edges too.
        #[test]
        fn the_sector_is_rem_euclids_to_the_bit(x in -30.0f64..30.0, k in 0usize..5, steps in 0u32..4, up: bool) {
            let y = TAU / 3.0;
            let edge = [0.0, y, 2.0 * y, 3.0 * y, -y][k];
            let near = (0..steps).fold(edge, |v, _| if up { v.next_up() } else { v.next_down() });
            for v in [x, near, -near] {
                proptest::prop_assert_eq!(sector_of(v).to_bits(), v.rem_euclid(y).to_bits(), "{}", v);
            }
        }
    }

    #[test]
    fn the_sector_of_special_values_is_rem_euclids() {
        let y = TAU / 3.0;
        for v in [0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 4.0 * y, 1e300, -1e-300, f64::MIN_POSITIVE] {
            assert_eq!(sector_of(v).to_bits(), v.rem_euclid(y).to_bits(), "{v}");
        }
    }

    /// Rounded vertices: r and r′ continuous at the rounding's edges (C¹, to 1e-12 m), r′ and r″ the derivatives of
    /// r and r′ (central differences, step 1e-6 rad, tolerance 1e-7), the peak at the vertex lowered, and δ = 0
    /// exactly the sharp triangle.
    #[test]
    fn rounded_vertices_are_smooth_and_sharp_ones_unchanged() {
        let g = Geometry::default();
        let sharp = OffsetModel::default();
        let round = OffsetModel { vertex_rounding: 0.17, ..sharp };
        for k in 0..720 {
            let psi = 0.5f64.to_radians() * k as f64 + 1e-3;
            assert_eq!(sharp.offset(&g, psi), Triangle::Authors.offset(&g, psi));
            let [r, r1, r2] = round.radial(&g, psi);
            assert_eq!(round.offset(&g, psi), r);
            let h = 1e-6;
            let (m, p) = (round.radial(&g, psi - h), round.radial(&g, psi + h));
            assert!(((p[0] - m[0]) / (2.0 * h) - r1).abs() < 1e-7, "ψ {psi}: r′");
            let near_edge = [90f64, 210.0, 330.0].iter().any(|v| {
                let d = (psi.to_degrees() - v).rem_euclid(360.0);
                (d.min(360.0 - d) - 0.17f64.to_degrees()).abs() < 1e-3
            });
            if !near_edge {
                assert!(((p[1] - m[1]) / (2.0 * h) - r2).abs() < 1e-5, "ψ {psi}: r″");
            }
            assert!(r <= Triangle::Authors.offset(&g, psi) + 1e-15);
        }
        for v in [90f64, 210.0, 330.0] {
            for side in [-1.0, 1.0] {
                let edge = (v + side * 0.17f64.to_degrees()).to_radians();
                let (a, b) = (round.radial(&g, edge - 1e-12), round.radial(&g, edge + 1e-12));
                assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12, "at {v}° {side}: {a:?} {b:?}");
            }
            let at = round.radial(&g, v.to_radians());
            assert!(at[1].abs() < 1e-12 && at[0] < Triangle::Authors.offset(&g, v.to_radians()));
        }
        assert!(OffsetModel { vertex_rounding: 1.2, ..sharp }.validate().is_err());
        for bad in [-0.01, 0.51, f64::NAN] {
            let e = OffsetModel { straight_rounding: bad, ..sharp }.validate().unwrap_err().to_string();
            assert!(e.contains("offset.straight_rounding") && e.contains("[0, 0.5] rad"), "{e}");
        }
        for good in [0.0, OffsetModel::STRAIGHT_ROUNDING, 0.5] {
            OffsetModel { straight_rounding: good, ..sharp }.validate().unwrap();
        }
    }

    /// The pieces change exactly at the roundings' edges (and, sharp, at the vertices), nowhere else, and r″ (or,
    /// sharp, r′) jumps there, for both triangles.
    #[test]
    fn pieces_change_where_the_curvature_jumps() {
        let g = Geometry::default();
        for tri in [Triangle::Authors, Triangle::Paper] {
            let vertices: [f64; 3] = match tri {
                Triangle::Authors => [90.0, 210.0, 330.0],
                _ => [60.0, 180.0, 300.0],
            };
            for delta in [0.0, 0.17] {
                let o = OffsetModel { vertex_rounding: delta, triangle: tri, ..OffsetModel::default() };
                let edges: Vec<f64> =
                    vertices.iter().flat_map(|v| [v - delta.to_degrees(), v + delta.to_degrees()]).collect();
                let mut changes = 0;
                for k in 0..36_000 {
                    let (a, b) = ((k as f64 * 0.01).to_radians(), ((k + 1) as f64 * 0.01).to_radians());
                    if o.piece(a) != o.piece(b) {
                        changes += 1;
                        let at = (k as f64 + 0.5) * 0.01;
                        let near = edges.iter().any(|e| ((at - e).rem_euclid(360.0) + 0.006).rem_euclid(360.0) < 0.012);
                        assert!(near, "{tri:?} δ {delta}: a piece changes at {at}°");
                        // r″ (rounded) or r′ (sharp) jumps there: 0.008° to either side (the edge is within
                        // 0.006° of `at`) they differ by more than a hundred times their smooth change over as far
                        // on one side.
                        let i = if delta > 0.0 { 2 } else { 1 };
                        let r = |deg: f64| o.radial(&g, deg.to_radians())[i];
                        let (before, after) = (r(at - 0.008), r(at + 0.008));
                        let smooth = (r(at - 0.008) - r(at - 0.024)).abs();
                        assert!(
                            (after - before).abs() > 100.0 * smooth,
                            "{tri:?} δ {delta} at {at}°: {before} → {after}"
                        );
                    }
                }
                assert_eq!(changes, if delta > 0.0 { 6 } else { 3 }, "{tri:?} δ {delta}");
            }
        }
        assert_eq!(OffsetModel { triangle: Triangle::Pcc, ..OffsetModel::default() }.piece(1.0), 0);
    }

    #[test]
    fn spec_values_at_304_degrees() {
        // SPEC §1: at ψ ≈ 304° the authors' triangle gives r = 0.021 m and eq. 1 gives 0.036 m.
        let g = Geometry::default();
        let psi = 304f64.to_radians();
        assert!((Triangle::Authors.offset(&g, psi) - 0.021).abs() < 5e-4);
        assert!((Triangle::Paper.offset(&g, psi) - 0.036).abs() < 5e-4);
        assert_eq!(Triangle::Pcc.offset(&g, psi), 0.0);
    }

    #[test]
    fn offset_is_periodic_and_bounded_by_inradius_and_circumradius() {
        let g = Geometry::default();
        for tri in [Triangle::Authors, Triangle::Paper] {
            let (a, _) = tri.inradius_and_phase(&g);
            for i in 0..720 {
                let psi = i as f64 * TAU / 720.0;
                let r = tri.offset(&g, psi);
                assert!(r >= a * (1.0 - 1e-15) && r <= 2.0 * a * (1.0 + 1e-12), "{tri:?} {psi}");
                assert!((r - tri.offset(&g, psi + TAU / 3.0)).abs() < 1e-15);
                assert!((r - tri.offset(&g, psi - TAU)).abs() < 1e-15);
            }
        }
        // Vertices of the authors' triangle at 90°, 210°, 330° reach the circumradius 2a.
        let (a, _) = Triangle::Authors.inradius_and_phase(&g);
        assert!((Triangle::Authors.offset(&g, 90f64.to_radians()) - 2.0 * a).abs() < 1e-12);
    }

    #[test]
    fn sign_conventions() {
        let g = Geometry::default();
        let m = OffsetModel::default();
        let r = Triangle::Authors.offset(&g, 1.0);
        assert_eq!(m.signed_offset(&g, 1.0, -0.3), -r);
        assert_eq!(m.signed_offset(&g, 1.0, 0.3), r);
        assert_eq!(m.signed_offset(&g, 1.0, 0.0), -r, "θ = 0 takes the rig's bending side");
        let opp = OffsetModel { sign: OffsetSign::Opposite, ..m };
        assert_eq!(opp.signed_offset(&g, 1.0, -0.3), r);
        let pos = OffsetModel { bend_side: BendSide::Positive, ..m };
        assert_eq!(pos.signed_offset(&g, 1.0, 0.0), r);
    }
}
