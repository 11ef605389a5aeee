//! The identification protocol (SPEC §2, §8): fit a model class pooled under both offset sign conventions; prefer
//! the convention with the lower pooled output error; under it fit per trial and per half-trial (each from the
//! pooled fit); optionally, for every class, fit every trial left out by the pooled fit of the others and report
//! the classes side by side (leave-one-out fit, parameter count, AIC, BIC); and turn the result into a [`Model`]
//! with bounds.

use rayon::prelude::*;
use serde::Serialize;
use softsmart_model::{BoundKind, Geometry, Identified, Model, OffsetModel, OffsetSign, Triangle};

use crate::fit::fit_percent;
use crate::{
    Fit, FitOptions, ModelClass, ModelKind, Summary, Trial, fit_trials, fit_trials_from, simulate_theta, summarise,
};

/// The class `identify` fits unless told otherwise: the one that generalises best on the nine shared trials
/// (mean leave-one-out fit, README's table of classes; `tests/shared_trials.rs` keeps it so).
pub const DEFAULT_CLASS: ModelClass = ModelClass::Hysteresis;

/// Which bounds the model file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Bounds {
    /// The 95 % confidence half-width of the per-trial values (Student t).
    HalfWidth95,
    /// The authors' Δ = mean − 1.96·σ/√n over the 2N half-trial fits (SPEC §2).
    Authors,
}

impl std::str::FromStr for Bounds {
    type Err = String;
    /// `half-width` or `authors`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "half-width" => Ok(Self::HalfWidth95),
            "authors" => Ok(Self::Authors),
            other => Err(format!("{other:?}: expected half-width or authors")),
        }
    }
}

/// Settings of the protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolOptions {
    /// Model structure.
    pub model: ModelKind,
    /// Which bounds go into the model.
    pub bounds: Bounds,
    /// For every class, fit every trial left out by the pooled fit of the others.
    pub leave_one_out: bool,
    /// The model class.
    pub class: ModelClass,
    /// The robot's geometry (mass, length, triangle, width, g), which M, M′ and G of eq. 4 take and the model file
    /// keeps; the authors' robot by default.
    pub geometry: Geometry,
}

impl Default for ProtocolOptions {
    fn default() -> Self {
        Self {
            model: ModelKind::Extended,
            bounds: Bounds::HalfWidth95,
            leave_one_out: false,
            class: DEFAULT_CLASS,
            geometry: Geometry::default(),
        }
    }
}

/// One convention's pooled fit.
#[derive(Debug, Clone, Serialize)]
pub struct SignFit {
    /// The convention, in words.
    pub sign: &'static str,
    /// One parameter set for all trials.
    pub pooled: Fit,
}

/// One model class on the trials, for the table of classes (`--leave-one-out`).
#[derive(Debug, Clone, Serialize)]
pub struct ClassReport {
    /// Its name.
    pub model_class: &'static str,
    /// Fitted parameters.
    pub parameters: usize,
    /// The pooled fit over all trials.
    pub pooled: Fit,
    /// Fit % of each trial simulated with the pooled fit of the others.
    pub leave_one_out_fit_percent: Vec<f64>,
    /// Their mean (%).
    pub leave_one_out_mean_percent: f64,
    /// Akaike's criterion of the pooled fit, n·ln(RSS/n) + 2p (Gaussian residuals; lower is better).
    pub aic: f64,
    /// The Bayesian criterion, n·ln(RSS/n) + p·ln n.
    pub bic: f64,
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
    /// The model class fitted.
    pub model_class: &'static str,
    /// The preferred convention's name.
    pub preferred_sign: &'static str,
    /// The preferred convention.
    #[serde(skip)]
    pub sign: OffsetSign,
    /// Both conventions' pooled fits (one for PCC).
    pub signs: Vec<SignFit>,
    /// The preferred convention's fits: pooled, per trial, and their statistics.
    pub report: SignReport,
    /// The half-trial statistics under the preferred convention, when the authors' bounds or the leave-one-out
    /// report were asked (2N more fits, a quarter of the protocol's time).
    pub half_trial: Option<HalfTrial>,
    /// Fit % of each trial simulated with the pooled fit of the others, for the class fitted, when asked.
    pub leave_one_out_fit_percent: Option<Vec<f64>>,
    /// Every class side by side, when the leave-one-out fits were asked.
    pub classes: Option<Vec<ClassReport>>,
    /// The model: pooled k, d, α as nominal values, the chosen bounds, the preferred convention.
    #[serde(skip)]
    pub model: Model,
    /// The fit options of the preferred convention (to simulate with it).
    #[serde(skip)]
    pub fit_options: FitOptions,
    /// What the model file holds that a lab should know before using it ([`bound_warnings`]); the CLI prints
    /// them on stderr and the model file's header repeats them.
    pub warnings: Vec<String>,
}

