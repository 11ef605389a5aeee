//! The rig's processes: configuration, the port map, real-time setup, and the run loop of each node — the
//! one executor (`softsmart_nodes::Executor`) on CLOCK_MONOTONIC over UDP — and, with the `virtual` feature,
//! the demo: the three processes on loopback, or the same three nodes in one process on a simulated clock.

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use softsmart_control::excitation::{Multisine, check_drive_tables};
use softsmart_control::segment::{PressureLoop, SegmentReferenceSpec, SegmentTask};
use softsmart_control::{
    ControlTask, ControllerKind, ReferenceOrigin, ReferenceSpec, Settings, TaskSettings, reference::Reference,
};
use softsmart_model::NullCriterion;
use softsmart_nodes::natnet_input::{NatNetError, NatNetPoses};
use softsmart_nodes::{
    ControllerNode, Executor, Graph, MonotonicClock, Nanos, Observer, PoseInput, PressureBackend, PressureNode,
    Quantiles, Safety, SegmentControllerNode, TimingReport, nanos,
};
use softsmart_wire::{Kind, Receiver};

use crate::ticklog::{TickLog, WriteFailure};
use crate::udp::UdpLink;

/// What can go wrong running the rig.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// A configuration or scenario file is wrong.
    #[error("{file}: {message}")]
    Config {
        /// The file.
        file: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A setting outside its range.
    #[error("{field} = {value}: expected {expected}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is valid.
        expected: &'static str,
    },
    /// An I/O operation failed.
    #[error("{what}: {error}")]
    Io {
        /// What was being done.
        what: String,
        /// The error (not `source`: the message holds it, and an error chain would print it twice).
        error: std::io::Error,
    },
    /// The tick log could not be written to its end (a full disk, a removed drive); the run itself went on.
    #[error("the tick log is incomplete: {failure}; {outcome}")]
    LogWrite {
        /// The first write that failed.
        failure: crate::ticklog::WriteFailure,
        /// What became of the log.
        outcome: String,
    },
    /// The controller's settings.
    #[error(transparent)]
    Control(#[from] softsmart_control::ControlError),
    /// The shared key.
    #[error("key_hex: {0}")]
    Key(softsmart_wire::KeyError),
    /// The NatNet input.
    #[error(transparent)]
    NatNet(#[from] NatNetError),
    /// A process of the demo.
    #[error("the {role} process: {message}")]
    Process {
        /// controller, pressure or virtual.
        role: &'static str,
        /// What happened.
        message: String,
    },
    /// The hardware backend.
    #[error(transparent)]
    Hardware(#[from] crate::hw::HwError),
    /// The simulator (virtual rig).
    #[cfg(feature = "virtual")]
    #[error(transparent)]
    Sim(#[from] softsmart_sim::SimError),
    /// Reading a log.
    #[error(transparent)]
    Data(#[from] softsmart_data::DataError),
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> RigError {
    let what = what.into();
    move |error| RigError::Io { what, error }
}

/// Settings of one node (a `--config` TOML file or flags).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Scenario providing the reference, the controller settings and (for the virtual rig) the plant.
    pub scenario: PathBuf,
    /// First of six loopback UDP ports ([`Ports`]).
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
    /// SMART's settings (TOML) in place of the scenario's `[settings]`: a detection study's `settings.toml`, `tune`'s
    /// output. The controller runs them, the pressure node takes its limits and the virtual rig its report period from
    /// them: give every node the same file.
    #[serde(default)]
    pub settings: Option<PathBuf>,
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

impl RigConfig {
    /// Reads a config file (unknown fields rejected) and checks it.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(io(format!("{file}: cannot read")))?;
        let config = |e: &dyn std::fmt::Display| RigError::Config { file: file.clone(), message: e.to_string() };
        let c: RigConfig = toml::from_str(&text).map_err(|e| config(&e))?;
        c.validate().map_err(|e| config(&e))?;
        Ok(c)
    }

    /// `scenario` on `base_port` for `seconds`, with no key, tick log, statistics, NatNet input or settings file
    /// (unchecked: [`Self::validate`]).
    pub fn new(scenario: PathBuf, base_port: u16, seconds: f64) -> Self {
        let (key_hex, log, mcap, stats, natnet, settings) = (None, None, None, None, None, None);
        Self { scenario, base_port, seconds, key_hex, log, mcap, stats, natnet, settings }
    }

    /// Checks the run time and the key.
    pub fn validate(&self) -> Result<(), RigError> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= 86_400.0) {
            return Err(RigError::Setting {
                field: "seconds",
                value: self.seconds.to_string(),
                expected: "a run time in (0, 86400] s",
            });
        }
        self.key()?;
        Ok(())
    }

    /// From command-line flags (no NatNet input), checked.
    #[allow(clippy::too_many_arguments)]
    pub fn from_flags(
        scenario: Option<PathBuf>,
        base_port: u16,
        seconds: f64,
        key_hex: Option<String>,
        log: Option<PathBuf>,
        mcap: Option<PathBuf>,
        stats: Option<PathBuf>,
        settings: Option<PathBuf>,
    ) -> Result<Self, RigError> {
        let scenario = scenario.ok_or(RigError::Setting {
            field: "scenario",
            value: "none".into(),
            expected: "--scenario FILE or --config FILE",
        })?;
        let c = Self { key_hex, log, mcap, stats, settings, ..Self::new(scenario, base_port, seconds) };
        c.validate()?;
        Ok(c)
    }

    /// The shared key, if any.
    pub fn key(&self) -> Result<Option<Vec<u8>>, RigError> {
        Ok(match &self.key_hex {
            Some(h) => Some(softsmart_wire::key_from_hex(h).map_err(RigError::Key)?),
            None => None,
        })
    }
}

/// The six loopback UDP ports from a base: controller ⇄ rig poses (+0, +1), controller ⇄ pressure node (+2,
/// +3), pressure node ⇄ rig (+4, +5). Each socket talks to one fixed peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ports(pub u16);

fn lo(port: u16) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, port))
}

