//! `softsmart`: the command-line tool of the softsmart toolkit.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod plots;

/// Model-based control of pneumatic fabric soft robots (SMART, Qiao, Nguyen & Zhang 2022).
#[derive(Parser)]
#[command(name = "softsmart", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every scenario of the paper's experiments and write the summary, the findings and the figures.
    Reproduce(cmd::reproduce::Args),
    /// Evaluate the actuator model (SPEC §1–3) at one state.
    Model(cmd::model::Args),
    /// Run a controller over a recorded closed-loop log and compare it with what was logged.
    Replay(cmd::replay::Args),
    /// Fit the regulator-and-chamber lag (fill, vent, delay) to logged commanded and measured pressure.
    FitRegulator(cmd::fit_regulator::Args),
    /// Identify k, d, alpha from excitation trials (output-error grey-box fit, Levenberg-Marquardt).
    Identify(cmd::identify::Args),
    /// Metrics (NCAP, MPO, …) of real logs or of our traces, next to the paper's table.
    Metrics(cmd::metrics::Args),
    /// Validate a model file on excitation trials: fit %, RMSE, forward-kinematics error vs PCC.
    Validate(cmd::validate::Args),
    /// The real-time rig: controller, pressure node and virtual rig on loopback.
    #[command(subcommand)]
    Rig(cmd::rig::RigCommand),
    /// Simulate one trial of a scenario: trace.csv, metrics.json and plots.
    Simulate(cmd::simulate::Args),
    /// Simulate logged closed-loop experiments as they were run and compare with the logs.
    ValidateSim(cmd::validate_sim::Args),
    /// The Monte-Carlo contact-detection study, its shards and their merge.
    #[command(subcommand)]
    Study(cmd::study::StudyCommand),
    /// Tune SMART's gains and threshold on the study's trials (Nelder–Mead), compared on held-out trials.
    Tune(cmd::study::TuneArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(a) => cmd::model::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Rig(a) => cmd::rig::run(a),
        Command::Identify(a) => cmd::identify::run(a),
        Command::Metrics(a) => cmd::metrics::run(a),
        Command::Validate(a) => cmd::validate::run(a),
        Command::FitRegulator(a) => cmd::fit_regulator::run(a),
        Command::ValidateSim(a) => cmd::validate_sim::run(a),
        Command::Study(a) => cmd::study::run_cmd(a),
        Command::Tune(a) => cmd::study::tune(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
