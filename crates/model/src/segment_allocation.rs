//! Allocation for the segment bending in any direction (issue 13, item 2): the three chamber pressures that
//! realise a desired generalised force on q = (θx, θy) = θ·(cos ψ, sin ψ), within [p_min, p_max].
//!
//! The pressures act through τ = α·A·p (N·m), A = [a₁ a₂ a₃] with a₁, a₂, a₃ the unit vectors at −30°, 210° and
//! 90°: in the bending plane ψ, d(ψ)ᵀ·A = −R(ψ) (SPEC §2's pressure map, the 1-DOF angle being θ = −|q|), so the
//! planar model's input u = R(ψ)·p is −d(ψ)·(A·p). Since Σ aᵢ = 0, equal pressure in all chambers does nothing
//! (A·1 = 0): the null direction, fixed here by a stated [`NullCriterion`]. And A·Aᵀ = (3/2)·I.
//!
//! Closed form, no iteration. With v the desired A·p (MPa) and Δ = p_max − p_min:
//! - the least-norm solution is p* = (2/3)·Aᵀ·v, and every solution is p* + t·1;
//! - one lies within the limits iff max p* − min p* ≤ Δ, i.e. v lies in the regular hexagon A([0, Δ]³), of
//!   circumradius Δ, vertices ±Δ·aᵢ: then A·p = v exactly, t from the criterion;
//! - otherwise the least-squares best min |A·p − v| over the box is the point of the hexagon nearest v (A·p
//!   ranges over exactly that hexagon), found on its six edges, and reported as [`AllocationStatus::Saturated`].

use crate::ModelError;
use crate::allocation::PressureLimits;
use crate::error::check_finite;

const H: f64 = 0.866_025_403_784_438_6; // √3/2

/// The chambers' directions a₁, a₂, a₃ (columns of A): unit vectors at −30°, 210°, 90°.
pub const CHAMBER_DIRECTIONS: [[f64; 2]; 3] = [[H, -0.5], [-H, -0.5], [0.0, 1.0]];

/// A·p: the generalised force per unit α of chamber pressures `p` (MPa).
#[inline]
pub fn pressure_force(p: [f64; 3]) -> [f64; 2] {
    let a = CHAMBER_DIRECTIONS;
    [a[0][0] * p[0] + a[1][0] * p[1] + a[2][0] * p[2], a[0][1] * p[0] + a[1][1] * p[1] + a[2][1] * p[2]]
}

/// How the null direction (equal pressure in every chamber) is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum NullCriterion {
    /// The lowest pressures that realise the force: the least-inflated chamber at p_min (the least air, and the
    /// planar controllers' choice of p_min for the chambers they do not drive).
    MinimumPressure,
    /// The mean pressure at the middle of [p_min, p_max] where the limits allow, the nearest mean they allow
    /// otherwise: a pre-inflation fixed by the limits alone, with a small force's chambers about equally far from
    /// either clamp. Along a circle each chamber's pressure is then a sinusoid about the middle, and no chamber
    /// vents to its floor as the bending direction passes it (where minimum pressure hands it over, at the
    /// regulator's own venting pace). The default: on the 2-DOF detection study it makes fewer false detections
    /// and presses walls less than minimum pressure (README, 2-DOF).
    #[default]
    MidRange,
    /// The mean pressure at `level` (MPa) where the limits allow, the nearest mean they allow otherwise: a
    /// pre-inflation that stiffens the segment and keeps every chamber off its floor.
    PreInflation {
        /// Mean chamber pressure (MPa).
        level: f64,
    },
}

/// Whether the force was realised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AllocationStatus {
    /// A·p = v exactly (to round-off), within the limits.
    Exact,
    /// v lies beyond what the limits allow: A·p is the nearest force they allow.
    Saturated,
}

/// The outcome of [`allocate_segment`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentAllocation {
    /// Chamber pressures p₁, p₂, p₃ (MPa), within the limits.
    pub pressures: [f64; 3],
    /// The force asked for, v (MPa, per unit α).
    pub requested: [f64; 2],
    /// The force realised, A·p (MPa, per unit α).
    pub achieved: [f64; 2],
    /// Exact or saturated.
    pub status: AllocationStatus,
}