impl Ports {
    /// The controller's capture socket (local, peer).
    pub fn controller_capture(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0), lo(self.0 + 1))
    }
    /// The virtual rig's capture socket.
    pub fn rig_capture(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0 + 1), lo(self.0))
    }
    /// The controller's socket to the pressure node.
    pub fn controller_pressure(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0 + 2), lo(self.0 + 3))
    }
    /// The pressure node's socket to the controller.
    pub fn pressure_controller(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0 + 3), lo(self.0 + 2))
    }
    /// The pressure node's socket to the virtual rig.
    pub fn pressure_rig(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0 + 4), lo(self.0 + 5))
    }
    /// The virtual rig's socket to the pressure node.
    pub fn rig_pressure(self) -> (SocketAddr, SocketAddr) {
        (lo(self.0 + 5), lo(self.0 + 4))
    }
    /// Six consecutive free ports on loopback.
    pub fn free() -> Result<Self, RigError> {
        for attempt in 0..50u16 {
            let base = 40000 + ((std::process::id() as u16).wrapping_mul(7).wrapping_add(attempt * 13)) % 20000;
            if (0..6).all(|i| std::net::UdpSocket::bind(lo(base + i)).is_ok()) {
                return Ok(Self(base));
            }
        }
        Err(RigError::Setting { field: "base_port", value: "any".into(), expected: "six free loopback UDP ports" })
    }
}

fn udp(pair: (SocketAddr, SocketAddr), what: &str) -> Result<UdpLink, RigError> {
    UdpLink::new(pair.0, pair.1).map_err(io(format!("{what}: cannot bind {}", pair.0)))
}

/// The demo's scenario: `scenarios/stiff-smart.toml` here, else the repository's.
pub fn default_scenario() -> PathBuf {
    let here = PathBuf::from("scenarios/stiff-smart.toml");
    if here.exists() { here } else { Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml") }
}

/// The controller's part of a scenario file: which controller, its settings, θ_d and where θ_d is measured
/// from. Read without the simulator (the rest of the file is the plant's).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSpec {
    /// The controller; `None` for the open-loop excitation (`controller = "open-loop"` with an `[excitation]`).
    pub kind: Option<ControllerKind>,
    /// Its settings.
    pub settings: Settings,
    /// θ_d.
    pub reference: Option<ReferenceSpec>,
    /// Where θ_d is measured from.
    pub origin: ReferenceOrigin,
    /// A 2-DOF scenario's (`dof = 2`) reference, null criterion and pressure loop (issue 13); `reference` is then
    /// `None`.
    pub segment: Option<SegmentSpec>,
    /// A planar scenario's identification excitation (open loop: chamber 1 of the multisine).
    pub excitation: Option<Multisine>,
}

/// What a 2-DOF scenario adds to the controller's kind and settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentSpec {
    /// q_d (closed loop).
    pub reference: Option<SegmentReferenceSpec>,
    /// The identification excitation (open loop: `controller = "open-loop"`, an `[excitation]` table).
    pub excitation: Option<Multisine>,
    /// The chambers' common pressure.
    pub null: NullCriterion,
    /// The inner pressure loop.
    pub pressure_loop: Option<PressureLoop>,
}

impl ControlSpec {
    /// From a scenario file's `controller`, `[settings]`, `[reference]` and `reference_relative_to_rest`.
    pub fn from_scenario(path: &Path) -> Result<Self, RigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(io(format!("{file}: cannot read")))?;
        let bad = |message: String| RigError::Config { file: file.clone(), message };
        let table: toml::Table = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let name = table.get("controller").and_then(|v| v.as_str()).unwrap_or("(none)");
        let open_loop = name == "open-loop" && (table.contains_key("dof") || table.contains_key("excitation"));
        let kind = match open_loop {
            true => None,
            false => Some(ControllerKind::from_name(name).map_err(|e| {
                bad(format!(
                    "controller = {e} (the rig runs a controller, or an open-loop [excitation]; a [pressure_command] \
                     is the simulator's)"
                ))
            })?),
        };
        let settings: Settings = match table.get("settings") {
            Some(v) => v.clone().try_into().map_err(|e| bad(format!("[settings]: {e}")))?,
            None => Settings::default(),
        };
        settings.validate()?;
        if let Some(dof) = table.get("dof") {
            if dof.as_integer() != Some(2) {
                return Err(bad(format!("dof = {dof}: expected 2 (a planar scenario has no dof)")));
            }
            let get = |k: &str| table.get(k).cloned();
            let (reference, excitation) = (get("reference"), get("excitation"));
            check_drive_tables(open_loop, reference.is_some(), excitation.is_some()).map_err(|m| bad(m.into()))?;
            let reference: Option<SegmentReferenceSpec> =
                reference.map(|v| v.try_into().map_err(|e| bad(format!("[reference]: {e}")))).transpose()?;
            let excitation: Option<Multisine> =
                excitation.map(|v| v.try_into().map_err(|e| bad(format!("[excitation]: {e}")))).transpose()?;
            let null = match get("null") {
                Some(v) => v.try_into().map_err(|e| bad(format!("null: {e}")))?,
                None => NullCriterion::default(),
            };
            let pressure_loop = match get("pressure_loop") {
                Some(v) => Some(v.try_into().map_err(|e| bad(format!("[pressure_loop]: {e}")))?),
                None => None,
            };
            let spec = Self {
                kind,
                settings,
                reference: None,
                origin: ReferenceOrigin::FirstPose,
                segment: Some(SegmentSpec { reference, excitation, null, pressure_loop }),
                excitation: None,
            };
            // Checks the kind, the settings, the reference, the excitation, the null criterion and the loop together.
            spec.segment_task()?;
            return Ok(spec);
        }
        let reference: Option<ReferenceSpec> = match table.get("reference") {
            Some(v) => Some(v.clone().try_into().map_err(|e| bad(format!("[reference]: {e}")))?),
            None => None,
        };
        if let Some(r) = &reference {
            Reference::new(r.clone())?;
        }
        let relative = table.get("reference_relative_to_rest").and_then(|v| v.as_bool()).unwrap_or(false);
        let excitation: Option<Multisine> = match table.get("excitation") {
            Some(v) => Some(v.clone().try_into().map_err(|e| bad(format!("[excitation]: {e}")))?),
            None => None,
        };
        if open_loop || excitation.is_some() {
            check_drive_tables(open_loop, reference.is_some(), excitation.is_some()).map_err(|m| bad(m.into()))?;
        }
        let spec = Self {
            kind,
            settings,
            reference,
            origin: if relative { ReferenceOrigin::FirstPose } else { ReferenceOrigin::Absolute },
            segment: None,
            excitation,
        };
        spec.task()?;
        Ok(spec)
    }

    /// A node's: its scenario's, with the settings file of [`RigConfig::settings`] over the scenario's if given (read
    /// as any settings file is, `softsmart_control::settings_file`: what it gives replaces the scenario's, the rest
    /// stays; unknown fields refused; checked with the scenario's controller and reference).
    pub fn for_config(c: &RigConfig) -> Result<Self, RigError> {
        let mut spec = Self::from_scenario(&c.scenario)?;
        let Some(path) = &c.settings else { return Ok(spec) };
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(io(format!("{file}: cannot read")))?;
        let bad = |message: String| RigError::Config { file: file.clone(), message };
        spec.settings =
            softsmart_control::settings_file::layered(&spec.settings, &text).map_err(|e| bad(e.to_string()))?;
        spec.settings
            .validate()
            .map_err(|e| bad(softsmart_control::settings_file::at_setting_line(&text, "", &e, &e)))?;
        match spec.segment {
            Some(_) => spec.segment_task().map(drop),
            None => spec.task().map(drop),
        }
        .map_err(|e| bad(format!("with {}: {e}", c.scenario.display())))?;
        Ok(spec)
    }

    /// The 2-DOF control task, for a 2-DOF scenario.
    pub fn segment_task(&self) -> Result<Option<SegmentTask>, RigError> {
        let Some(g) = &self.segment else { return Ok(None) };
        let t = TaskSettings { p_vent: self.settings.limits.p_min, origin: self.origin, ..TaskSettings::default() };
        Ok(Some(match self.kind {
            Some(kind) => SegmentTask::new(kind, &self.settings, g.null, g.pressure_loop, g.reference, t)?,
            None => SegmentTask::excitation(g.excitation.unwrap_or_default(), &self.settings, t)?,
        }))
    }

    /// The control task.
    pub fn task(&self) -> Result<ControlTask, RigError> {
        let reference = self.reference.clone().map(Reference::new).transpose()?;
        let t = TaskSettings { p_vent: self.settings.limits.p_min, origin: self.origin, ..TaskSettings::default() };
        Ok(match (self.kind, self.excitation) {
            (Some(kind), _) => ControlTask::new(kind, &self.settings, reference, t)?,
            (None, Some(x)) => ControlTask::excitation(x, &self.settings, t)?,
            (None, None) => {
                return Err(RigError::Config {
                    file: "(scenario)".into(),
                    message: "controller = \"open-loop\" is a 2-DOF excitation: it has no planar control task".into(),
                });
            }
        })
    }
}

