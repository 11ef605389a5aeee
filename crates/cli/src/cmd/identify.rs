//! `softsmart identify`: k, d, α from excitation trials, per trial and pooled, both offset signs.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_ident::{Bounds, ModelClass, ModelKind, ProtocolOptions, Trial, identify, simulate_theta};

use super::Staged;

#[derive(clap::Args)]
pub struct Args {
    /// Excitation trials (the authors' open-loop format, SPEC §9, or the rig's `--mcap` log of an [excitation]), or
    /// with --dof 2 the segment's logs (CSV naming t, theta_x, theta_y, p1, p2, p3: the rig's `--log`, a trace.csv).
    #[arg(required = true)]
    trials: Vec<PathBuf>,
    /// 1: the planar arm (the paper's); 2: the segment bending in any direction (k, d, α of the 2-DOF model).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    dof: u8,
    /// Model file to write (TOML of softsmart_model::Model).
    #[arg(long)]
    out: PathBuf,
    /// Model structure: extended (the offset r(ψ)) or pcc (r = 0).
    #[arg(long, default_value = "extended")]
    model: ModelKind,
    /// Which bounds the model file holds: half-width (95 % confidence half-width of the per-trial values, Student
    /// t) or authors (Δ = mean − 1.96·σ/√n over the 2N half-trial fits).
    #[arg(long, default_value = "half-width")]
    bounds: Bounds,
    /// Model class (constant, cubic-stiffness, angle-gain, speed-damping, hysteresis; default: the best generaliser).
    #[arg(long, default_value_t = softsmart_ident::protocol::DEFAULT_CLASS)]
    class: ModelClass,
    /// For every class, also fit every trial left out by the pooled fit of the others (the generalisation
    /// figure), and print the classes side by side with their parameter counts, AIC and BIC.
    #[arg(long)]
    leave_one_out: bool,
    /// Folder for plots: measured vs simulated θ per trial; per-trial parameters with their interval.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
    /// Skip malformed rows (each reported, and counted in the JSON) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
    /// The robot's geometry, which the model's M and G take: a TOML of mass (kg), length (m), l_tri (m), width (m)
    /// and gravity (m/s²), any left out the authors', or a model file whose [geometry] is taken. Default: the
    /// authors' robot.
    #[arg(long)]
    geometry: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let started = std::time::Instant::now();
    let geometry = a.geometry.as_deref().map(softsmart_sim::scenario::load_geometry).transpose()?.unwrap_or_default();
    if a.dof == 2 {
        let id = softsmart_ident::segment_protocol::identify_segment_files(&a.trials, a.model, &geometry)?;
        softsmart_data::output::write_atomic(&a.out, &id.model_file_text(started.elapsed().as_secs_f64()))?;
        println!("{}", if a.json { serde_json::to_string_pretty(&id)? } else { id.text_report() });
        return Ok(());
    }
    let read: Vec<_> = a.trials.iter().map(|p| Trial::read(p, a.skip_malformed)).collect::<Result<_, _>>()?;
    read.iter().flat_map(|r| &r.1).for_each(|s| eprintln!("warning: skipped {}", s.error));
    let trials: Vec<Trial> = read.iter().map(|r| r.0.clone()).collect();
    let options =
        ProtocolOptions { model: a.model, bounds: a.bounds, leave_one_out: a.leave_one_out, class: a.class, geometry };
    let id = identify(&trials, &options)?;
    id.warnings.iter().for_each(|w| eprintln!("warning: {w}"));
    let (rep, opts, elapsed) = (id.report(), id.fit_options, started.elapsed().as_secs_f64());

    let names: Vec<String> = a.trials.iter().map(|t| t.display().to_string()).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let text = id.model_file_text(&names, &options, elapsed);
    softsmart_data::output::write_atomic(&a.out, &text)?;

    if let Some(dir) = &a.plots {
        let mut out = Staged::new(dir)?;
        for (i, t) in trials.iter().enumerate() {
            let sim = simulate_theta(t, &rep.per_trial[i].params, &opts);
            crate::plots::identification_trial(
                &out.path(&format!("trial-{:02}.png", i + 1)),
                t,
                &sim,
                rep.per_trial[i].fit_percent[0],
            )?;
        }
        let per: Vec<[f64; 3]> = rep.per_trial.iter().map(|f| [f.params.k, f.params.d, f.params.alpha]).collect();
        crate::plots::parameter_intervals(&out.path("parameters.png"), &per, &[rep.k, rep.d, rep.alpha])?;
        out.commit()?;
    }

    if a.json {
        let mut v = serde_json::to_value(&id)?;
        v["seconds"] = serde_json::json!(elapsed);
        v["model_file"] = serde_json::json!(a.out);
        v["skipped_rows"] = read.iter().map(|r| r.1.len()).collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print!("{}", id.text_report(&names));
    println!("model written to {} in {elapsed:.2} s", a.out.display());
    Ok(())
}
