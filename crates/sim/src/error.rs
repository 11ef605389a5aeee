//! The simulator's one error type.

use softsmart_control::ControlError;

/// What can go wrong building or running a simulation.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter is outside its valid range.
    #[error("`{field}` = {value:?} is invalid: expected {expected}")]
    InvalidParameter {
        /// Dotted path of the field.
        field: String,
        /// The value given.
        value: f64,
        /// What a valid value looks like, with its unit.
        expected: &'static str,
    },
    /// A scenario's `[settings]` are invalid.
    #[error("settings: {0}")]
    Settings(ControlError),
    /// The plant's model is invalid.
    #[error("plant.model: {0}")]
    PlantModel(softsmart_model::ModelError),
    /// A scenario file could not be read or parsed.
    #[error("{file}: {message}")]
    Scenario {
        /// The file.
        file: String,
        /// What is wrong (with line and field where the parser knows them).
        message: String,
    },
    /// The controller refused a step.
    #[error("controller at t = {t} s: {error}")]
    Controller {
        /// Simulation time (s).
        t: f64,
        /// Why (not `source`: the message holds it, and an error chain would print it twice).
        error: ControlError,
    },
    /// A step above the error control's tolerance at its shortest step: the plant cannot be integrated there to
    /// the tolerance (a contact stiffer than the shortest step resolves).
    #[error(
        "simulation unresolved at t = {t} s: the integration step's local error is {norm:.3} times its tolerance \
         (1e-7 rad, 1e-4 rad/s) at its shortest step ({min_step_us} µs), at theta = {theta} rad; expected a plant the \
         error control resolves (an obstacle far stiffer than 10^7 N/m is not: its contact is shorter than the \
         shortest step)"
    )]
    Unresolved {
        /// Time (s).
        t: f64,
        /// The local error estimate over the tolerance.
        norm: f64,
        /// The shortest step (µs).
        min_step_us: f64,
        /// θ (rad) at the step's start.
        theta: f64,
    },
    /// A log could not be read.
    #[error(transparent)]
    Log(#[from] softsmart_data::DataError),
    /// The run ended before the controller's first tick with a pose: nothing to record.
    #[error(
        "a run of {duration_s} s recorded no controller tick: control starts at the first tick after the first pose \
         arrives (capture latency {latency_s} s, control period {period_s} s); expected a longer duration"
    )]
    NoTicks {
        /// The run's duration (s).
        duration_s: f64,
        /// The capture's latency (s).
        latency_s: f64,
        /// The control period (s).
        period_s: f64,
    },
    /// The state left the finite numbers (the integrator diverged).
    #[error("simulation diverged at t = {t} s: theta = {theta} rad, theta_dot = {theta_dot} rad/s")]
    Diverged {
        /// Time (s).
        t: f64,
        /// θ (rad).
        theta: f64,
        /// θ̇ (rad/s).
        theta_dot: f64,
    },
}

pub(crate) fn check(field: &str, value: f64, ok: bool, expected: &'static str) -> Result<(), SimError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(SimError::InvalidParameter { field: field.into(), value, expected })
    }
}