/// A bound of zero: the trials gave the same fit of that parameter (copies of one trial, or one trial under two
/// names), so its spread says nothing of the robot's, and the study's box of plants (`--plants bounds`), which
/// draws within nominal ± bound, refuses it. One warning for each such parameter, naming it.
pub fn bound_warnings(identified: &Identified, n_trials: usize) -> Vec<String> {
    [("k", identified.k_bound), ("d", identified.d_bound), ("alpha", identified.alpha_bound)]
        .iter()
        .filter(|(_, b)| *b == 0.0)
        .map(|(name, _)| {
            format!(
                "the bound of {name} is 0: the {n_trials} trials gave the same {name} (are they copies of one trial?); \
                 `study detection` draws plants within nominal +- bound and refuses a bound of 0: identify from \
                 distinct trials"
            )
        })
        .collect()
}

impl Identification {
    /// The preferred convention's fits.
    pub fn report(&self) -> &SignReport {
        &self.report
    }
}

/// The convention in words.
pub fn sign_name(s: OffsetSign) -> &'static str {
    match s {
        OffsetSign::Signed => "signed (r_s = sign(theta) r)",
        OffsetSign::Opposite => "opposite (r_s = -sign(theta) r)",
    }
}

/// The options of a per-trial (or half-trial) fit from the pooled one: k, d, α free, the class's terms held at the
/// pooled fit's. The model file's bounds are the spread of k, d, α around that one set of terms, as the study and
/// the robustness bounds (SPEC §8) use them. Freed per trial, the hysteresis class's set trades against the common
/// scale of k, d, α (per-trial condition numbers up to 2·10⁴ on the shared trials, k from 0.15 to 7.6 around a
/// pooled 0.15), which no band around the pooled value describes.
fn holding_terms(opts: &FitOptions) -> FitOptions {
    FitOptions { class: ModelClass::Constant, ..*opts }
}

/// The per-trial fits under the preferred convention, each from the pooled fit.
fn sign_report(refs: &[&Trial], opts: &FitOptions, pooled: Fit) -> SignReport {
    let from = pooled.params;
    let held = holding_terms(opts);
    let per_trial: Vec<Fit> = refs.par_iter().map(|t| fit_trials_from(&[*t], &held, Some(from))).collect();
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

/// Fit % of each trial simulated with the pooled fit of the others (each from `from`, the pooled fit of all).
pub fn leave_one_out(trials: &[&Trial], opts: &FitOptions, from: Option<crate::Params>) -> Vec<f64> {
    (0..trials.len())
        .into_par_iter()
        .map(|i| {
            let others: Vec<&Trial> = trials.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, t)| *t).collect();
            let f = fit_trials_from(&others, opts, from);
            fit_percent(&trials[i].theta, &simulate_theta(trials[i], &f.params, opts))
        })
        .collect()
}

