//! `softsmart rig controller|pressure|virtual|demo`: the two-loop rig and its virtual twin on loopback.

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use serde::{Deserialize, Serialize};
use softsmart_control::AnyController;
use softsmart_control::reference::Reference;
use softsmart_data::{MetricsSettings, compute_metrics, read_trace_csv};
use softsmart_rig::clock::{Clock, MonotonicClock, Periodic, Quantiles, try_realtime};
use softsmart_rig::link::UdpLink;
use softsmart_rig::nodes::{ControllerNode, PressureNode, Safety, TickLog, VirtualBackend, VirtualRig};
use softsmart_sim::LoadedScenario;

#[derive(Subcommand)]
pub enum RigCommand {
    /// The high-level loop: poses in, the controller's step, commands out (100 Hz).
    Controller(NodeArgs),
    /// The low-level loop: commands in, regulators driven (virtual backend), pressures back (100 Hz).
    Pressure(NodeArgs),
    /// The simulator's plant and regulators behind the protocol, with a 120 Hz pose stream.
    Virtual(NodeArgs),
    /// Starts the three processes on loopback, runs, stops them and prints the run's metrics and timing.
    Demo(DemoArgs),
}

/// Settings of one node (a `--config` TOML file or flags).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Scenario providing the reference, the controller settings and (for the virtual rig) the plant.
    pub scenario: PathBuf,
    /// First of six loopback UDP ports (see the README).
    pub base_port: u16,
    /// Run time (s).
    pub seconds: f64,
    /// Shared HMAC key (hex), if packets are to be authenticated.
    #[serde(default)]
    pub key_hex: Option<String>,
    /// Controller: the tick log (trace CSV, one unbuffered write per tick).
    #[serde(default)]
    pub log: Option<PathBuf>,
    /// Controller: the tick log also as MCAP.
    #[serde(default)]
    pub mcap: Option<PathBuf>,
    /// Where to write the node's statistics (JSON) at exit.
    #[serde(default)]
    pub stats: Option<PathBuf>,
    /// Controller: take poses from an OptiTrack NatNet server instead of our pose stream.
    #[serde(default)]
    pub natnet: Option<NatNetConfig>,
}

/// OptiTrack NatNet input (unicast data stream).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NatNetConfig {
    /// Streaming version, e.g. "4.1" (3.0 to 4.1).
    pub version: String,
    /// Rigid-body id of the base plate.
    pub base_id: i32,
    /// Rigid-body id of the top plate.
    pub top_id: i32,
    /// The Motive server's data address (host:port).
    pub server: SocketAddr,
    /// Local address the data stream arrives on (host:port).
    pub bind: SocketAddr,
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
}

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Scenario (default: scenarios/stiff-smart.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Run time (s).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn addr(port: u16) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, port))
}

fn key(hex: &Option<String>) -> Result<Option<Vec<u8>>> {
    let Some(h) = hex else { return Ok(None) };
    Ok(Some(softsmart_rig::wire::key_from_hex(h).map_err(|e| anyhow::anyhow!("--key-hex: {e}"))?))
}

fn config(a: &NodeArgs) -> Result<RigConfig> {
    if let Some(p) = &a.config {
        let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
        return toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()));
    }
    let scenario = a.scenario.clone().ok_or_else(|| anyhow::anyhow!("--scenario or --config is required"))?;
    Ok(RigConfig {
        scenario,
        base_port: a.base_port,
        seconds: a.seconds,
        key_hex: a.key_hex.clone(),
        log: a.log.clone(),
        mcap: a.mcap.clone(),
        stats: a.stats.clone(),
        natnet: None,
    })
}

#[derive(Serialize, Deserialize, Default)]
struct NodeStats {
    node: String,
    ticks: u64,
    overruns: u64,
    #[serde(default)]
    missed_deadlines: u64,
    period_jitter_us: Quantiles,
    dropped_packets: u64,
    warnings: Vec<String>,
    #[serde(default)]
    latency_us: Quantiles,
    #[serde(default)]
    stalled_ticks: u64,
    #[serde(default)]
    vent_ticks: u64,
}

impl NodeStats {
    /// The timing of a finished loop, with the node's drop count and warnings.
    fn of_loop(node: &str, ticks: u64, p: &Periodic, dropped_packets: u64, warnings: Vec<String>) -> Self {
        Self {
            node: node.into(),
            ticks,
            overruns: p.overruns,
            missed_deadlines: p.missed_deadlines,
            period_jitter_us: p.jitter.quantiles(),
            dropped_packets,
            warnings,
            ..Self::default()
        }
    }
}