/// A node's statistics at exit (the `stats` file).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct NodeStats {
    /// controller, pressure or virtual.
    pub node: String,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks whose own work took longer than the period.
    pub overruns: u64,
    /// Deadlines no tick served.
    #[serde(default)]
    pub missed_deadlines: u64,
    /// |period − nominal| (µs).
    pub period_jitter_us: Quantiles,
    /// Wake-up − deadline (µs).
    #[serde(default)]
    pub lateness_us: Quantiles,
    /// Datagrams dropped by the node's receivers and links.
    pub dropped_packets: u64,
    /// What the process warned about.
    pub warnings: Vec<String>,
    /// Controller: pose → command (µs).
    #[serde(default)]
    pub latency_us: Quantiles,
    /// Controller: ticks vented for a stale pose.
    #[serde(default)]
    pub stalled_ticks: u64,
    /// Pressure node: ticks vented for lack of commands.
    #[serde(default)]
    pub vent_ticks: u64,
    /// Controller: ticks the tick log had to drop.
    #[serde(default)]
    pub log_dropped: u64,
}

impl NodeStats {
    fn of(node: &str, t: &TimingReport, missed: u64, dropped_packets: u64, warnings: Vec<String>) -> Self {
        Self {
            node: node.into(),
            ticks: t.ticks,
            overruns: t.overruns,
            missed_deadlines: missed,
            period_jitter_us: t.period_jitter_us,
            lateness_us: t.lateness_us,
            dropped_packets,
            warnings,
            ..Self::default()
        }
    }

    /// Writes the statistics to `path` (via a temporary file, so a reader never sees half of it).
    pub fn write(&self, path: &Option<PathBuf>) -> Result<(), RigError> {
        if let Some(p) = path {
            let tmp = p.with_extension("tmp");
            let text = serde_json::to_string_pretty(self)
                .map_err(|e| RigError::Config { file: p.display().to_string(), message: e.to_string() })?;
            std::fs::write(&tmp, text).map_err(io(format!("{}: cannot write", tmp.display())))?;
            std::fs::rename(&tmp, p).map_err(io(format!("{}: cannot write", p.display())))?;
        }
        Ok(())
    }
}

/// Pins the calling thread to `cpu` (when the machine has it). Returns a warning if refused.
pub fn pin_to_cpu(cpu: usize) -> Option<String> {
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET only write into it; sched_setaffinity reads it.
    unsafe {
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN);
        if n <= cpu as libc::c_long {
            return None;
        }
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Some(format!("pinning to CPU {cpu} refused ({})", std::io::Error::last_os_error()));
        }
    }
    None
}

