//! `softsmart rig controller|pressure|virtual|demo`: parses the arguments and prints; the processes, their
//! configuration and the demo are `softsmart_rig::runtime`'s.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Subcommand;
use softsmart_rig::runtime::{self, RigConfig};

#[derive(Subcommand)]
pub enum RigCommand {
    /// The high-level loop: poses in, the control task's step, commands out (100 Hz).
    Controller(NodeArgs),
    /// The low-level loop: commands in, regulators driven (virtual or hardware backend), pressures back (100 Hz).
    Pressure(NodeArgs),
    /// The simulator's plant, regulators and capture behind the protocol.
    Virtual(NodeArgs),
    /// Runs the three processes on loopback (or in one process on a simulated clock), prints metrics and timing.
    Demo(DemoArgs),
}

#[derive(clap::Args)]
pub struct NodeArgs {
    /// A RigConfig TOML file (the flags below are ignored when given).
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    scenario: Option<PathBuf>,
    #[arg(long, default_value_t = 47100)]
    base_port: u16,
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    #[arg(long)]
    key_hex: Option<String>,
    #[arg(long)]
    log: Option<PathBuf>,
    #[arg(long)]
    mcap: Option<PathBuf>,
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Pressure node: `virtual` (the virtual rig over UDP) or `hardware` (Linux I2C, feature `hardware`).
    #[arg(long, default_value = "virtual")]
    backend: String,
    /// Pressure node, hardware backend: the I2C bus.
    #[arg(long, default_value = "/dev/i2c-1")]
    i2c: String,
    /// SMART's settings (TOML) over the scenario's `[settings]` (a study's settings.toml): give every node the same.
    #[arg(long)]
    settings: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Scenario (default: scenarios/stiff-smart.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Run time (s).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Run the three nodes in this process on a simulated clock (no sleeping) over memory links.
    #[arg(long)]
    simulated_clock: bool,
    /// With --simulated-clock: the scenario's trial (0-based; its noise seed, as `simulate --trial`) [default: 0].
    #[arg(long, requires = "simulated_clock")]
    trial: Option<u32>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// SMART's settings (TOML) over the scenario's `[settings]`, given to every node.
    #[arg(long)]
    settings: Option<PathBuf>,
}

fn config(a: &NodeArgs) -> Result<RigConfig> {
    Ok(match &a.config {
        Some(p) => RigConfig::load(p)?,
        None => {
            let (k, l, m, s) = (a.key_hex.clone(), a.log.clone(), a.mcap.clone(), a.stats.clone());
            RigConfig::from_flags(a.scenario.clone(), a.base_port, a.seconds, k, l, m, s, a.settings.clone())
                .map_err(|e| anyhow::anyhow!("--{}", e.to_string().replace('_', "-")))?
        }
    })
}

fn warn(node: &str, w: &[String]) -> Result<()> {
    w.iter().for_each(|x| eprintln!("warning: {node}: {x}"));
    Ok(())
}

pub fn run(cmd: RigCommand) -> Result<()> {
    match cmd {
        RigCommand::Demo(a) => demo(a),
        RigCommand::Controller(a) => warn("controller", &runtime::run_controller(&config(&a)?)?.warnings),
        RigCommand::Pressure(a) if a.backend == "hardware" => pressure_hardware(&a),
        RigCommand::Pressure(a) if a.backend != "virtual" => {
            bail!("--backend {}: expected `virtual` or `hardware`", a.backend)
        }
        RigCommand::Pressure(a) => {
            let c = config(&a)?;
            // Half a second longer than the controller, so that it sees the controller stop.
            let (s, _) = runtime::run_pressure(&c, runtime::virtual_backend(&c)?, c.seconds + 0.5)?;
            warn("pressure node", &s.warnings)
        }
        RigCommand::Virtual(a) => Ok(runtime::run_virtual(&config(&a)?).map(drop)?),
    }
}

fn demo(a: DemoArgs) -> Result<()> {
    let (scenario, settings) = (a.scenario.unwrap_or_else(runtime::default_scenario), a.settings.as_deref());
    let out = match a.simulated_clock {
        true => runtime::demo_simulated(&scenario, a.seconds, a.trial.unwrap_or(0), None, settings)?,
        false => runtime::demo(&std::env::current_exe()?, &scenario, a.seconds, settings)?,
    };
    print!("{}", if a.json { serde_json::to_string_pretty(&out)? + "\n" } else { runtime::demo_text(&out, a.seconds) });
    Ok(())
}

#[cfg(not(feature = "hardware"))]
fn pressure_hardware(_a: &NodeArgs) -> Result<()> {
    bail!("this binary was built without the hardware backend: rebuild with `--features hardware` (README: Pi build)")
}

#[cfg(feature = "hardware")]
fn pressure_hardware(a: &NodeArgs) -> Result<()> {
    use softsmart_rig::hw::{ChamberCalibration, HardwareBackend, open_linux_bus};
    let c = config(a)?;
    let bus = open_linux_bus(&a.i2c).map_err(|e| anyhow::anyhow!(e))?;
    let chambers =
        [0u8, 1, 2].map(|i| ChamberCalibration { mux_channel: i, adc_channel: i, ..ChamberCalibration::default() });
    let backend = HardwareBackend::new(bus, softsmart_rig::hw::LinuxDelay {}, chambers)?;
    let (s, node) = runtime::run_pressure(&c, backend, c.seconds)?;
    warn("pressure node", &s.warnings)?;
    if let Some(e) = &node.backend.last_error {
        eprintln!("warning: pressure node: last hardware error: {e}");
    }
    Ok(())
}