fn write_stats(path: &Option<PathBuf>, s: &NodeStats) -> Result<()> {
    if let Some(p) = path {
        let tmp = p.with_extension("tmp");
        std::fs::write(&tmp, serde_json::to_string_pretty(s)?)?;
        std::fs::rename(&tmp, p)?;
    }
    Ok(())
}

fn run_loop(period: f64, seconds: f64, spin: f64, mut f: impl FnMut(f64)) -> (u64, Periodic) {
    let clock = MonotonicClock { spin };
    let start = clock.now() + 0.05;
    let mut p = Periodic::new(start, period);
    let mut ticks = 0;
    while clock.now() < start + seconds {
        let t = p.wait(&clock);
        f(t.woke);
        ticks += 1;
    }
    (ticks, p)
}

pub fn run(cmd: RigCommand) -> Result<()> {
    match cmd {
        RigCommand::Demo(a) => demo(a),
        RigCommand::Controller(a) => {
            let c = config(&a)?;
            let ls = LoadedScenario::load(&c.scenario)?;
            let k = key(&c.key_hex)?;
            let kind =
                ls.scenario.controller.controller().ok_or_else(|| {
                    anyhow::anyhow!("{}: an open-loop scenario has no controller", c.scenario.display())
                })?;
            let ctl = AnyController::new(kind, &ls.scenario.settings)?;
            let reference = Reference::new(ls.scenario.reference.clone().expect("closed loop has a reference"))?;
            let log = match &c.log {
                Some(p) => Some(
                    TickLog::create(p, c.mcap.as_deref())
                        .with_context(|| format!("{}: cannot create the log", p.display()))?,
                ),
                None => None,
            };
            let mut node = ControllerNode::new(ctl, reference, ls.scenario.reference_relative_to_rest, k, log);
            node.p_vent = ls.scenario.settings.limits.p_min;
            let mut mocap = match &c.natnet {
                None => UdpLink::new(addr(c.base_port), addr(c.base_port + 1))?,
                Some(n) => {
                    let (maj, min) = n
                        .version
                        .split_once('.')
                        .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)))
                        .ok_or_else(|| {
                            anyhow::anyhow!("natnet.version {:?}: expected MAJOR.MINOR, e.g. \"4.1\"", n.version)
                        })?;
                    node =
                        node.with_natnet(softsmart_rig::natnet_input::NatNetPoses::new(maj, min, n.base_id, n.top_id)?);
                    UdpLink::new(n.bind, n.server).with_context(|| format!("natnet.bind {}: cannot bind", n.bind))?
                }
            };
            let mut press = UdpLink::new(addr(c.base_port + 2), addr(c.base_port + 3))?;
            let mut warnings = try_realtime(50);
            // The controller gets the last CPU to itself; the pressure node and the virtual rig take the first.
            let last_cpu = std::thread::available_parallelism().map_or(1, |n| n.get()).saturating_sub(1);
            warnings.extend(softsmart_rig::clock::pin_to_cpu(last_cpu));
            for w in &warnings {
                eprintln!("warning: controller: {w}");
            }
            // The controller spins the last millisecond before each deadline on its own CPU; the other two nodes
            // only sleep, so that no spinning process competes with it.
            let (ticks, p) = run_loop(0.01, c.seconds, 1e-3, |now| {
                node.tick(now, &mut mocap, &mut press);
            });
            let d = node.drops();
            node.close_log();
            if node.stalled_ticks > 0 {
                eprintln!(
                    "warning: controller: the capture was stale (older than 50 ms) for {} of {ticks} ticks: vent pressure held then",
                    node.stalled_ticks
                );
            }
            use softsmart_rig::link::Link;
            write_stats(
                &c.stats,
                &NodeStats {
                    latency_us: node.latencies.quantiles(),
                    stalled_ticks: node.stalled_ticks,
                    ..NodeStats::of_loop(
                        "controller",
                        ticks,
                        &p,
                        d.total() + mocap.foreign() + press.foreign(),
                        warnings,
                    )
                },
            )
        }
        RigCommand::Pressure(a) if a.backend == "hardware" => pressure_hardware(&a),
        RigCommand::Pressure(a) if a.backend != "virtual" => {
            bail!("--backend {}: expected `virtual` or `hardware`", a.backend)
        }
        RigCommand::Pressure(a) => {
            let c = config(&a)?;
            let ls = LoadedScenario::load(&c.scenario)?;
            let k = key(&c.key_hex)?;
            let backend = VirtualBackend::new(UdpLink::new(addr(c.base_port + 4), addr(c.base_port + 5))?, k.clone());
            // Half a second longer than the controller, so that it sees the controller stop.
            pressure_node(&c, &ls, backend, k, c.seconds + 0.5, |b, now| b.at(now)).map(|_| ())
        }
        RigCommand::Virtual(a) => {
            let c = config(&a)?;
            let ls = LoadedScenario::load(&c.scenario)?;
            let k = key(&c.key_hex)?;
            let sc = &ls.scenario;
            let _ = softsmart_rig::clock::pin_to_cpu(0);
            let mut rig = VirtualRig::new(sc.plant, &sc.obstacles, sc.capture.theta_noise, sc.seed, k);
            let mut ctl = UdpLink::new(addr(c.base_port + 1), addr(c.base_port))?;
            let mut press = UdpLink::new(addr(c.base_port + 5), addr(c.base_port + 4))?;
            let (ticks, p) = run_loop(1.0 / 240.0, c.seconds + 1.0, 0.0, |now| rig.tick(now, &mut ctl, &mut press));
            write_stats(&c.stats, &NodeStats::of_loop("virtual", ticks, &p, rig.drops().total(), vec![]))
        }
    }
}

