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
        let sector = (psi - psi0).rem_euclid(TAU / 3.0);
        // rem_euclid can return exactly 2π/3 after rounding; cos is symmetric so the value is right anyway.
        a / (sector - PI / 3.0).cos()
    }

    /// dr/dψ (m/rad) of [`Self::offset`]: a·sin s / cos² s, s = ((ψ − ψ0) mod 2π/3) − π/3. It jumps at the
    /// triangle's vertices (s = ±π/3), where r has a corner; there it is the derivative from above.
    pub fn offset_derivative(self, geometry: &Geometry, psi: f64) -> f64 {
        let (a, psi0) = self.inradius_and_phase(geometry);
        if a == 0.0 {
            return 0.0;
        }
        let s = (psi - psi0).rem_euclid(TAU / 3.0) - PI / 3.0;
        let c = s.cos();
        a * s.sin() / (c * c)
    }
}

impl Triangle {
    /// d²r/dψ² (m/rad²) of [`Self::offset`]: a·(1 + sin² s)/cos³ s, s as in [`Self::offset_derivative`].
    pub fn offset_second_derivative(self, geometry: &Geometry, psi: f64) -> f64 {
        let (a, psi0) = self.inradius_and_phase(geometry);
        if a == 0.0 {
            return 0.0;
        }
        let s = (psi - psi0).rem_euclid(TAU / 3.0) - PI / 3.0;
        let (sn, c) = s.sin_cos();
        a * (1.0 + sn * sn) / (c * c * c)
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct OffsetModel {
    /// Which triangle gives r(ψ).
    pub triangle: Triangle,
    /// Sign convention of r_s relative to sign(θ).
    pub sign: OffsetSign,
    /// sign(θ) used at θ = 0 exactly.
    pub bend_side: BendSide,
}

impl OffsetModel {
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
        self.kappa() * side * self.triangle.offset(geometry, psi)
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