/// The pressures realising A·p = `v` (MPa) within `limits`, or the least-squares best (module docs), the null
/// direction by `null`. Refuses non-finite inputs and a pre-inflation level outside the limits.
pub fn allocate_segment(
    v: [f64; 2],
    limits: &PressureLimits,
    null: NullCriterion,
) -> Result<SegmentAllocation, ModelError> {
    check_finite("desired generalised force vx (MPa)", v[0])?;
    check_finite("desired generalised force vy (MPa)", v[1])?;
    let (lo, hi) = (limits.p_min, limits.p_max);
    if let NullCriterion::PreInflation { level } = null
        && !(level.is_finite() && (lo..=hi).contains(&level))
    {
        return Err(ModelError::InvalidParameter {
            field: "null.level",
            value: level,
            expected: "a mean pressure within [p_min, p_max] (MPa)",
        });
    }
    let delta = hi - lo;
    let star = |w: [f64; 2]| CHAMBER_DIRECTIONS.map(|a| (2.0 / 3.0) * (a[0] * w[0] + a[1] * w[1]));
    let spread = |p: [f64; 3]| {
        let max = p[0].max(p[1]).max(p[2]);
        let min = p[0].min(p[1]).min(p[2]);
        (min, max)
    };
    let (min, max) = spread(star(v));
    // Inside the hexagon (a relative slack of 1e-12 for a v on its edge).
    let (w, status) = if max - min <= delta * (1.0 + 1e-12) {
        (v, AllocationStatus::Exact)
    } else {
        (nearest_in_hexagon(v, delta), AllocationStatus::Saturated)
    };
    let p_star = star(w);
    let (min, max) = spread(p_star);
    // Every solution p* + t·1 within the limits: t ∈ [lo − min, hi − max] (a point on the hexagon's edge).
    let (t_lo, t_hi) = (lo - min, (hi - max).max(lo - min));
    let t = match null {
        NullCriterion::MinimumPressure => t_lo,
        NullCriterion::MidRange => (0.5 * (lo + hi)).clamp(t_lo, t_hi),
        // Σ p*ᵢ = 0, so the mean pressure is t itself.
        NullCriterion::PreInflation { level } => level.clamp(t_lo, t_hi),
    };
    let pressures = p_star.map(|x| (x + t).clamp(lo, hi));
    Ok(SegmentAllocation { pressures, requested: v, achieved: pressure_force(pressures), status })
}

