//! `softsmart identify`: k, d, α from excitation trials, per trial and pooled, both offset signs.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::ValueEnum;
use rayon::prelude::*;
use serde::Serialize;
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::fit::fit_percent;
use softsmart_ident::{Fit, FitOptions, ModelKind, Summary, Trial, fit_trials, simulate_theta, summarise};
use softsmart_model::{BoundKind, Identified, Model, OffsetModel, OffsetSign, Triangle};

use super::Staged;

#[derive(Clone, Copy, ValueEnum)]
pub enum ModelArg {
    Extended,
    Pcc,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub enum BoundsArg {
    /// 95 % confidence half-width of the per-trial values (Student t).
    HalfWidth,
    /// The authors' Δ = mean − 1.96·σ/√n over the 2N half-trial fits.
    Authors,
}

#[derive(clap::Args)]
pub struct Args {
    /// Excitation trials (the authors' open-loop format, SPEC §9).
    #[arg(required = true)]
    trials: Vec<PathBuf>,
    /// Model file to write (TOML of softsmart_model::Model).
    #[arg(long)]
    out: PathBuf,
    /// Model structure.
    #[arg(long, value_enum, default_value = "extended")]
    model: ModelArg,
    /// Which bounds the model file holds.
    #[arg(long, value_enum, default_value = "half-width")]
    bounds: BoundsArg,
    /// Also fit every trial left out by the pooled fit of the others (the generalisation figure).
    #[arg(long)]
    leave_one_out: bool,
    /// Folder for plots: measured vs simulated θ per trial; per-trial parameters with their interval.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct SignReport {
    sign: &'static str,
    pooled: Fit,
    per_trial: Vec<Fit>,
    k: Summary,
    d: Summary,
    alpha: Summary,
}

fn sign_name(s: OffsetSign) -> &'static str {
    match s {
        OffsetSign::Signed => "signed (r_s = sign(theta) r)",
        OffsetSign::Opposite => "opposite (r_s = -sign(theta) r)",
    }
}