/// One class on `trials`: the pooled fit (given, or fitted from the better of its own start and `constant`, the
/// constant class's pooled fit with the class's terms neutral, so that a class containing the constant one never
/// fits worse than it), the leave-one-out fits, AIC and BIC.
pub fn class_report(trials: &[&Trial], opts: &FitOptions, pooled: Option<Fit>, constant: Option<&Fit>) -> ClassReport {
    let pooled = pooled.unwrap_or_else(|| {
        let own = fit_trials(trials, opts);
        match constant {
            Some(c) if opts.class != ModelClass::Constant => {
                let from = fit_trials_from(trials, opts, Some(crate::fit::neutral(opts.class, c.params)));
                if from.rss < own.rss { from } else { own }
            }
            _ => own,
        }
    });
    let loo = leave_one_out(trials, opts, Some(pooled.params));
    let n = pooled.rows.max(1) as f64;
    let k = opts.class.parameter_count() as f64;
    let ll = n * (pooled.rss / n).ln();
    ClassReport {
        model_class: opts.class.name(),
        parameters: opts.class.parameter_count(),
        leave_one_out_mean_percent: loo.iter().sum::<f64>() / loo.len().max(1) as f64,
        leave_one_out_fit_percent: loo,
        aic: ll + 2.0 * k,
        bic: ll + k * n.ln(),
        pooled,
    }
}

/// A convention's per-trial report and, when asked, its half-trial fits.
type Details = (SignReport, Option<Vec<Fit>>);

/// Runs the protocol on `trials` (at least one).
pub fn identify(trials: &[Trial], p: &ProtocolOptions) -> Result<Identification, crate::IdentError> {
    if trials.is_empty() {
        return Err(crate::IdentError::NoTrials);
    }
    // The half-width needs the spread of two trials (Student t with n − 1 degrees of freedom); the authors' Δ
    // is taken over the 2N half-trials, so one trial gives two.
    if trials.len() < 2 && p.bounds == Bounds::HalfWidth95 {
        let message =
            "one trial: the bounds (the 95 % half-width of the per-trial values) need the spread of at least \
                       two (give two or more trials, or --bounds authors for the spread of its two halves)"
                .to_string();
        return Err(crate::IdentError::Trial { file: trials[0].file.clone(), message });
    }
    let refs: Vec<&Trial> = trials.iter().collect();
    let base = FitOptions { model: p.model, class: p.class, geometry: p.geometry, ..FitOptions::default() };
    let signs: Vec<OffsetSign> = if p.model == ModelKind::Pcc {
        vec![OffsetSign::Signed]
    } else {
        vec![OffsetSign::Signed, OffsetSign::Opposite]
    };
    let want_halves = p.bounds == Bounds::Authors || p.leave_one_out;
    let halves: Vec<Trial> = if want_halves {
        trials
            .iter()
            .flat_map(|t| {
                let (x, y) = t.halves();
                [x, y]
            })
            .collect()
    } else {
        Vec::new()
    };
    // The per-trial (and half-trial) fits under a convention, from its pooled fit.
    let details = |opts: &FitOptions, pooled: Fit| {
        let (from, held) = (pooled.params, holding_terms(opts));
        rayon::join(
            || sign_report(&refs, opts, pooled),
            || want_halves.then(|| halves.par_iter().map(|t| fit_trials_from(&[t], &held, Some(from))).collect()),
        )
    };
    // The first convention's details start as soon as its pooled fit is done, beside the other's pooled fit (the
    // signed convention, which the shared trials prefer, finishes first); the other's are fitted only if it wins.
    let first = FitOptions { sign: signs[0], ..base };
    let ((first_pooled, first_details), others): ((Fit, Details), Vec<Fit>) = rayon::join(
        || {
            let pooled = fit_trials(&refs, &first);
            (pooled.clone(), details(&first, pooled))
        },
        || signs[1..].par_iter().map(|&sign| fit_trials(&refs, &FitOptions { sign, ..base })).collect(),
    );
    let pooled: Vec<Fit> = std::iter::once(first_pooled).chain(others).collect();
    let preferred = (0..pooled.len())
        .min_by(|&x, &y| pooled[x].rms_rad.total_cmp(&pooled[y].rms_rad))
        .expect("at least one convention");
    let sign = signs[preferred];
    let opts = FitOptions { sign, ..base };
    let sign_fits: Vec<SignFit> =
        signs.iter().zip(&pooled).map(|(&s, f)| SignFit { sign: sign_name(s), pooled: f.clone() }).collect();
    let (report, half_fits) = if preferred == 0 { first_details } else { details(&opts, pooled[preferred].clone()) };
    let half_trial = half_fits.map(|half_fits: Vec<Fit>| {
        let hs = |f: fn(&Fit) -> f64| summarise(&half_fits.iter().map(f).collect::<Vec<_>>());
        HalfTrial { k: hs(|f| f.params.k), d: hs(|f| f.params.d), alpha: hs(|f| f.params.alpha) }
    });
    let classes = (p.leave_one_out && trials.len() > 1).then(|| {
        let given = |class: ModelClass| (class == p.class).then(|| report.pooled.clone());
        let o = FitOptions { class: ModelClass::Constant, ..opts };
        let constant = class_report(&refs, &o, given(ModelClass::Constant), None);
        let mut all = vec![constant.clone()];
        for &class in &ModelClass::ALL[1..] {
            all.push(class_report(&refs, &FitOptions { class, ..opts }, given(class), Some(&constant.pooled)));
        }
        all
    });
    let loo = classes
        .as_ref()
        .and_then(|c| c.iter().find(|r| r.model_class == p.class.name()))
        .map(|r| r.leave_one_out_fit_percent.clone());
    let rep = &report;
    let pooled = rep.pooled.params;
    let (k_bound, d_bound, alpha_bound, bound_kind) = match p.bounds {
        Bounds::HalfWidth95 => {
            (rep.k.half_width_95, rep.d.half_width_95, rep.alpha.half_width_95, BoundKind::HalfWidth95)
        }
        Bounds::Authors => {
            let h = half_trial.as_ref().expect("fitted for the authors' bounds");
            for (name, x) in [("k", h.k), ("d", h.d), ("alpha", h.alpha)] {
                if x.authors_delta.is_nan() || x.authors_delta < 0.0 {
                    return Err(crate::IdentError::AuthorsBound {
                        parameter: name,
                        delta: x.authors_delta,
                        summary: x,
                    });
                }
            }
            (h.k.authors_delta, h.d.authors_delta, h.alpha.authors_delta, BoundKind::AuthorsMeanMinusCi)
        }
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
            // The per-trial fits themselves (the class's terms held at the pooled fit's, as for the bounds).
            trial_spread: softsmart_model::TrialSpread::of(
                &rep.per_trial.iter().map(|f| [f.params.k, f.params.d, f.params.alpha]).collect::<Vec<_>>(),
            ),
        },
        offset: OffsetModel {
            triangle: if p.model == ModelKind::Pcc { Triangle::Pcc } else { Triangle::Authors },
            sign,
            ..OffsetModel::default()
        },
        terms: pooled.terms,
        geometry: p.geometry,
    };
    model.validate().map_err(crate::IdentError::Model)?;
    let warnings = bound_warnings(&model.identified, trials.len());
    Ok(Identification {
        model_class: p.class.name(),
        preferred_sign: sign_name(sign),
        sign,
        signs: sign_fits,
        report,
        half_trial,
        leave_one_out_fit_percent: loo,
        classes,
        model,
        fit_options: opts,
        warnings,
    })
}