/// Tries to make the calling process real-time: mlockall, SCHED_FIFO and a 1-ns timer slack. Returns what
/// failed, as warnings.
pub fn try_realtime(priority: i32) -> Vec<String> {
    let mut warnings = Vec::new();
    // SAFETY: plain system calls with constant arguments.
    unsafe {
        libc::prctl(
            libc::PR_SET_TIMERSLACK,
            1 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        );
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) != 0 {
            warnings.push(format!("mlockall failed ({}): pages may be swapped out", std::io::Error::last_os_error()));
        }
        let param = libc::sched_param { sched_priority: priority };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {priority} refused ({}): running with the default scheduler",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

/// When a process's nodes start: 50 ms from now, time to set up before the first deadline.
fn start_time() -> Nanos {
    softsmart_nodes::time::monotonic_now() + 50_000_000
}

/// Runs a graph on CLOCK_MONOTONIC (spinning the last `spin` ns before each deadline) for `seconds` from
/// `start`, and returns the executor (its timing).
pub fn run_realtime<G: Graph, O: Observer<G>>(
    graph: &mut G,
    start: Nanos,
    seconds: f64,
    spin: Nanos,
    observer: &mut O,
) -> Executor<MonotonicClock> {
    let mut ex = Executor::new(MonotonicClock { spin });
    ex.run(graph, start + nanos(seconds), observer, &|| false);
    ex
}

/// The controller's tick log of records `R` at `--log` (and `--mcap`), if asked for.
fn create_log<R: crate::ticklog::LogRecord>(c: &RigConfig) -> Result<Option<TickLog<R>>, RigError> {
    let create = |p: &PathBuf| {
        TickLog::<R>::create(p, c.mcap.as_deref()).map_err(io(format!("{}: cannot create the log", p.display())))
    };
    c.log.as_ref().map(create).transpose()
}

/// Runs the controller `graph` in real time (spinning its last millisecond) with its tick log, if any, as the
/// observer; closes the log, and returns the executor, the ticks the log dropped and how its writing ended.
fn run_logged<G: Graph, R: crate::ticklog::LogRecord>(
    graph: &mut G,
    start: Nanos,
    seconds: f64,
    log: Option<&mut TickLog<R>>,
) -> (Executor<MonotonicClock>, u64, Result<(), WriteFailure>)
where
    TickLog<R>: Observer<G>,
{
    match log {
        Some(l) => {
            let ex = run_realtime(graph, start, seconds, 1_000_000, l);
            let closed = l.close();
            (ex, l.dropped(), closed)
        }
        None => (run_realtime(graph, start, seconds, 1_000_000, &mut ()), 0, Ok(())),
    }
}

/// `path` with `.partial` after its name.
fn partial(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}

/// A robot's run whose tick log failed to be written (`closed`): its log and MCAP move to `NAME.partial`, so that no
/// reader takes them for a whole run and what reached the disk of a real run is kept, and the failure is returned.
fn keep_partial(log: Option<&Path>, mcap: Option<&Path>, closed: Result<(), WriteFailure>) -> Result<(), RigError> {
    let Err(failure) = closed else { return Ok(()) };
    let moved: Vec<String> = log
        .into_iter()
        .chain(mcap)
        .map(|p| match std::fs::rename(p, partial(p)) {
            Ok(()) => format!("{} is kept as {}", p.display(), partial(p).display()),
            Err(e) => format!("{} could not be renamed to {} ({e})", p.display(), partial(p).display()),
        })
        .collect();
    Err(RigError::LogWrite { failure, outcome: moved.join(", ") })
}

/// The control period of a scenario's settings (ns).
fn period(s: &Settings) -> Nanos {
    nanos(s.period)
}

/// `softsmart rig controller`: the control task at its period; poses from our stream or NatNet; the tick log
/// (CSV and MCAP) as the executor's observer.
pub fn run_controller(c: &RigConfig) -> Result<NodeStats, RigError> {
    let spec = ControlSpec::for_config(c)?;
    let key = c.key()?;
    let ports = Ports(c.base_port);
    let (mocap, poses) = match &c.natnet {
        None => (udp(ports.controller_capture(), "capture")?, PoseInput::Wire(Receiver::new(key.clone(), Kind::Pose))),
        Some(n) => {
            let (maj, min) =
                n.version.split_once('.').and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?))).ok_or(
                    RigError::Setting {
                        field: "natnet.version",
                        value: n.version.clone(),
                        expected: "MAJOR.MINOR, e.g. \"4.1\"",
                    },
                )?;
            // The plates' positions read through the controller's model of this robot (its bend side and offset).
            let m = &spec.settings.model;
            let nat = NatNetPoses::new(maj, min, n.base_id, n.top_id)?.with_model(m.geometry, m.offset);
            (udp((n.bind, n.server), "natnet.bind")?, PoseInput::NatNet(nat))
        }
    };
    let press = udp(ports.controller_pressure(), "pressure")?;
    let segment = spec.segment_task()?;
    // The tick log's writer thread is spawned before the real-time setup below, which a thread spawned after it
    // would inherit (the priority and the controller's CPU); its records are the planar or the 2-DOF node's.
    let (mut log, mut segment_log) = match segment {
        Some(_) => (None, create_log::<softsmart_nodes::SegmentTickRecord>(c)?),
        None => (create_log::<softsmart_nodes::TickRecord>(c)?, None),
    };
    let mut warnings = try_realtime(50);
    // The controller gets the last CPU to itself; the pressure node and the virtual rig take the first.
    let last_cpu = std::thread::available_parallelism().map_or(1, |n| n.get()).saturating_sub(1);
    warnings.extend(pin_to_cpu(last_cpu));
    let start = start_time();
    if let Some(task) = segment {
        // The 2-DOF controller node (issue 13), its tick log written as the planar one is (CSV and MCAP, a
        // writer thread of its own; `crate::ticklog`).
        let p_vent = spec.settings.limits.p_min;
        let mut node =
            SegmentControllerNode::new(task, start, period(&spec.settings), p_vent, mocap, press, poses, key);
        let (ex, log_dropped, closed) = run_logged(&mut node, start, c.seconds, segment_log.as_mut());
        use softsmart_nodes::Link;
        let t = ex.timing[0].report();
        let dropped = node.drops().total() + node.mocap.foreign() + node.pressure.foreign();
        let (stale, timeout) = (node.task().stale_ticks, node.task().settings().pose_timeout);
        warnings.extend(controller_warnings(stale, timeout, t.ticks, log_dropped, &closed));
        let stats = NodeStats {
            latency_us: node.latencies.quantiles(),
            stalled_ticks: node.task().stale_ticks,
            log_dropped,
            ..NodeStats::of("controller", &t, node.missed(), dropped, warnings)
        };
        return finish_controller(stats, c, closed);
    }
    let mut node = ControllerNode::new(spec.task()?, start, period(&spec.settings), mocap, press, poses, key);
    // The controller spins the last millisecond before each deadline on its own CPU; the other nodes only
    // sleep, so that no spinning process competes with it.
    let (ex, log_dropped, closed) = run_logged(&mut node, start, c.seconds, log.as_mut());
    let t = ex.timing[0].report();
    warnings.extend(controller_warnings(
        node.task().stale_ticks,
        node.task().settings().pose_timeout,
        t.ticks,
        log_dropped,
        &closed,
    ));
    use softsmart_nodes::Link;
    let stats = NodeStats {
        latency_us: node.latencies.quantiles(),
        stalled_ticks: node.task().stale_ticks,
        log_dropped,
        ..NodeStats::of(
            "controller",
            &t,
            node.missed(),
            node.drops().total() + node.mocap.foreign() + node.pressure.foreign(),
            warnings,
        )
    };
    finish_controller(stats, c, closed)
}

