//! The identification protocol (SPEC §2, §8): fit k, d, α per trial, per half-trial and pooled, under both
//! offset sign conventions; prefer the convention with the lower pooled output error; optionally fit every
//! trial left out by the pooled fit of the others; and turn the result into a [`Model`] with bounds.

use rayon::prelude::*;
use serde::Serialize;
use softsmart_model::{BoundKind, Identified, Model, OffsetModel, OffsetSign, Triangle};

use crate::fit::fit_percent;
use crate::{Fit, FitOptions, ModelKind, Summary, Trial, fit_trials, simulate_theta, summarise};

/// Which bounds the model file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Bounds {
    /// The 95 % confidence half-width of the per-trial values (Student t).
    HalfWidth95,
    /// The authors' Δ = mean − 1.96·σ/√n over the 2N half-trial fits (SPEC §2).
    Authors,
}

/// Settings of the protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolOptions {
    /// Model structure.
    pub model: ModelKind,
    /// Which bounds go into the model.
    pub bounds: Bounds,
    /// Fit every trial left out by the pooled fit of the others.
    pub leave_one_out: bool,
}

impl Default for ProtocolOptions {
    fn default() -> Self {
        Self { model: ModelKind::Extended, bounds: Bounds::HalfWidth95, leave_one_out: false }
    }
}

/// The fits under one offset sign convention.
#[derive(Debug, Clone, Serialize)]
pub struct SignReport {
    /// The convention, in words.
    pub sign: &'static str,
    /// One parameter set for all trials.
    pub pooled: Fit,
    /// One fit per trial.
    pub per_trial: Vec<Fit>,
    /// k over the per-trial fits.
    pub k: Summary,
    /// d over the per-trial fits.
    pub d: Summary,
    /// α over the per-trial fits.
    pub alpha: Summary,
}

/// Statistics over the 2N half-trial fits (the authors' Δ).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct HalfTrial {
    /// k.
    pub k: Summary,
    /// d.
    pub d: Summary,
    /// α.
    pub alpha: Summary,
}

/// What the protocol found.
#[derive(Debug, Clone, Serialize)]
pub struct Identification {
    /// The preferred convention's name.
    pub preferred_sign: &'static str,
    /// The preferred convention.
    #[serde(skip)]
    pub sign: OffsetSign,
    /// Both conventions (one for PCC), the preferred one at `preferred`.
    pub signs: Vec<SignReport>,
    /// Index of the preferred convention in `signs`.
    #[serde(skip)]
    pub preferred: usize,
    /// The half-trial statistics under the preferred convention.
    pub half_trial: HalfTrial,
    /// Fit % of each trial simulated with the pooled fit of the others, when asked.
    pub leave_one_out_fit_percent: Option<Vec<f64>>,
    /// The model: pooled k, d, α as nominal values, the chosen bounds, the preferred convention.
    #[serde(skip)]
    pub model: Model,
    /// The fit options of the preferred convention (to simulate with it).
    #[serde(skip)]
    pub fit_options: FitOptions,
}

impl Identification {
    /// The preferred convention's fits.
    pub fn report(&self) -> &SignReport {
        &self.signs[self.preferred]
    }
}

/// The convention in words.
pub fn sign_name(s: OffsetSign) -> &'static str {
    match s {
        OffsetSign::Signed => "signed (r_s = sign(theta) r)",
        OffsetSign::Opposite => "opposite (r_s = -sign(theta) r)",
    }
}

fn sign_report(refs: &[&Trial], opts: &FitOptions) -> SignReport {
    let (pooled, per_trial) =
        rayon::join(|| fit_trials(refs, opts), || refs.par_iter().map(|t| fit_trials(&[*t], opts)).collect::<Vec<_>>());
    let col = |f: fn(&Fit) -> f64| summarise(&per_trial.iter().map(f).collect::<Vec<_>>());
    SignReport {
        sign: sign_name(opts.sign),
        k: col(|f| f.params.k),
        d: col(|f| f.params.d),
        alpha: col(|f| f.params.alpha),
        pooled,
        per_trial,
    }
}

/// Runs the protocol on `trials` (at least one).
pub fn identify(trials: &[Trial], p: &ProtocolOptions) -> Result<Identification, crate::IdentError> {
    if trials.is_empty() {
        return Err(crate::IdentError::NoTrials);
    }
    let refs: Vec<&Trial> = trials.iter().collect();
    let base = FitOptions { model: p.model, ..FitOptions::default() };
    let signs: Vec<OffsetSign> = if p.model == ModelKind::Pcc {
        vec![OffsetSign::Signed]
    } else {
        vec![OffsetSign::Signed, OffsetSign::Opposite]
    };
    let reports: Vec<SignReport> =
        signs.par_iter().map(|&sign| sign_report(&refs, &FitOptions { sign, ..base })).collect();
    let preferred = (0..reports.len())
        .min_by(|&x, &y| reports[x].pooled.rms_rad.total_cmp(&reports[y].pooled.rms_rad))
        .expect("at least one convention");
    let sign = signs[preferred];
    let opts = FitOptions { sign, ..base };
    let halves: Vec<Trial> = trials
        .iter()
        .flat_map(|t| {
            let (x, y) = t.halves();
            [x, y]
        })
        .collect();
    let half_fits: Vec<Fit> = halves.par_iter().map(|t| fit_trials(&[t], &opts)).collect();
    let hs = |f: fn(&Fit) -> f64| summarise(&half_fits.iter().map(f).collect::<Vec<_>>());
    let half_trial = HalfTrial { k: hs(|f| f.params.k), d: hs(|f| f.params.d), alpha: hs(|f| f.params.alpha) };
    let loo = (p.leave_one_out && trials.len() > 1).then(|| {
        (0..trials.len())
            .into_par_iter()
            .map(|i| {
                let others: Vec<&Trial> = refs.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, t)| *t).collect();
                let f = fit_trials(&others, &opts);
                fit_percent(&trials[i].theta, &simulate_theta(&trials[i], &f.params, &opts))
            })
            .collect()
    });
    let rep = &reports[preferred];
    let pooled = rep.pooled.params;
    let (k_bound, d_bound, alpha_bound, bound_kind) = match p.bounds {
        Bounds::HalfWidth95 => {
            (rep.k.half_width_95, rep.d.half_width_95, rep.alpha.half_width_95, BoundKind::HalfWidth95)
        }
        Bounds::Authors => (
            half_trial.k.authors_delta,
            half_trial.d.authors_delta,
            half_trial.alpha.authors_delta,
            BoundKind::AuthorsMeanMinusCi,
        ),
    };
    let model = Model {
        identified: Identified {
            k: pooled.k,
            d: pooled.d,
            alpha: pooled.alpha,
            k_bound,
            d_bound,
            alpha_bound,
            bound_kind,
        },
        offset: OffsetModel {
            triangle: if p.model == ModelKind::Pcc { Triangle::Pcc } else { Triangle::Authors },
            sign,
            ..OffsetModel::default()
        },
        ..Model::default()
    };
    model.validate().map_err(crate::IdentError::Model)?;
    Ok(Identification {
        preferred_sign: sign_name(sign),
        sign,
        signs: reports,
        preferred,
        half_trial,
        leave_one_out_fit_percent: loo,
        model,
        fit_options: opts,
    })
}