fn free_base_port() -> Result<u16> {
    for attempt in 0..50u16 {
        let base = 40000 + ((std::process::id() as u16).wrapping_mul(7).wrapping_add(attempt * 13)) % 20000;
        let ok = (0..6).all(|i| std::net::UdpSocket::bind(addr(base + i)).is_ok());
        if ok {
            return Ok(base);
        }
    }
    bail!("no six free loopback UDP ports found")
}

fn demo(a: DemoArgs) -> Result<()> {
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!("--seconds {}: expected a duration in (0, 3600] s", a.seconds);
    }
    let scenario = match a.scenario {
        Some(s) => s,
        None => {
            let here = PathBuf::from("scenarios/stiff-smart.toml");
            if here.exists() {
                here
            } else {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml")
            }
        }
    };
    LoadedScenario::load(&scenario)?;
    let dir = std::env::temp_dir().join(format!("softsmart-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let base = free_base_port()?;
    let exe = std::env::current_exe()?;
    let spawn = |role: &str, extra: &[&std::ffi::OsStr]| -> Result<std::process::Child> {
        let stats = dir.join(format!("{role}.json"));
        let mut cmd = std::process::Command::new(&exe);
        cmd.args(["rig", role, "--scenario"])
            .arg(&scenario)
            .args(["--base-port", &base.to_string(), "--seconds", &a.seconds.to_string(), "--stats"])
            .arg(&stats)
            .args(extra);
        cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped());
        cmd.spawn().with_context(|| format!("cannot start the {role} process"))
    };
    let log = dir.join("controller-log.csv");
    let mut children = vec![("virtual", spawn("virtual", &[])?), ("pressure", spawn("pressure", &[])?)];
    std::thread::sleep(Duration::from_millis(100));
    let mcap = dir.join("controller-log.mcap");
    let args = ["--log".as_ref(), log.as_os_str(), "--mcap".as_ref(), mcap.as_os_str()];
    children.push(("controller", spawn("controller", &args)?));
    let deadline = std::time::Instant::now() + Duration::from_secs_f64(a.seconds + 10.0);
    let mut warnings = Vec::new();
    for (role, child) in children.iter_mut() {
        loop {
            match child.try_wait()? {
                Some(status) => {
                    let mut err = String::new();
                    if let Some(mut e) = child.stderr.take() {
                        use std::io::Read;
                        let _ = e.read_to_string(&mut err);
                    }
                    warnings.extend(err.lines().map(|l| l.to_string()));
                    if !status.success() {
                        bail!("the {role} process failed ({status}): {}", err.trim());
                    }
                    break;
                }
                None if std::time::Instant::now() > deadline => {
                    let _ = child.kill();
                    bail!("the {role} process did not stop in time: killed");
                }
                None => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
    let read = |role: &str| -> Result<NodeStats> {
        let p = dir.join(format!("{role}.json"));
        Ok(serde_json::from_str(
            &std::fs::read_to_string(&p).with_context(|| format!("{}: no statistics", p.display()))?,
        )?)
    };
    let (c, p, v) = (read("controller")?, read("pressure")?, read("virtual")?);
    let trace = read_trace_csv(&log)?;
    let metrics = compute_metrics(&trace, &MetricsSettings::default());
    let out = serde_json::json!({
        "metrics": metrics,
        "period_jitter_us": c.period_jitter_us,
        "overruns": c.overruns,
        "missed_deadlines": c.missed_deadlines,
        "dropped_packets": c.dropped_packets + p.dropped_packets + v.dropped_packets,
        "latency_pose_to_command_us": c.latency_us,
        "controller_ticks": c.ticks,
        "stalled_ticks": c.stalled_ticks,
        "pressure_node": { "period_jitter_us": p.period_jitter_us, "overruns": p.overruns, "missed_deadlines": p.missed_deadlines, "vent_ticks": p.vent_ticks },
        "virtual_rig": { "period_jitter_us": v.period_jitter_us, "overruns": v.overruns, "missed_deadlines": v.missed_deadlines },
        "warnings": c.warnings.iter().chain(p.warnings.iter()).chain(warnings.iter()).collect::<Vec<_>>(),
        "log": log,
        "mcap": mcap,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let j = c.period_jitter_us;
        let l = c.latency_us;
        println!(
            "{} controller ticks in {} s; period jitter p50 {:.1} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us; overruns {}; missed deadlines {}",
            c.ticks, a.seconds, j.p50, j.p99, j.p99_9, j.max, c.overruns, c.missed_deadlines
        );
        println!(
            "pose -> command latency p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us; dropped packets {}; stalled ticks {}",
            l.p50, l.p99, l.p99_9, out["dropped_packets"], c.stalled_ticks
        );
        println!("metrics: {}", serde_json::to_string(&metrics)?);
        println!("tick log: {}", log.display());
    }
    Ok(())
}

#[cfg(not(feature = "hardware"))]
fn pressure_hardware(_a: &NodeArgs) -> Result<()> {
    bail!(
        "this binary was built without the hardware backend: rebuild with `--features hardware` (see the README, Pi build)"
    )
}

#[cfg(feature = "hardware")]
fn pressure_hardware(a: &NodeArgs) -> Result<()> {
    use softsmart_rig::hw::{ChamberCalibration, HardwareBackend, open_linux_bus};
    let c = config(a)?;
    let ls = LoadedScenario::load(&c.scenario)?;
    let k = key(&c.key_hex)?;
    let bus = open_linux_bus(&a.i2c).map_err(|e| anyhow::anyhow!(e))?;
    let chambers =
        [0u8, 1, 2].map(|i| ChamberCalibration { mux_channel: i, adc_channel: i, ..ChamberCalibration::default() });
    let backend = HardwareBackend::new(bus, softsmart_rig::hw::LinuxDelay {}, chambers)?;
    let node = pressure_node(&c, &ls, backend, k, c.seconds, |_, _| {})?;
    if let Some(e) = &node.backend.last_error {
        eprintln!("warning: pressure node: last hardware error: {e}");
    }
    Ok(())
}

/// Runs the pressure node on `backend` for `seconds`, `prepare` called before each tick, and writes its stats.
fn pressure_node<B: softsmart_rig::nodes::PressureBackend>(
    c: &RigConfig,
    ls: &LoadedScenario,
    backend: B,
    key: Option<Vec<u8>>,
    seconds: f64,
    mut prepare: impl FnMut(&mut B, f64),
) -> Result<PressureNode<B>> {
    let limits = ls.scenario.settings.limits;
    let safety = Safety { p_max: limits.p_max, p_vent: limits.p_min, ..Safety::default() };
    let mut node = PressureNode::new(backend, safety, key);
    let mut ctl = UdpLink::new(addr(c.base_port + 3), addr(c.base_port + 2))?;
    let mut warnings = try_realtime(49);
    warnings.extend(softsmart_rig::clock::pin_to_cpu(0));
    for w in &warnings {
        eprintln!("warning: pressure node: {w}");
    }
    let (ticks, p) = run_loop(0.01, seconds, 0.0, |now| {
        prepare(&mut node.backend, now);
        node.tick(now, &mut ctl);
    });
    write_stats(
        &c.stats,
        &NodeStats {
            vent_ticks: node.vent_ticks,
            ..NodeStats::of_loop("pressure", ticks, &p, node.drops().total(), warnings)
        },
    )?;
    Ok(node)
}
