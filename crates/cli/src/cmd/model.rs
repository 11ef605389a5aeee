//! `softsmart model`: r, l, h, M, C·θ̇, G, p_top and J_tip at one state.

use anyhow::{Context, Result};
use softsmart_model::{Evaluation, Model, Triangle};

#[derive(clap::Args)]
pub struct Args {
    /// Bending angle θ (rad), |θ| ≤ π.
    #[arg(long, allow_hyphen_values = true, required_unless_present = "theta_x")]
    theta: Option<f64>,
    /// The segment bending in any direction: θx (rad), with --theta-y (q = θ·(cos ψ, sin ψ)).
    #[arg(long, allow_hyphen_values = true, requires = "theta_y", conflicts_with_all = ["theta", "psi", "r"])]
    theta_x: Option<f64>,
    /// θy (rad).
    #[arg(long, allow_hyphen_values = true, requires = "theta_x")]
    theta_y: Option<f64>,
    /// Bending rate θ̇ (rad/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    theta_dot: f64,
    /// Bending-plane angle ψ (rad).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    psi: f64,
    /// The signed offset r_s itself (m), instead of r(ψ) from a triangle.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "triangle")]
    r: Option<f64>,
    /// Compute r(ψ) from this triangle and apply sign(θ) (sign(0) = −1, the rig's bending side): authors (the
    /// authors' code, circumradius √3/6·l_tri + w; the default), paper (eq. 1, inradius l_tri/(2√3)) or pcc (r = 0).
    #[arg(long)]
    triangle: Option<Triangle>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

fn finite(name: &str, v: f64, unit: &str) -> Result<f64> {
    anyhow::ensure!(v.is_finite(), "--{name} must be a finite number of {unit}, got {v}");
    Ok(v)
}

pub fn run(a: Args) -> Result<()> {
    if let (Some(x), Some(y)) = (a.theta_x, a.theta_y) {
        let mut model = Model::default();
        model.offset.triangle = a.triangle.unwrap_or_default();
        let e = softsmart_model::SegmentEvaluation::new(&model, [x, y], [0.0, 0.0])
            .map_err(|e| anyhow::anyhow!("--theta-x/--theta-y: {e}"))?;
        let v = serde_json::to_value(e)?;
        let rows = v.as_object().into_iter().flatten().map(|(k, v)| format!("{k:<10} {v}"));
        println!("{}", if a.json { v.to_string() } else { rows.collect::<Vec<_>>().join("\n") });
        return Ok(());
    }
    let theta = finite("theta", a.theta.unwrap_or(f64::NAN), "rad")?;
    anyhow::ensure!(theta.abs() <= std::f64::consts::PI, "--theta {theta} rad is out of range: expected |theta| <= pi");
    let (theta_dot, psi) = (finite("theta-dot", a.theta_dot, "rad/s")?, finite("psi", a.psi, "rad")?);
    let mut model = Model::default();
    let r_s = match a.r {
        Some(r) => finite("r", r, "m")?,
        None => {
            model.offset.triangle = a.triangle.unwrap_or_default();
            model.signed_offset(psi, theta)
        }
    };
    model.validate().context("default model")?;
    let out = Evaluation::new(&model, theta, theta_dot, psi, r_s).map_err(|e| match e {
        softsmart_model::ModelError::InvalidParameter { field: "r", value, .. } => anyhow::anyhow!(
            "--r {value} m is out of range: expected |r| < L/pi = {:.4} m so the half chord stays positive",
            model.geometry.max_offset()
        ),
        e => anyhow::anyhow!("{e}"),
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        for (name, v, unit) in out.scalars() {
            println!("{name:<10} {v:>18.9e} {unit}");
        }
        let v3 = |v: [f64; 3]| format!("[{:.9e}, {:.9e}, {:.9e}]", v[0], v[1], v[2]);
        println!("p_top      {} m", v3(out.p_top));
        println!("J_tip      {} m/rad", v3(out.j_tip));
    }
    Ok(())
}