impl Identification {
    /// The model file: a header of comments saying how it was made (trials, model, sign, bounds, per-trial
    /// means and fits), then the [`Model`] as TOML.
    pub fn model_file_text(&self, trials: &[&str], options: &ProtocolOptions, seconds: f64) -> String {
        let rep = self.report();
        let fit = rep.pooled.fit_percent.iter().sum::<f64>() / rep.pooled.fit_percent.len().max(1) as f64;
        let mut s = format!(
            "# Identified by `softsmart identify` from {} trials ({} model, class {}, offset sign {}), {seconds:.2} s.\n\
             # Nominal k, d, alpha: the pooled fit (one parameter set for all trials), fit {fit:.1} % overall.\n\
             # Bounds: {}{}.\n\
             # Per-trial means: k {:.4} d {:.4} alpha {:.4}; 95 % half-widths {:.4} {:.4} {:.4}{}.\n",
            trials.len(),
            if options.model == ModelKind::Pcc { "PCC" } else { "extended" },
            self.model_class,
            rep.sign,
            match options.bounds {
                Bounds::HalfWidth95 => "95 % confidence half-width of the per-trial values (Student t)",
                Bounds::Authors => "the authors' mean - 1.96 sd/sqrt(n) over half-trial fits",
            },
            if self.fit_options.class == ModelClass::Constant {
                ""
            } else {
                "; each trial's fit frees k, d, alpha and holds the class's terms at the pooled fit's"
            },
            rep.k.mean,
            rep.d.mean,
            rep.alpha.mean,
            rep.k.half_width_95,
            rep.d.half_width_95,
            rep.alpha.half_width_95,
            self.half_trial.as_ref().map_or(String::new(), |h| format!(
                "; authors' Delta {:.4} {:.4} {:.4}",
                h.k.authors_delta, h.d.authors_delta, h.alpha.authors_delta
            )),
        );
        if self.model.identified.trial_spread.is_some() {
            s.push_str(
                "# Trial spread: the mean and covariance of ln k, ln d, ln alpha over the per-trial fits, what `study \
                 --plants trials` draws plants from and what SMART's `change` detector discounts with `discount = \
                 \"trials\"`.\n",
            );
        }
        for (name, f) in trials.iter().zip(&rep.per_trial) {
            s.push_str(&format!("# {name}: fit {:.1} %\n", f.fit_percent[0]));
        }
        for w in &self.warnings {
            s.push_str(&format!("# Warning: {w}.\n"));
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
        let _ = writeln!(s, "preferred: {} (lower pooled output error)", rep.sign);
        let t = rep.pooled.params.terms;
        let _ = writeln!(
            s,
            "model class {}: k3 {:.4} a_theta {:.4} d_fast {:.4} v_knee {:.4} k_h {:.4} play {:.4} input_lag {:.4}\n",
            self.model_class, t.k3, t.alpha_theta, t.d_fast, t.v_knee, t.k_h, t.play, t.input_lag
        );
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
        let h = self.half_trial.as_ref();
        for (n, x, y) in [
            ("k", &rep.k, h.map(|h| h.k.authors_delta)),
            ("d", &rep.d, h.map(|h| h.d.authors_delta)),
            ("alpha", &rep.alpha, h.map(|h| h.alpha.authors_delta)),
        ] {
            let delta = y.map_or(String::new(), |y| format!(" | authors' Delta (2N half-trial fits) {y:.4}"));
            let _ =
                writeln!(s, "{n:<6} mean {:.4} sd {:.4} 95% half-width {:.4}{delta}", x.mean, x.sd, x.half_width_95);
        }
        let c = &rep.pooled.correlations;
        let _ = writeln!(
            s,
            "pooled correlations (log k, log d, log alpha): k-d {:.3}, k-alpha {:.3}, d-alpha {:.3}",
            c[0][1], c[0][2], c[1][2]
        );
        // The trials' spread the model file carries, and what of it the other two parameters leave: what the
        // `change` detector's `discount = "trials"` takes (2 sd, `softsmart_control::detector::Discounts`).
        if let Some(t) = &self.model.identified.trial_spread {
            let sd = |i: usize| format!("{:.3}", t.log_cov[i][i].sqrt());
            let _ = write!(s, "trials' spread (sd of log k, log d, log alpha): {} {} {}", sd(0), sd(1), sd(2));
            if let (Ok(k), Ok(d), Ok(a)) = (t.conditional_log_sd(0), t.conditional_log_sd(1), t.conditional_log_sd(2)) {
                let _ = write!(s, "; given the other two {k:.3} {d:.3} {a:.3}");
            }
            let _ = writeln!(s);
        }
        if let Some(classes) = &self.classes {
            let _ = writeln!(
                s,
                "\n{:<16} {:>6} {:>10} {:>8} {:>12} {:>12} {:>10}  leave-one-out fit % per trial",
                "model class", "params", "pooled rms", "LOO %", "AIC", "BIC", "cond"
            );
            for c in classes {
                let per: Vec<String> = c.leave_one_out_fit_percent.iter().map(|v| format!("{v:.1}")).collect();
                let _ = writeln!(
                    s,
                    "{:<16} {:>6} {:>10.4} {:>8.1} {:>12.0} {:>12.0} {:>10.1}  {}",
                    c.model_class,
                    c.parameters,
                    c.pooled.rms_rad,
                    c.leave_one_out_mean_percent,
                    c.aic,
                    c.bic,
                    c.pooled.condition_number,
                    per.join(" ")
                );
            }
        }
        s
    }
}