pub fn run(a: Args) -> Result<()> {
    let started = std::time::Instant::now();
    let trials: Vec<Trial> = a
        .trials
        .iter()
        .map(|p| -> Result<Trial> {
            let log = read_authors_log(p, &ReadOptions::default())?;
            Ok(Trial::from_log(&log)?)
        })
        .collect::<Result<_>>()?;
    let refs: Vec<&Trial> = trials.iter().collect();
    let kind = match a.model {
        ModelArg::Extended => ModelKind::Extended,
        ModelArg::Pcc => ModelKind::Pcc,
    };
    let base = FitOptions { model: kind, ..FitOptions::default() };
    let signs: Vec<OffsetSign> =
        if kind == ModelKind::Pcc { vec![OffsetSign::Signed] } else { vec![OffsetSign::Signed, OffsetSign::Opposite] };
    let reports: Vec<SignReport> = signs
        .par_iter()
        .map(|&sign| {
            let opts = FitOptions { sign, ..base };
            let (pooled, per_trial) = rayon::join(
                || fit_trials(&refs, &opts),
                || refs.par_iter().map(|t| fit_trials(&[*t], &opts)).collect::<Vec<_>>(),
            );
            let col = |f: fn(&Fit) -> f64| summarise(&per_trial.iter().map(f).collect::<Vec<_>>());
            SignReport {
                sign: sign_name(sign),
                k: col(|f| f.params.k),
                d: col(|f| f.params.d),
                alpha: col(|f| f.params.alpha),
                pooled,
                per_trial,
            }
        })
        .collect();
    let best = reports.iter().enumerate().min_by(|x, y| x.1.pooled.rms_rad.total_cmp(&y.1.pooled.rms_rad)).unwrap().0;
    let sign = signs[best];
    let opts = FitOptions { sign, ..base };
    let rep = &reports[best];
    // The authors' bound: fits to the two halves of every trial.
    let halves: Vec<Trial> = trials
        .iter()
        .flat_map(|t| {
            let (x, y) = t.halves();
            [x, y]
        })
        .collect();
    let half_fits: Vec<Fit> = halves.par_iter().map(|t| fit_trials(&[t], &opts)).collect();
    let hs = |f: fn(&Fit) -> f64| summarise(&half_fits.iter().map(f).collect::<Vec<_>>());
    let (hk, hd, ha) = (hs(|f| f.params.k), hs(|f| f.params.d), hs(|f| f.params.alpha));
    let loo: Option<Vec<f64>> = (a.leave_one_out && trials.len() > 1).then(|| {
        (0..trials.len())
            .into_par_iter()
            .map(|i| {
                let others: Vec<&Trial> = refs.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, t)| *t).collect();
                let f = fit_trials(&others, &opts);
                fit_percent(&trials[i].theta, &simulate_theta(&trials[i], &f.params, &opts))
            })
            .collect()
    });
    let elapsed = started.elapsed().as_secs_f64();

    let p = rep.pooled.params;
    let (bk, bd, ba, kind_b) = match a.bounds {
        BoundsArg::HalfWidth => {
            (rep.k.half_width_95, rep.d.half_width_95, rep.alpha.half_width_95, BoundKind::HalfWidth95)
        }
        BoundsArg::Authors => (hk.authors_delta, hd.authors_delta, ha.authors_delta, BoundKind::AuthorsMeanMinusCi),
    };
    let model = Model {
        identified: Identified {
            k: p.k,
            d: p.d,
            alpha: p.alpha,
            k_bound: bk,
            d_bound: bd,
            alpha_bound: ba,
            bound_kind: kind_b,
        },
        offset: OffsetModel {
            triangle: if kind == ModelKind::Pcc { Triangle::Pcc } else { Triangle::Authors },
            sign,
            ..OffsetModel::default()
        },
        ..Model::default()
    };
    model.validate().context("identified model")?;
    let mut header = format!(
        "# Identified by `softsmart identify` from {} trials ({} model, offset sign {}), {elapsed:.2} s.\n\
         # Nominal k, d, alpha: the pooled fit (one parameter set for all trials), fit {:.1} % overall.\n\
         # Bounds: {}.\n\
         # Per-trial means: k {:.4} d {:.4} alpha {:.4}; 95 % half-widths {:.4} {:.4} {:.4}; authors' Delta {:.4} {:.4} {:.4}.\n",
        trials.len(),
        if kind == ModelKind::Pcc { "PCC" } else { "extended" },
        rep.sign,
        rep.pooled.fit_percent.iter().sum::<f64>() / rep.pooled.fit_percent.len() as f64,
        if a.bounds == BoundsArg::HalfWidth {
            "95 % confidence half-width of the per-trial values (Student t)"
        } else {
            "the authors' mean - 1.96 sd/sqrt(n) over half-trial fits"
        },
        rep.k.mean,
        rep.d.mean,
        rep.alpha.mean,
        rep.k.half_width_95,
        rep.d.half_width_95,
        rep.alpha.half_width_95,
        hk.authors_delta,
        hd.authors_delta,
        ha.authors_delta,
    );
    for (i, t) in a.trials.iter().enumerate() {
        header.push_str(&format!("# {}: fit {:.1} %\n", t.display(), rep.per_trial[i].fit_percent[0]));
    }
    let text = format!("{header}\n{}", toml::to_string(&model)?);
    let parent =
        a.out.parent().filter(|p| !p.as_os_str().is_empty()).map(|p| p.to_path_buf()).unwrap_or_else(|| ".".into());
    std::fs::create_dir_all(&parent)?;
    let tmp = parent.join(format!(
        ".{}.tmp-{}",
        a.out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        std::process::id()
    ));
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("cannot write {}", a.out.display()))?;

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
        let v = serde_json::json!({
            "preferred_sign": rep.sign, "signs": reports, "half_trial": { "k": hk, "d": hd, "alpha": ha },
            "leave_one_out_fit_percent": loo, "seconds": elapsed, "model_file": a.out,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for r in &reports {
        println!(
            "offset sign {}: pooled k {:.4} d {:.4} alpha {:.4}, rms {:.4} rad, condition number {:.3e}, {:?}",
            r.sign,
            r.pooled.params.k,
            r.pooled.params.d,
            r.pooled.params.alpha,
            r.pooled.rms_rad,
            r.pooled.condition_number,
            r.pooled.status
        );
    }
    println!("preferred: {} (lower pooled output error)\n", rep.sign);
    println!("{:<40} {:>8} {:>8} {:>8} {:>8} {:>10} {:>8}", "trial", "k", "d", "alpha", "fit %", "cond", "LOO %");
    for (i, f) in rep.per_trial.iter().enumerate() {
        let name: String =
            a.trials[i].display().to_string().chars().rev().take(40).collect::<Vec<_>>().into_iter().rev().collect();
        let l = loo.as_ref().map_or("-".into(), |v| format!("{:.1}", v[i]));
        println!(
            "{name:<40} {:>8.4} {:>8.4} {:>8.4} {:>8.1} {:>10.2e} {:>8}",
            f.params.k, f.params.d, f.params.alpha, f.fit_percent[0], f.condition_number, l
        );
    }
    let line = |n: &str, s: &Summary, h: &Summary| {
        println!(
            "{n:<6} mean {:.4} sd {:.4} 95% half-width {:.4} | authors' Delta (2N half-trial fits) {:.4}",
            s.mean, s.sd, s.half_width_95, h.authors_delta
        )
    };
    line("k", &rep.k, &hk);
    line("d", &rep.d, &hd);
    line("alpha", &rep.alpha, &ha);
    let c = rep.pooled.correlations;
    println!(
        "pooled correlations (log k, log d, log alpha): k-d {:.3}, k-alpha {:.3}, d-alpha {:.3}",
        c[0][1], c[0][2], c[1][2]
    );
    println!("model written to {} in {elapsed:.2} s", a.out.display());
    Ok(())
}