/// The controller's end: its stats written to `--stats`, then its tick log's failure, if any ([`keep_partial`]),
/// returned before an error writing the stats.
fn finish_controller(stats: NodeStats, c: &RigConfig, closed: Result<(), WriteFailure>) -> Result<NodeStats, RigError> {
    let written = stats.write(&c.stats);
    keep_partial(c.log.as_deref(), c.mcap.as_deref(), closed)?;
    written?;
    Ok(stats)
}

/// The controller's warnings at exit, planar and 2-DOF alike: `stale` of `ticks` ticks vented for a capture older
/// than `pose_timeout` (s), ticks the tick log dropped, and a write to it that failed.
fn controller_warnings(
    stale: u64,
    pose_timeout: f64,
    ticks: u64,
    log_dropped: u64,
    closed: &Result<(), WriteFailure>,
) -> Vec<String> {
    let mut w = Vec::new();
    if stale > 0 {
        w.push(format!(
            "the capture was stale (older than {pose_timeout} s) for {stale} of {ticks} ticks: vent pressure held then"
        ));
    }
    if log_dropped > 0 {
        w.push(format!("the tick log fell behind and dropped {log_dropped} ticks"));
    }
    if let Err(f) = closed {
        w.push(format!("the tick log is incomplete: {f}"));
    }
    w
}

