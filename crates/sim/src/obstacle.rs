//! Obstacles in the bending plane, touching the top-plate centre through a Hunt–Crossley normal law.
//!
//! Coordinates in the bending plane: h along d(ψ) (the horizontal direction the tip moves to as θ grows
//! negative) and z up the base axis. The tip is at (h, z) = (−2l·sin(θ/2), 2l·cos(θ/2)) with the tip Jacobian
//! (J_h, J_z) = ∂(h, z)/∂θ ([`softsmart_model::tip_jacobian`] in the plane). A penetration δ ≥ 0 along the
//! obstacle's outward normal n gives f = k·δ^e·(1 + c·δ̇) ≥ 0 (Hunt–Crossley: the damping vanishes with δ, so
//! the force is continuous at touch-down), and the bending torque τ = (J·n)·f (SPEC §2, τ_ext = J_tipᵀ f).

use serde::{Deserialize, Serialize};
use softsmart_model::{Arm, Model};

use crate::error::{SimError, check};

/// The obstacle's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// A plane tangent to the tip's path at the contact angle, its normal against the motion toward negative θ.
    Plane,
    /// A sphere of `radius` touching the tip at the contact angle, its centre further along the motion.
    Sphere,
}

/// One obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Shape.
    pub shape: Shape,
    /// Bending angle at which the tip touches the obstacle (rad).
    pub contact_angle: f64,
    /// Sphere radius (m); spheres only.
    #[serde(default)]
    pub radius: Option<f64>,
    /// A yielding obstacle: its contact angle moves linearly from `contact_angle` at `appear_at` to this
    /// angle (rad) at `remove_at` (used to replay a logged contact whose obstacle gave way).
    #[serde(default)]
    pub final_contact_angle: Option<f64>,
    /// Contact stiffness k (N/m^e).
    pub stiffness: f64,
    /// Force exponent e (1 for a flat plate, 1.5 for Hertzian spheres).
    #[serde(default = "one")]
    pub exponent: f64,
    /// Hunt–Crossley damping c (s/m).
    #[serde(default)]
    pub damping: f64,
    /// Time it appears (s).
    #[serde(default)]
    pub appear_at: f64,
    /// Time it is removed (s); never if absent.
    #[serde(default)]
    pub remove_at: Option<f64>,
    /// Normal force that crushes it (N); never crushed if absent. A crushed obstacle exerts no more force.
    #[serde(default)]
    pub crush_force: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// A contact: the normal force, its bending torque and the torque's partials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Normal force f ≥ 0 (N).
    pub force: f64,
    /// Bending torque τ = (J·n)·f (N·m).
    pub torque: f64,
    /// ∂τ/∂θ (N·m/rad).
    pub torque_theta: f64,
    /// ∂τ/∂θ̇ (N·m·s/rad).
    pub torque_omega: f64,
    /// The tip's distance to the surface (m): negative inside it, +∞ when the obstacle is not there.
    pub clearance: f64,
}

impl Contact {
    /// No contact.
    pub const NONE: Contact =
        Contact { force: 0.0, torque: 0.0, torque_theta: 0.0, torque_omega: 0.0, clearance: f64::INFINITY };
}

/// An obstacle placed in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// The spec.
    pub spec: ObstacleSpec,
    /// The model and bending plane it was placed for (a yielding obstacle is re-placed as it moves).
    model: Model,
    psi: f64,
    /// A point of the surface (plane) or the centre (sphere), (h, z) in m.
    point: [f64; 2],
    /// Outward unit normal of the plane (toward the arm's free side).
    normal: [f64; 2],
    /// Sphere radius (m), 0 for a plane.
    radius: f64,
    /// When it was crushed (s).
    pub crushed_at: Option<f64>,
}

/// Tip position (h, z) and Jacobian (J_h, J_z) in the bending plane.
#[inline]
pub fn tip_in_plane(model: &Model, theta: f64, r_s: f64) -> ([f64; 2], [f64; 2]) {
    tip_from_arm(&Arm::new(model.geometry.length, theta, r_s))
}