impl Identification {
    /// The model file: a header of comments saying how it was made (trials, model, sign, bounds, per-trial
    /// means and fits), then the [`Model`] as TOML.
    pub fn model_file_text(&self, trials: &[&str], options: &ProtocolOptions, seconds: f64) -> String {
        let rep = self.report();
        let h = &self.half_trial;
        let fit = rep.pooled.fit_percent.iter().sum::<f64>() / rep.pooled.fit_percent.len().max(1) as f64;
        let mut s = format!(
            "# Identified by `softsmart identify` from {} trials ({} model, offset sign {}), {seconds:.2} s.\n\
             # Nominal k, d, alpha: the pooled fit (one parameter set for all trials), fit {fit:.1} % overall.\n\
             # Bounds: {}.\n\
             # Per-trial means: k {:.4} d {:.4} alpha {:.4}; 95 % half-widths {:.4} {:.4} {:.4}; authors' Delta {:.4} {:.4} {:.4}.\n",
            trials.len(),
            if options.model == ModelKind::Pcc { "PCC" } else { "extended" },
            rep.sign,
            match options.bounds {
                Bounds::HalfWidth95 => "95 % confidence half-width of the per-trial values (Student t)",
                Bounds::Authors => "the authors' mean - 1.96 sd/sqrt(n) over half-trial fits",
            },
            rep.k.mean,
            rep.d.mean,
            rep.alpha.mean,
            rep.k.half_width_95,
            rep.d.half_width_95,
            rep.alpha.half_width_95,
            h.k.authors_delta,
            h.d.authors_delta,
            h.alpha.authors_delta,
        );
        for (name, f) in trials.iter().zip(&rep.per_trial) {
            s.push_str(&format!("# {name}: fit {:.1} %\n", f.fit_percent[0]));
        }
        s.push('\n');
        s.push_str(&toml::to_string(&self.model).expect("a model serialises"));
        s
    }
}

impl Identification {
    /// The report as text tables: both conventions' pooled fits, the preferred one, per trial k, d, α, fit %,
    /// condition number and leave-one-out fit %, the statistics and the pooled correlations.
    pub fn text_report(&self, trials: &[&str]) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        for r in &self.signs {
            let p = &r.pooled;
            let _ = writeln!(
                s,
                "offset sign {}: pooled k {:.4} d {:.4} alpha {:.4}, rms {:.4} rad, condition number {:.3e}, {:?}",
                r.sign, p.params.k, p.params.d, p.params.alpha, p.rms_rad, p.condition_number, p.status
            );
        }
        let rep = self.report();
        let _ = writeln!(s, "preferred: {} (lower pooled output error)\n", rep.sign);
        let _ = writeln!(
            s,
            "{:<40} {:>8} {:>8} {:>8} {:>8} {:>10} {:>8}",
            "trial", "k", "d", "alpha", "fit %", "cond", "LOO %"
        );
        for (i, f) in rep.per_trial.iter().enumerate() {
            let name = softsmart_data::metrics::tail(trials.get(i).copied().unwrap_or("?"), 40);
            let l = self.leave_one_out_fit_percent.as_ref().map_or("-".into(), |v| format!("{:.1}", v[i]));
            let p = f.params;
            let _ = writeln!(
                s,
                "{name:<40} {:>8.4} {:>8.4} {:>8.4} {:>8.1} {:>10.2e} {l:>8}",
                p.k, p.d, p.alpha, f.fit_percent[0], f.condition_number
            );
        }
        let h = &self.half_trial;
        for (n, x, y) in [("k", &rep.k, &h.k), ("d", &rep.d, &h.d), ("alpha", &rep.alpha, &h.alpha)] {
            let _ = writeln!(
                s,
                "{n:<6} mean {:.4} sd {:.4} 95% half-width {:.4} | authors' Delta (2N half-trial fits) {:.4}",
                x.mean, x.sd, x.half_width_95, y.authors_delta
            );
        }
        let c = rep.pooled.correlations;
        let _ = writeln!(
            s,
            "pooled correlations (log k, log d, log alpha): k-d {:.3}, k-alpha {:.3}, d-alpha {:.3}",
            c[0][1], c[0][2], c[1][2]
        );
        s
    }
}