/// The point of the regular hexagon of circumradius `delta` with vertices ±delta·aᵢ (at 30° + k·60°) nearest `v`,
/// for a `v` outside it: the nearest of its six edges' nearest points.
fn nearest_in_hexagon(v: [f64; 2], delta: f64) -> [f64; 2] {
    let vertex = |k: usize| {
        let angle = core::f64::consts::FRAC_PI_6 + k as f64 * core::f64::consts::FRAC_PI_3;
        [delta * angle.cos(), delta * angle.sin()]
    };
    let mut best = (f64::INFINITY, [0.0; 2]);
    for k in 0..6 {
        let (a, b) = (vertex(k), vertex((k + 1) % 6));
        let e = [b[0] - a[0], b[1] - a[1]];
        let s = (((v[0] - a[0]) * e[0] + (v[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1])).clamp(0.0, 1.0);
        let q = [a[0] + s * e[0], a[1] + s * e[1]];
        let d = (v[0] - q[0]).powi(2) + (v[1] - q[1]).powi(2);
        if d < best.0 {
            best = (d, q);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::pressure_map;

    fn limits() -> PressureLimits {
        PressureLimits::default()
    }

    /// In the bending plane ψ the chambers' force is the planar map's, with the planar angle θ = −|q|:
    /// d(ψ)·(A·p) = −R(ψ)·p for every ψ and p (round-off, 1e-15 MPa).
    #[test]
    fn the_planar_map_is_the_force_along_the_bending_plane() {
        for k in 0..360 {
            let psi = (k as f64).to_radians();
            let r = pressure_map(psi);
            for p in [[0.1, 0.006, 0.006], [0.02, 0.2, 0.07], [0.275, 0.275, 0.275]] {
                let f = pressure_force(p);
                let along = psi.cos() * f[0] + psi.sin() * f[1];
                let planar = r[0] * p[0] + r[1] * p[1] + r[2] * p[2];
                assert!((along + planar).abs() < 1e-15, "ψ {k}°: {along} against {planar}");
            }
        }
        // Equal pressures do nothing: the null direction.
        let f = pressure_force([0.2; 3]);
        assert!(f[0].abs() < 1e-16 && f[1].abs() < 1e-16);
    }

    /// A feasible force is realised exactly, with the least-inflated chamber at p_min (minimum pressure) or the
    /// mean pressure at the pre-inflation level.
    #[test]
    fn a_feasible_force_is_realised_exactly_under_either_criterion() {
        let l = limits();
        for v in [[0.0, 0.0], [0.1, -0.05], [-0.2, 0.1], [0.0, 0.23]] {
            let a = allocate_segment(v, &l, NullCriterion::MinimumPressure).unwrap();
            assert_eq!(a.status, AllocationStatus::Exact, "{v:?}");
            assert!((a.achieved[0] - v[0]).abs() < 1e-15 && (a.achieved[1] - v[1]).abs() < 1e-15, "{a:?}");
            let min = a.pressures.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!((min - l.p_min).abs() < 1e-15, "{a:?}");
        }
        // Forces whose pressures' spread (at most 0.14 MPa) leaves room for a mean of 0.12 MPa.
        for v in [[0.0, 0.0], [0.1, -0.05], [-0.05, 0.08]] {
            let b = allocate_segment(v, &l, NullCriterion::PreInflation { level: 0.12 }).unwrap();
            let mean = b.pressures.iter().sum::<f64>() / 3.0;
            assert!((mean - 0.12).abs() < 1e-15 && b.status == AllocationStatus::Exact, "{b:?}");
            assert!((b.achieved[0] - v[0]).abs() < 1e-15 && (b.achieved[1] - v[1]).abs() < 1e-15);
        }
        // Mid-range: the mean at the middle of the limits.
        for v in [[0.0, 0.0], [0.1, -0.05], [-0.05, 0.08]] {
            let m = allocate_segment(v, &l, NullCriterion::MidRange).unwrap();
            let mean = m.pressures.iter().sum::<f64>() / 3.0;
            assert!((mean - 0.5 * (l.p_min + l.p_max)).abs() < 1e-15 && m.status == AllocationStatus::Exact, "{m:?}");
            assert!((m.achieved[0] - v[0]).abs() < 1e-15 && (m.achieved[1] - v[1]).abs() < 1e-15);
        }
        // A force too large for a mean at mid-range (spread 0.23 MPa): the highest mean the limits allow, the
        // fullest chamber at p_max.
        let m = allocate_segment([0.0, 0.23], &l, NullCriterion::MidRange).unwrap();
        assert!((m.pressures[2] - l.p_max).abs() < 1e-15 && m.status == AllocationStatus::Exact, "{m:?}");
        // A pre-inflation the force does not leave room for: the nearest mean the limits allow.
        // Here a mean of p_min is below what the force allows: the lowest mean it allows is the minimum-pressure one.
        let c = allocate_segment([0.0, 0.23], &l, NullCriterion::PreInflation { level: 0.006 }).unwrap();
        let d = allocate_segment([0.0, 0.23], &l, NullCriterion::MinimumPressure).unwrap();
        assert_eq!(c, d);
        assert_eq!(c.status, AllocationStatus::Exact);
    }

    #[test]
    fn bad_input_is_refused() {
        let l = limits();
        assert!(matches!(
            allocate_segment([f64::NAN, 0.0], &l, NullCriterion::MinimumPressure),
            Err(ModelError::NonFinite { .. })
        ));
        assert!(matches!(
            allocate_segment([0.0, 0.0], &l, NullCriterion::PreInflation { level: 0.5 }),
            Err(ModelError::InvalidParameter { field: "null.level", .. })
        ));
    }

    proptest::proptest! {
        /// Against brute force: no pressures on a 41³ grid of the box (nor the grid's best refined by the
        /// allocation's own exactness) come nearer the requested force than the allocation's, beyond the grid's
        /// resolution; the pressures are always within the limits; saturated means out of reach.
        #[test]
        fn no_pressures_in_the_box_come_nearer(vx in -0.5f64..0.5, vy in -0.5f64..0.5) {
            let l = limits();
            let a = allocate_segment([vx, vy], &l, NullCriterion::MinimumPressure).unwrap();
            proptest::prop_assert!(a.pressures.iter().all(|&p| (l.p_min..=l.p_max).contains(&p)));
            let dist = |f: [f64; 2]| ((f[0] - vx).powi(2) + (f[1] - vy).powi(2)).sqrt();
            let ours = dist(a.achieved);
            let n = 40;
            let step = (l.p_max - l.p_min) / n as f64;
            let mut best = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=n {
                    for k in 0..=n {
                        let p = [i, j, k].map(|m| l.p_min + m as f64 * step);
                        best = best.min(dist(pressure_force(p)));
                    }
                }
            }
            // The grid's nearest force is within |A|·step/2·√3 of the true optimum (|A| = √(3/2)).
            let resolution = 1.5f64.sqrt() * step * 3f64.sqrt() / 2.0;
            proptest::prop_assert!(ours <= best + 1e-12, "ours {ours} against the grid's {best}");
            proptest::prop_assert!(best <= ours + resolution + 1e-12);
            match a.status {
                AllocationStatus::Exact => proptest::prop_assert!(ours < 1e-12),
                AllocationStatus::Saturated => proptest::prop_assert!(best > 1e-9),
            }
            // The other criteria move along the null direction only: the same force, within the limits.
            for null in [NullCriterion::MidRange, NullCriterion::PreInflation { level: 0.1 }] {
                let b = allocate_segment([vx, vy], &l, null).unwrap();
                proptest::prop_assert!(b.pressures.iter().all(|&p| (l.p_min..=l.p_max).contains(&p)));
                proptest::prop_assert!(dist(b.achieved) <= ours + 1e-12, "{null:?}: {b:?} against {a:?}");
                proptest::prop_assert_eq!(b.status, a.status);
            }
        }
    }
}