/// The same from an evaluated arm: p = (−2l·sin(θ/2), 2l·cos(θ/2)), J = ∂p/∂θ.
#[inline]
pub fn tip_from_arm(a: &Arm) -> ([f64; 2], [f64; 2]) {
    let p = [-2.0 * a.l * a.sin_half, 2.0 * a.l * a.cos_half];
    let j = [-2.0 * a.h * a.sin_half - a.l * a.cos_half, 2.0 * a.h * a.cos_half - a.l * a.sin_half];
    (p, j)
}

/// A sphere's radius is given and > 0 m; a plane has none. `f` names the field.
pub(crate) fn check_radius(f: &dyn Fn(&str) -> String, sphere: bool, radius: Option<f64>) -> Result<(), SimError> {
    match (sphere, radius) {
        (true, Some(r)) => check(&f("radius"), r, r > 0.0, "a radius > 0 m"),
        (true, None) => check(&f("radius"), f64::NAN, false, "a radius > 0 m for a sphere"),
        (false, Some(r)) => check(&f("radius"), r, false, "no radius for a plane"),
        (false, None) => Ok(()),
    }
}

/// The contact law's fields and the obstacle's times, as the planar and the 2-DOF obstacles share them.
pub(crate) fn check_contact_law(
    f: &dyn Fn(&str) -> String,
    stiffness: f64,
    exponent: f64,
    damping: f64,
    appear_at: f64,
    remove_at: Option<f64>,
) -> Result<(), SimError> {
    check(&f("stiffness"), stiffness, stiffness > 0.0, "a stiffness > 0 N/m^e")?;
    check(&f("exponent"), exponent, (1.0..=2.0).contains(&exponent), "an exponent in [1, 2]")?;
    check(&f("damping"), damping, damping >= 0.0, "a damping >= 0 s/m")?;
    check(&f("appear_at"), appear_at, appear_at >= 0.0, "a time >= 0 s")?;
    if let Some(r) = remove_at {
        check(&f("remove_at"), r, r > appear_at, "a time after appear_at (s)")?;
    }
    Ok(())
}

impl ObstacleSpec {
    /// Checks the fields; `i` is the obstacle's index for the message.
    pub fn validate(&self, i: usize) -> Result<(), SimError> {
        let f = |name: &str| format!("obstacles[{i}].{name}");
        let angle = self.contact_angle;
        check_radius(&f, self.shape == Shape::Sphere, self.radius)?;
        check(&f("contact_angle"), angle, angle.abs() < 3.0, "an angle within (-3, 3) rad")?;
        check_contact_law(&f, self.stiffness, self.exponent, self.damping, self.appear_at, self.remove_at)?;
        if let Some(a) = self.final_contact_angle {
            check(&f("final_contact_angle"), a, a.abs() < 3.0, "an angle within (-3, 3) rad")?;
            if self.remove_at.is_none() {
                return Err(SimError::InvalidParameter {
                    field: f("final_contact_angle"),
                    value: a,
                    expected: "a remove_at time for the obstacle to reach its final angle by",
                });
            }
        }
        if let Some(c) = self.crush_force {
            check(&f("crush_force"), c, c > 0.0, "a force > 0 N")?;
        }
        Ok(())
    }
}

impl Obstacle {
    /// Places `spec` for the plant's model and bending plane.
    pub fn new(spec: ObstacleSpec, model: &Model, psi: f64) -> Self {
        let radius = spec.radius.unwrap_or(0.0);
        let (point, normal) = Self::place(model, psi, spec.contact_angle, radius);
        Self { spec, model: *model, psi, point, normal, radius, crushed_at: None }
    }

    /// Surface point (or sphere centre) and normal for a contact at `angle`.
    fn place(model: &Model, psi: f64, angle: f64, radius: f64) -> ([f64; 2], [f64; 2]) {
        let (p, j) = tip_in_plane(model, angle, model.signed_offset(psi, angle));
        let n = (j[0] * j[0] + j[1] * j[1]).sqrt();
        // Motion toward negative θ moves the tip along −J: the surface faces it with normal +J/|J|.
        let normal = [j[0] / n, j[1] / n];
        ([p[0] - radius * normal[0], p[1] - radius * normal[1]], normal)
    }

