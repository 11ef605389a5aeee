//! `softsmart`: the command-line tool of the softsmart toolkit.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// Model-based control of pneumatic fabric soft robots (SMART, Qiao, Nguyen & Zhang 2022).
#[derive(Parser)]
#[command(name = "softsmart", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate the actuator model (SPEC §1–3) at one state.
    Model(cmd::model::Args),
    /// Run a controller over a recorded closed-loop log and compare it with what was logged.
    Replay(cmd::replay::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(a) => cmd::model::run(a),
        Command::Replay(a) => cmd::replay::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