/// `softsmart rig pressure`: the pressure node on `backend` for `seconds` (its safety limits from the scenario's
/// settings).
pub fn run_pressure<B: PressureBackend>(
    c: &RigConfig,
    backend: B,
    seconds: f64,
) -> Result<(NodeStats, PressureNode<B, UdpLink>), RigError> {
    let spec = ControlSpec::for_config(c)?;
    let limits = spec.settings.limits;
    let safety = Safety { p_max: limits.p_max, p_vent: limits.p_min, ..Safety::default() };
    let link = udp(Ports(c.base_port).pressure_controller(), "controller")?;
    let mut warnings = try_realtime(49);
    warnings.extend(pin_to_cpu(0));
    let start = start_time();
    let mut node = PressureNode::new(backend, link, safety, start, period(&spec.settings), c.key()?);
    let ex = run_realtime(&mut node, start, seconds, 0, &mut ());
    let t = ex.timing[0].report();
    let stats = NodeStats {
        vent_ticks: node.vent_ticks,
        ..NodeStats::of("pressure", &t, node.missed(), node.drops().total(), warnings)
    };
    stats.write(&c.stats)?;
    Ok((stats, node))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot's run whose tick log failed: its log and MCAP move to `NAME.partial` (what reached the disk is kept,
    /// under a name no reader takes for a whole run), and the error names the file, the tick and the new names; a
    /// whole log stays where it is.
    #[test]
    fn a_robots_failed_log_is_kept_as_partial() {
        let dir = std::env::temp_dir().join(format!("softsmart-partial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (log, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
        [&log, &mcap].iter().for_each(|p| std::fs::write(p, "t\n0\n").unwrap());
        let failure = WriteFailure {
            file: mcap.clone(),
            tick: 120,
            t: 1.2,
            lost: 880,
            error: std::io::ErrorKind::StorageFull.into(),
        };
        let e = keep_partial(Some(&log), Some(&mcap), Err(failure)).unwrap_err();
        assert!(matches!(e, RigError::LogWrite { .. }), "{e:?}");
        let e = e.to_string();
        assert!(
            e.starts_with("the tick log is incomplete: ") && e.contains("run.mcap: could not write tick 120"),
            "{e}"
        );
        assert!(e.contains("run.csv is kept as ") && e.contains("run.csv.partial"), "{e}");
        assert!(e.contains("run.mcap.partial"), "{e}");
        assert!(!log.exists() && !mcap.exists());
        assert_eq!(std::fs::read_to_string(partial(&log)).unwrap(), "t\n0\n", "the ticks written are kept");
        assert!(partial(&mcap).exists());
        assert!(keep_partial(Some(&log), None, Ok(())).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(feature = "virtual")]
pub use self::sim::*;

#[cfg(feature = "virtual")]
mod sim {
    use std::time::Duration;

    use softsmart_data::{MetricsSettings, compute_metrics, read_trace_csv};
    use softsmart_data::{read_segment_run, segment_run_metrics};
    use softsmart_nodes::{MemLink, SegmentTickRecord, TickRecord};
    use softsmart_sim::runner::{Driver, GraphRun, SimGraph, run_graph_observed};
    use softsmart_sim::segment_rig::SegmentRig;
    use softsmart_sim::segment_run::{
        LoadedSegmentScenario, SegmentGraph, SegmentGraphRun, SegmentRunOptions, load_if_segment,
        run_segment_graph_observed,
    };
    use softsmart_sim::virtual_rig::{RigTiming, VirtualBackend, VirtualRig};
    use softsmart_sim::{LoadedScenario, RunOptions};

    use super::*;

    /// The pressure node's virtual backend: the virtual rig over UDP.
    pub fn virtual_backend(c: &RigConfig) -> Result<VirtualBackend<UdpLink>, RigError> {
        let p = match load_if_segment(&c.scenario)? {
            Some(l) => l.scenario.plant.regulator.p_min,
            None => LoadedScenario::load(&c.scenario)?.scenario.plant.regulator.p_min,
        };
        Ok(VirtualBackend::new(udp(Ports(c.base_port).pressure_rig(), "virtual rig")?, [p; 3], c.key()?))
    }

    /// `softsmart rig virtual`: the scenario's plant, regulators, obstacles and capture behind the protocol.
    pub fn run_virtual(c: &RigConfig) -> Result<NodeStats, RigError> {
        if let Some(l) = load_if_segment(&c.scenario)? {
            // The 2-DOF virtual rig (issue 13).
            let sc = &l.scenario;
            let ports = Ports(c.base_port);
            let _ = pin_to_cpu(0);
            let start = start_time();
            let mut rig = SegmentRig::new(
                sc.plant,
                sc.initial_state()?,
                &sc.obstacles,
                sc.capture,
                period(&ControlSpec::for_config(c)?.settings),
                softsmart_sim::segment_rig::MAX_STEP,
                start,
                sc.seed,
                udp(ports.rig_capture(), "capture")?,
                udp(ports.rig_pressure(), "pressure")?,
                c.key()?,
            );
            return run_rig_node(c, &mut rig, start, |r| r.drops().total(), |r| r.take_error());
        }
        let ls = LoadedScenario::load(&c.scenario)?;
        let sc = &ls.scenario;
        let ports = Ports(c.base_port);
        let _ = pin_to_cpu(0);
        let plant = sc.plant;
        let initial = sc.initial_state();
        let start = start_time();
        let timing = RigTiming { report_period: period(&ControlSpec::for_config(c)?.settings), ..RigTiming::default() };
        let mut rig = VirtualRig::new(
            plant,
            initial,
            &sc.obstacles,
            sc.capture,
            timing,
            start,
            sc.seed,
            udp(ports.rig_capture(), "capture")?,
            udp(ports.rig_pressure(), "pressure")?,
            c.key()?,
        );
        run_rig_node(c, &mut rig, start, |r| r.drops().total(), |r| r.take_error())
    }

    /// Runs a virtual rig node (planar or 2-DOF) from `start` a second longer than the controller, so that it sees
    /// the controller stop, and writes its statistics; a plant that failed (diverged, or unresolved by the error
    /// control) is the node's error instead, as the simulator's trial would be, and writes nothing.
    fn run_rig_node<G: Graph>(
        c: &RigConfig,
        rig: &mut G,
        start: Nanos,
        drops: impl Fn(&G) -> u64,
        error: impl Fn(&mut G) -> Option<softsmart_sim::SimError>,
    ) -> Result<NodeStats, RigError> {
        let ex = run_realtime(rig, start, c.seconds + 1.0, 0, &mut ());
        if let Some(e) = error(rig) {
            return Err(e.into());
        }
        let stats = NodeStats::of("virtual", &ex.timing[0].report(), 0, drops(rig), vec![]);
        stats.write(&c.stats)?;
        Ok(stats)
    }

    /// The demo's report as `softsmart rig demo` prints it: ticks, jitter, latency, drops and the run's metrics.
    pub fn demo_text(out: &serde_json::Value, seconds: f64) -> String {
        // A simulated demo says how long it ran: the scenario's duration where `seconds` is longer.
        let seconds = out["seconds"].as_f64().unwrap_or(seconds);
        let q = |k: &str| serde_json::from_value::<Quantiles>(out[k].clone()).unwrap_or_default();
        let (j, l) = (q("period_jitter_us"), q("latency_pose_to_command_us"));
        format!(
            "{} controller ticks in {seconds} s; period jitter p50 {:.1} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us; \
             overruns {}; missed deadlines {}\npose -> command latency p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us; \
             dropped packets {}; stalled ticks {}\nmetrics: {}\ntick log: {}\n",
            out["controller_ticks"],
            j.p50,
            j.p99,
            j.p99_9,
            j.max,
            out["overruns"],
            out["missed_deadlines"],
            l.p50,
            l.p99,
            l.p99_9,
            out["dropped_packets"],
            out["stalled_ticks"],
            out["metrics"],
            out["log"].as_str().unwrap_or("-")
        )
    }

    /// The demo's report: the run's metrics and every node's timing, as `softsmart rig demo --json` prints it.
    pub fn demo_report(
        metrics: &impl Serialize,
        c: &NodeStats,
        p: &NodeStats,
        v: &NodeStats,
        warnings: &[String],
        log: &Path,
        mcap: Option<&Path>,
    ) -> serde_json::Value {
        serde_json::json!({
            "metrics": metrics,
            "period_jitter_us": c.period_jitter_us,
            "lateness_us": c.lateness_us,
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
        })
    }

    /// A demo's run time: (0, 3600] s.
    fn demo_seconds(seconds: f64) -> Result<(), RigError> {
        if seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0 {
            return Ok(());
        }
        Err(RigError::Setting { field: "seconds", value: seconds.to_string(), expected: "a duration in (0, 3600] s" })
    }

    /// `softsmart rig demo`: starts the three processes (`exe rig virtual|pressure|controller …`) on loopback,
    /// each with `settings` (a settings file in place of the scenario's `[settings]`) if given, waits for them to
    /// stop (killing any that hangs), and reports the run from the tick log and the stats.
    pub fn demo(
        exe: &Path,
        scenario: &Path,
        seconds: f64,
        settings: Option<&Path>,
    ) -> Result<serde_json::Value, RigError> {
        demo_seconds(seconds)?;
        let segment = load_if_segment(scenario)?.is_some();
        if !segment {
            LoadedScenario::load(scenario)?;
        }
        // Read here first as the nodes will read it (with the scenario's controller), so that a bad file is refused
        // once, naming it, before any process starts.
        let settings_of = settings.map(Path::to_path_buf);
        ControlSpec::for_config(&RigConfig { settings: settings_of, ..RigConfig::new(scenario.into(), 0, seconds) })?;
        let dir = std::env::temp_dir().join(format!("softsmart-rig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(io(format!("{}: cannot create", dir.display())))?;
        let base = Ports::free()?;
        let spawn = |role: &'static str, extra: &[&std::ffi::OsStr]| -> Result<std::process::Child, RigError> {
            let stats = dir.join(format!("{role}.json"));
            let mut cmd = std::process::Command::new(exe);
            cmd.args(["rig", role, "--scenario"])
                .arg(scenario)
                .args(["--base-port", &base.0.to_string(), "--seconds", &seconds.to_string(), "--stats"])
                .arg(&stats)
                .args(settings.iter().flat_map(|p| ["--settings".as_ref(), p.as_os_str()]))
                .args(extra);
            cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped());
            cmd.spawn().map_err(|e| RigError::Process { role, message: format!("cannot start: {e}") })
        };
        let log = dir.join("controller-log.csv");
        let mcap = dir.join("controller-log.mcap");
        let mut children = vec![("virtual", spawn("virtual", &[])?), ("pressure", spawn("pressure", &[])?)];
        std::thread::sleep(Duration::from_millis(100));
        let args = ["--log".as_ref(), log.as_os_str(), "--mcap".as_ref(), mcap.as_os_str()];
        children.push(("controller", spawn("controller", &args)?));
        let deadline = std::time::Instant::now() + Duration::from_secs_f64(seconds + 10.0);
        let mut warnings = Vec::new();
        for (role, child) in children.iter_mut() {
            loop {
                match child.try_wait().map_err(io("waiting for a process"))? {
                    Some(status) => {
                        let mut err = String::new();
                        if let Some(mut e) = child.stderr.take() {
                            use std::io::Read;
                            let _ = e.read_to_string(&mut err);
                        }
                        warnings.extend(err.lines().map(|l| l.to_string()));
                        if !status.success() {
                            return Err(RigError::Process {
                                role,
                                message: format!("failed ({status}): {}", err.trim()),
                            });
                        }
                        break;
                    }
                    None if std::time::Instant::now() > deadline => {
                        let _ = child.kill();
                        return Err(RigError::Process { role, message: "did not stop in time: killed".into() });
                    }
                    None => std::thread::sleep(Duration::from_millis(20)),
                }
            }
        }
        let read = |role: &str| -> Result<NodeStats, RigError> {
            let p = dir.join(format!("{role}.json"));
            let text = std::fs::read_to_string(&p).map_err(io(format!("{}: no statistics", p.display())))?;
            serde_json::from_str(&text)
                .map_err(|e| RigError::Config { file: p.display().to_string(), message: e.to_string() })
        };
        let (c, p, v) = (read("controller")?, read("pressure")?, read("virtual")?);
        // The run's metrics from the tick log: a 2-DOF one by `softsmart_data::segment_metrics` (no contact truth
        // on a rig: the contact metrics are empty), a planar one by `compute_metrics`.
        let metrics = match segment {
            true => serde_json::to_value(segment_run_metrics(&read_segment_run(&log, None)?)),
            false => serde_json::to_value(compute_metrics(&read_trace_csv(&log)?, &MetricsSettings::default())),
        }
        .map_err(|e| RigError::Config { file: log.display().to_string(), message: e.to_string() })?;
        Ok(demo_report(&metrics, &c, &p, &v, &warnings, &log, Some(&mcap)))
    }

    /// Trial `trial` of a planar scenario on the rig's nodes on a simulated clock ([`run_graph_observed`], for
    /// `seconds` or the scenario's duration, packets under `key`), the controller's ticks written as the rig's tick
    /// log: `log`, and `mcap` beside it, as `rig controller --log --mcap` write them on the robot (waiting for the
    /// writer instead of dropping, as a simulated clock can). What `identify`, `validate` and `validate-sim` read
    /// of a run, made without a robot. A run that fails leaves no log.
    pub fn run_simulated_logged(
        ls: &LoadedScenario,
        trial: u32,
        seconds: Option<f64>,
        key: Option<Vec<u8>>,
        log: &Path,
        mcap: Option<&Path>,
    ) -> Result<GraphRun, RigError> {
        let create = TickLog::<TickRecord>::create(log, mcap);
        let mut ticks = create.map_err(io(format!("{}: cannot create", log.display())))?.waiting();
        let mut observe = |g: &SimGraph<MemLink>, node: usize, now: Nanos| {
            if let (1, Driver::Closed(c)) = (node, &g.driver) {
                Observer::after_tick(&mut ticks, &**c, node, now);
            }
        };
        let run = run_graph_observed(ls, trial, &RunOptions::default(), seconds, key, None, &mut observe);
        let closed = ticks.close();
        written(run, closed, log, mcap)
    }

    /// A simulated run's result and how its tick log's writing ended: a run that failed, or whose log could not be
    /// written, leaves no log (it can be run again, unlike a robot's run).
    fn written<T, E: Into<RigError>>(
        run: Result<T, E>,
        closed: Result<(), WriteFailure>,
        log: &Path,
        mcap: Option<&Path>,
    ) -> Result<T, RigError> {
        let run = run.map_err(Into::into).and_then(|r| {
            closed.map(|()| r).map_err(|failure| RigError::LogWrite { failure, outcome: "the log was removed".into() })
        });
        run.inspect_err(|_| remove_logs(log, mcap))
    }

    /// Removes a tick log a failed run left half-written.
    fn remove_logs(log: &Path, mcap: Option<&Path>) {
        let _ = std::fs::remove_file(log);
        if let Some(m) = mcap {
            let _ = std::fs::remove_file(m);
        }
    }

    /// [`run_simulated_logged`] of a 2-DOF scenario: the 2-DOF tick log.
    pub fn run_segment_simulated_logged(
        ls: &LoadedSegmentScenario,
        trial: u32,
        opts: &SegmentRunOptions,
        log: &Path,
        mcap: Option<&Path>,
    ) -> Result<SegmentGraphRun, RigError> {
        let create = TickLog::<SegmentTickRecord>::create(log, mcap);
        let mut ticks = create.map_err(io(format!("{}: cannot create", log.display())))?.waiting();
        let mut observe = |g: &SegmentGraph, node: usize, now: Nanos| {
            if node == 1 {
                Observer::after_tick(&mut ticks, &g.controller, node, now);
            }
        };
        let run = run_segment_graph_observed(ls, trial, opts, &mut observe);
        let closed = ticks.close();
        written(run, closed, log, mcap)
    }

    /// `softsmart rig demo --simulated-clock`: the same three nodes in one process on a simulated clock (no
    /// sleeping), over memory links, packets under the rig's key, trial `trial` of the scenario (its noise seed).
    /// It writes into `dir` (default: a folder of the system's temporary one) what the loopback demo writes, the
    /// controller's tick log `controller-log.csv` and `controller-log.mcap` ([`run_simulated_logged`]), and the
    /// simulator's `trace.csv` beside them; the report of [`demo`] names the three, its metrics from the trace (the
    /// plant's truth beside what the controller saw, as `softsmart simulate --trial TRIAL` gives them).
    pub fn demo_simulated(
        scenario: &Path,
        seconds: f64,
        trial: u32,
        dir: Option<&Path>,
        settings: Option<&Path>,
    ) -> Result<serde_json::Value, RigError> {
        demo_seconds(seconds)?;
        let key = Some(b"softsmart-simulated-demo-key".to_vec());
        let dir = dir.map_or_else(
            || std::env::temp_dir().join(format!("softsmart-rig-sim-{}", std::process::id())),
            Path::to_path_buf,
        );
        std::fs::create_dir_all(&dir).map_err(io(format!("{}: cannot create", dir.display())))?;
        let (log, mcap, trace) =
            (dir.join("controller-log.csv"), dir.join("controller-log.mcap"), dir.join("trace.csv"));
        let report = |metrics: &serde_json::Value, c: &NodeStats, p: &NodeStats, v: &NodeStats, ran: f64| {
            let mut r = demo_report(metrics, c, p, v, &[], &log, Some(&mcap));
            (r["trace"], r["seconds"]) = (serde_json::json!(trace), serde_json::json!(ran));
            r
        };
        if let Some(mut l) = load_if_segment(scenario)? {
            // Checked as the 2-DOF task takes them: a detector it refuses is refused naming the settings file.
            l.with_settings(settings, None)?;
            l.check_trial(trial)?;
            // The 2-DOF graph (`softsmart_sim::segment_run`): its metrics are `simulate`'s metrics.json.
            let ran = seconds.min(l.scenario.duration);
            let opts = SegmentRunOptions { seconds: Some(ran), key, ..Default::default() };
            let run = run_segment_simulated_logged(&l, trial, &opts, &log, Some(&mcap))?;
            run.trial.write_trace(&trace)?;
            let g = &run.graph;
            let drops = (g.controller.drops() + g.pressure.drops() + g.rig.drops()).total();
            let stat = |node: &str, i: usize, dropped: u64| NodeStats::of(node, &run.timing[i], 0, dropped, vec![]);
            let (mut c, mut p, v) = (stat("controller", 1, drops), stat("pressure", 2, 0), stat("virtual", 0, 0));
            c.latency_us = g.controller.latencies.quantiles();
            c.stalled_ticks = g.controller.task().stale_ticks;
            c.missed_deadlines = g.controller.missed();
            p.vent_ticks = g.pressure.vent_ticks;
            let metrics = serde_json::to_value(run.trial.metrics)
                .map_err(|e| RigError::Config { file: trace.display().to_string(), message: e.to_string() })?;
            return Ok(report(&metrics, &c, &p, &v, ran));
        }
        let mut ls = LoadedScenario::load(scenario)?;
        ls.scenario.settings = softsmart_sim::scenario::settings_with(ls.scenario.settings, settings, None)?;
        ls.check_trial(trial)?;
        let ran = seconds.min(ls.scenario.duration);
        let run = run_simulated_logged(&ls, trial, Some(ran), key, &log, Some(&mcap))?;
        softsmart_data::write_trace_csv(&trace, &run.result.trace)?;
        let g = &run.graph;
        let stat = |node: &str, i: usize, dropped: u64| NodeStats::of(node, &run.timing[i], 0, dropped, vec![]);
        let drops = g.drops().total();
        let (mut c, mut p, v) = (stat("controller", 1, drops), stat("pressure", 2, 0), stat("virtual", 0, 0));
        if let softsmart_sim::runner::Driver::Closed(ctl) = &g.driver {
            c.latency_us = ctl.latencies.quantiles();
            c.stalled_ticks = ctl.task().stale_ticks;
            c.missed_deadlines = ctl.missed();
        }
        p.vent_ticks = g.pressure.vent_ticks;
        let metrics = serde_json::to_value(run.result.metrics)
            .map_err(|e| RigError::Config { file: trace.display().to_string(), message: e.to_string() })?;
        Ok(report(&metrics, &c, &p, &v, ran))
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// A simulated run whose tick log could not be written leaves no log, as a failed run does, and says so.
        #[test]
        fn a_simulated_run_with_a_failed_log_leaves_none() {
            let dir = std::env::temp_dir().join(format!("softsmart-written-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let (log, mcap) = (dir.join("log.csv"), dir.join("log.mcap"));
            let make = || [&log, &mcap].iter().for_each(|p| std::fs::write(p, "t\n").unwrap());
            make();
            let failure = crate::ticklog::WriteFailure {
                file: log.clone(),
                tick: 7,
                t: 0.07,
                lost: 3,
                error: std::io::ErrorKind::StorageFull.into(),
            };
            let e = written(Ok::<_, RigError>(1), Err(failure), &log, Some(&mcap)).unwrap_err().to_string();
            assert!(e.contains("log.csv: could not write tick 7 (t = 0.07 s) or the 2 after it"), "{e}");
            assert!(e.ends_with("the log was removed"), "{e}");
            assert!(!log.exists() && !mcap.exists());
            make();
            assert_eq!(written(Ok::<_, RigError>(1), Ok(()), &log, Some(&mcap)).unwrap(), 1);
            assert!(log.exists() && mcap.exists(), "a whole log is kept");
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
