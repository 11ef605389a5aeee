//! `softsmart model`: r, l, h, M, C·θ̇, G, p_top and J_tip at one state.

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use serde::Serialize;
use softsmart_model::{Arm, Model, Triangle, tip_jacobian, top_position};

#[derive(Clone, Copy, ValueEnum)]
pub enum TriangleArg {
    /// The paper's eq. 1 (inradius l_tri/(2√3), ψ0 = −π).
    Paper,
    /// The authors' code (circumradius √3/6·l_tri + w); the default.
    Authors,
}

#[derive(clap::Args)]
pub struct Args {
    /// Bending angle θ (rad), |θ| ≤ π.
    #[arg(long, allow_hyphen_values = true)]
    theta: f64,
    /// Bending rate θ̇ (rad/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    theta_dot: f64,
    /// Bending-plane angle ψ (rad).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    psi: f64,
    /// The signed offset r_s itself (m), instead of r(ψ) from a triangle.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "triangle")]
    r: Option<f64>,
    /// Compute r(ψ) from this triangle and apply sign(θ) (sign(0) = −1, the rig's bending side).
    #[arg(long, value_enum)]
    triangle: Option<TriangleArg>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Output {
    theta: f64,
    theta_dot: f64,
    psi: f64,
    /// Signed offset r_s (m).
    r: f64,
    l: f64,
    h: f64,
    #[serde(rename = "M")]
    m: f64,
    coriolis: f64,
    #[serde(rename = "G")]
    g: f64,
    f: f64,
    b: f64,
    p_top: [f64; 3],
    #[serde(rename = "J_tip")]
    j_tip: [f64; 3],
}

fn finite(name: &str, v: f64, unit: &str) -> Result<f64> {
    if !v.is_finite() {
        bail!("--{name} must be a finite number of {unit}, got {v}");
    }
    Ok(v)
}

pub fn run(a: Args) -> Result<()> {
    let theta = finite("theta", a.theta, "rad")?;
    if theta.abs() > std::f64::consts::PI {
        bail!("--theta {theta} rad is out of range: expected |theta| <= pi");
    }
    let theta_dot = finite("theta-dot", a.theta_dot, "rad/s")?;
    let psi = finite("psi", a.psi, "rad")?;
    let mut model = Model::default();
    let r_s = match a.r {
        Some(r) => {
            let r = finite("r", r, "m")?;
            let max = model.geometry.max_offset();
            if r.abs() >= max {
                bail!("--r {r} m is out of range: expected |r| < L/pi = {max:.4} m so the half chord stays positive");
            }
            r
        }
        None => {
            model.offset.triangle = match a.triangle.unwrap_or(TriangleArg::Authors) {
                TriangleArg::Paper => Triangle::Paper,
                TriangleArg::Authors => Triangle::Authors,
            };
            model.signed_offset(psi, theta)
        }
    };
    model.validate().context("default model")?;
    let len = model.geometry.length;
    let arm = Arm::new(len, theta, r_s);
    let d = model.dynamics(theta, theta_dot, r_s);
    let out = Output {
        theta,
        theta_dot,
        psi,
        r: r_s,
        l: arm.l,
        h: arm.h,
        m: d.inertia,
        coriolis: d.coriolis_torque,
        g: d.gravity_torque,
        f: d.f,
        b: d.b,
        p_top: top_position(len, psi, theta, r_s),
        j_tip: tip_jacobian(len, psi, theta, r_s),
    };
    if a.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        let v3 = |v: [f64; 3]| format!("[{:.9e}, {:.9e}, {:.9e}]", v[0], v[1], v[2]);
        println!("theta      {:>18.9e} rad", out.theta);
        println!("theta_dot  {:>18.9e} rad/s", out.theta_dot);
        println!("psi        {:>18.9e} rad", out.psi);
        println!("r (signed) {:>18.9e} m", out.r);
        println!("l          {:>18.9e} m", out.l);
        println!("h          {:>18.9e} m/rad", out.h);
        println!("M          {:>18.9e} kg m^2", out.m);
        println!("C*thetadot {:>18.9e} N m", out.coriolis);
        println!("G          {:>18.9e} N m", out.g);
        println!("f          {:>18.9e} rad/s^2", out.f);
        println!("b          {:>18.9e} rad/s^2/MPa", out.b);
        println!("p_top      {} m", v3(out.p_top));
        println!("J_tip      {} m/rad", v3(out.j_tip));
    }
    Ok(())
}