    /// Point and normal at time t (they move for a yielding obstacle).
    #[inline]
    fn placement(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        match (self.spec.final_contact_angle, self.spec.remove_at) {
            (Some(end), Some(r)) => {
                let w = ((t - self.spec.appear_at) / (r - self.spec.appear_at)).clamp(0.0, 1.0);
                let angle = self.spec.contact_angle + w * (end - self.spec.contact_angle);
                Self::place(&self.model, self.psi, angle, self.radius)
            }
            _ => (self.point, self.normal),
        }
    }

    /// Whether it is there at time t.
    #[inline]
    pub fn present(&self, t: f64) -> bool {
        t >= self.spec.appear_at && self.spec.remove_at.is_none_or(|r| t < r) && self.crushed_at.is_none_or(|c| t < c)
    }

    /// Normal force (N) and bending torque (N·m) on the tip at (θ, θ̇).
    #[inline]
    pub fn contact(&self, t: f64, p: [f64; 2], j: [f64; 2], theta_dot: f64) -> (f64, f64) {
        let c = self.contact_with_partials(t, p, j, theta_dot);
        (c.force, c.torque)
    }

    /// The contact and its torque's partials. With g = J·n, δ̇ = −g·θ̇ and ∂δ/∂θ = −g (exact for the plane
    /// and the sphere): ∂τ/∂θ = −g²·k·e·δ^(e−1)·(1 + c·δ̇) and ∂τ/∂θ̇ = −g²·k·δ^e·c, leaving out ∂g/∂θ
    /// (the tip Jacobian's own change; for the Rosenbrock W only).
    #[inline]
    pub fn contact_with_partials(&self, t: f64, p: [f64; 2], j: [f64; 2], theta_dot: f64) -> Contact {
        if !self.present(t) {
            return Contact::NONE;
        }
        let (point, normal) = self.placement(t);
        let n = if self.radius > 0.0 {
            let d = [p[0] - point[0], p[1] - point[1]];
            let dist = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-12);
            [d[0] / dist, d[1] / dist]
        } else {
            normal
        };
        let delta = if self.radius > 0.0 {
            let d = [p[0] - point[0], p[1] - point[1]];
            self.radius - (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-12)
        } else {
            -((p[0] - point[0]) * n[0] + (p[1] - point[1]) * n[1])
        };
        if delta <= 0.0 {
            return Contact { clearance: -delta, ..Contact::NONE };
        }
        let g = j[0] * n[0] + j[1] * n[1];
        let delta_dot = -g * theta_dot;
        // δ^e and δ^(e−1) without `powf` for the two exponents the scenarios use (a flat plate, a Hertzian sphere).
        let e = self.spec.exponent;
        let (de, de1) = if e == 1.0 {
            (delta, 1.0)
        } else if e == 1.5 {
            let r = delta.sqrt();
            (delta * r, r)
        } else {
            (delta.powf(e), delta.powf(e - 1.0))
        };
        let (k, c) = (self.spec.stiffness, self.spec.damping);
        let f = k * de * (1.0 + c * delta_dot);
        if f <= 0.0 {
            return Contact { clearance: -delta, ..Contact::NONE };
        }
        Contact {
            force: f,
            torque: g * f,
            torque_theta: -g * g * k * e * de1 * (1.0 + c * delta_dot),
            torque_omega: -g * g * k * de * c,
            clearance: -delta,
        }
    }

    /// Event times (appearance, removal) within [a, b).
    pub fn events(&self, a: f64, b: f64) -> impl Iterator<Item = f64> + '_ {
        [Some(self.spec.appear_at), self.spec.remove_at].into_iter().flatten().filter(move |&t| t > a && t < b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(shape: Shape, radius: Option<f64>) -> ObstacleSpec {
        ObstacleSpec {
            shape,
            contact_angle: -0.2,
            radius,
            final_contact_angle: None,
            stiffness: 2000.0,
            exponent: 1.0,
            damping: 5.0,
            appear_at: 1.0,
            remove_at: Some(5.0),
            crush_force: None,
        }
    }

    fn at(o: &Obstacle, m: &Model, t: f64, theta: f64, theta_dot: f64) -> (f64, f64) {
        let (p, j) = tip_in_plane(m, theta, m.signed_offset(5.3, theta));
        o.contact(t, p, j, theta_dot)
    }

    #[test]
    fn touches_at_the_contact_angle_and_pushes_back() {
        let m = Model::default();
        for (shape, r) in [(Shape::Plane, None), (Shape::Sphere, Some(0.008))] {
            let o = Obstacle::new(spec(shape, r), &m, 5.3);
            assert_eq!(at(&o, &m, 2.0, -0.19, 0.0), (0.0, 0.0), "{shape:?}: free before the contact angle");
            let (f, tau) = at(&o, &m, 2.0, -0.21, 0.0);
            // The arm moving toward negative θ is pushed back: positive torque, force ≈ k·|J|·Δθ for a plane.
            assert!(f > 0.0 && tau > 0.0, "{shape:?}: {f} {tau}");
            // Continuous at touch-down (Hunt–Crossley): a tiny penetration gives a tiny force even when fast.
            let (f0, _) = at(&o, &m, 2.0, -0.2 - 1e-9, -5.0);
            assert!(f0 < 1e-3, "{shape:?}: {f0}");
            // Absent before it appears and after it is removed.
            assert_eq!(at(&o, &m, 0.5, -0.25, 0.0).0, 0.0);
            assert_eq!(at(&o, &m, 5.0, -0.25, 0.0).0, 0.0);
        }
        // Plane: the force is the stiffness times the penetration along the normal, τ = (J·n)·f.
        let o = Obstacle::new(spec(Shape::Plane, None), &m, 5.3);
        let (f, tau) = at(&o, &m, 2.0, -0.201, 0.0);
        let (_, j) = tip_in_plane(&m, -0.2, m.signed_offset(5.3, -0.2));
        let jn = (j[0] * j[0] + j[1] * j[1]).sqrt();
        assert!((f - 2000.0 * jn * 0.001).abs() < 0.01 * f, "{f}");
        assert!((tau - jn * f).abs() < 0.01 * tau, "{tau}");
    }

    /// The clearance is the tip's distance to the surface: positive before the contact angle, negative (the depth)
    /// past it, zero at it to first order (|J|·Δθ), and +∞ while the obstacle is not there.
    #[test]
    fn the_clearance_is_the_distance_to_the_surface() {
        let m = Model::default();
        for (shape, r) in [(Shape::Plane, None), (Shape::Sphere, Some(0.008))] {
            let o = Obstacle::new(spec(shape, r), &m, 5.3);
            let clearance = |t: f64, theta: f64| {
                let (p, j) = tip_in_plane(&m, theta, m.signed_offset(5.3, theta));
                (o.contact_with_partials(t, p, j, 0.0).clearance, j[0].hypot(j[1]))
            };
            let (before, j) = clearance(2.0, -0.199);
            let (past, _) = clearance(2.0, -0.201);
            assert!(before > 0.0 && past < 0.0, "{shape:?}: {before} before, {past} past");
            assert!((before - 1e-3 * j).abs() < 1e-3 * 1e-3 * j, "{shape:?}: {before} m against |J|·Δθ = {}", 1e-3 * j);
            assert_eq!(clearance(0.5, -0.201).0, f64::INFINITY, "not there yet");
        }
    }

    #[test]
    fn a_yielding_obstacle_moves_to_its_final_angle() {
        let m = Model::default();
        let o = Obstacle::new(ObstacleSpec { final_contact_angle: Some(-0.3), ..spec(Shape::Plane, None) }, &m, 5.3);
        assert!(at(&o, &m, 1.0, -0.21, 0.0).0 > 0.0, "at the start it is at −0.2 rad");
        assert_eq!(at(&o, &m, 4.99, -0.21, 0.0).0, 0.0, "near the end it has moved to about −0.3 rad");
    }

    #[test]
    fn invalid_obstacles_name_the_field() {
        let bad = ObstacleSpec { stiffness: -1.0, ..spec(Shape::Plane, None) };
        assert!(bad.validate(2).unwrap_err().to_string().contains("obstacles[2].stiffness"));
        assert!(spec(Shape::Sphere, None).validate(0).unwrap_err().to_string().contains("radius"));
        let late = ObstacleSpec { remove_at: Some(0.5), ..spec(Shape::Plane, None) };
        assert!(late.validate(0).unwrap_err().to_string().contains("remove_at"));
    }
}
