//! The identification crate's one error type.

/// What can go wrong identifying or validating a model.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentError {
    /// A trial is too short or degenerate to fit.
    #[error("{file}: {message}")]
    Trial {
        /// The trial's file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// No trials given.
    #[error("no trials to identify from")]
    NoTrials,
    /// No log of a closed-loop run among those the plant is fitted to.
    #[error(
        "no log of a closed-loop run among the {logs} given: the damping at speed is fitted to closed-loop runs (an \
         authors' log of the 32-column layout, or a rig log of a closed-loop scenario); expected at least one"
    )]
    NoClosedLoop {
        /// Logs given.
        logs: usize,
    },
    /// The identified values do not make a valid model (e.g. a fit ran to a bound).
    #[error("identified model: {0}")]
    Model(softsmart_model::ModelError),
    /// The authors' Δ = mean − 1.96·σ/√n of a parameter is negative: its half-trial fits spread too widely for it.
    #[error(
        "the authors' bound of {parameter}, Δ = mean − 1.96·sd/√n over {n} half-trial fits = {delta:.4} \
         (mean {mean:.4}, sd {sd:.4}), is negative: expected Δ >= 0; the half-trials spread too widely for it (give \
         more trials, or --bounds half-width)",
        n = summary.n, mean = summary.mean, sd = summary.sd
    )]
    AuthorsBound {
        /// k, d or alpha.
        parameter: &'static str,
        /// Its Δ.
        delta: f64,
        /// Its half-trial summary.
        summary: crate::Summary,
    },
    /// A closed-loop log could not be simulated.
    #[error("{0}")]
    Simulation(String),
    /// A log could not be read.
    #[error(transparent)]
    Data(#[from] softsmart_data::DataError),
    /// A k-fold split that cannot be made.
    #[error("--k-fold {folds}: expected at least 2 folds and no more than the closed-loop logs given ({logs})")]
    Folds {
        /// Folds asked for.
        folds: usize,
        /// Logs given.
        logs: usize,
    },
}
