//! Scenarios: one TOML file per experiment and controller (unknown fields rejected).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use softsmart_control::{ControllerKind, ReferenceSpec, Settings, reference::Reference};

use crate::capture::CaptureParams;
use crate::error::{SimError, check};
use crate::obstacle::ObstacleSpec;
use crate::plant::PlantParams;

/// What drives chamber 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Drive {
    /// Baseline SMC.
    Smc,
    /// SMC + NDOB, no switching.
    SmcNdob,
    /// SMART.
    Smart,
    /// An open-loop pressure command (`pressure_command`).
    OpenLoop,
}

impl Drive {
    /// The controller, if closed loop.
    pub fn controller(self) -> Option<ControllerKind> {
        match self {
            Drive::Smc => Some(ControllerKind::Smc),
            Drive::SmcNdob => Some(ControllerKind::SmcNdob),
            Drive::Smart => Some(ControllerKind::Smart),
            Drive::OpenLoop => None,
        }
    }

    /// Name as in file names and summaries.
    pub fn name(self) -> &'static str {
        match self.controller() {
            Some(k) => k.name(),
            None => "open-loop",
        }
    }
}

/// An open-loop chamber-1 pressure command (MPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum PressureCommand {
    /// Linear from `from` to `to` (MPa) over `duration` (s), then held.
    Ramp {
        /// Start (MPa).
        from: f64,
        /// End (MPa).
        to: f64,
        /// Duration (s).
        duration: f64,
    },
    /// A CSV file `t,p1` (s, MPa), relative to the scenario file; linear between points.
    File {
        /// Path.
        path: PathBuf,
    },
}

/// A scenario as written in `scenarios/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Experiment name: `free`, `stiff`, `grape`, `sweep-<gain>-<value>`, `ramp`, `excitation`, ….
    pub experiment: String,
    /// What drives chamber 1.
    pub controller: Drive,
    /// Trials, each with its own noise seed (seed, seed + 1, …).
    #[serde(default = "three")]
    pub trials: u32,
    /// Seed of the first trial: an integer, or a string of one for a seed beyond TOML's integers (2⁶³ − 1), as a
    /// study's trial can have ([`seed_format`]).
    #[serde(default = "one", with = "seed_format")]
    pub seed: u64,
    /// Duration (s).
    pub duration: f64,
    /// θ_d; with `reference_relative_to_rest` its angles are offsets from the plant's rest angle.
    #[serde(default)]
    pub reference: Option<ReferenceSpec>,
    /// Start θ_d at the plant's rest angle (as the `0531` runs started it at the measured θ).
    #[serde(default)]
    pub reference_relative_to_rest: bool,
    /// Initial bending angle (rad), held statically by chamber 1; the rest angle at p_min if absent.
    #[serde(default)]
    pub initial_theta: Option<f64>,
    /// Open-loop pressure command (with `controller = "open-loop"`).
    #[serde(default)]
    pub pressure_command: Option<PressureCommand>,
    /// The identification excitation (with `controller = "open-loop"`, instead of a `[pressure_command]`): chamber 1
    /// of the multisine, run by the rig's own control task (`softsmart_control::ControlTask::excitation`), so
    /// `softsmart rig controller` runs the same file on a robot.
    #[serde(default)]
    pub excitation: Option<softsmart_control::excitation::Multisine>,
    /// The controller's settings (its nominal model, gains, thresholds).
    #[serde(default)]
    pub settings: Settings,
    /// The plant's true parameters.
    #[serde(default)]
    pub plant: PlantParams,
    /// Motion capture and pressure sensing.
    #[serde(default)]
    pub capture: CaptureParams,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
}

fn three() -> u32 {
    3
}
fn one() -> u64 {
    1
}

/// A loaded scenario with its file's folder (for relative paths).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedScenario {
    /// The scenario.
    pub scenario: Scenario,
    /// Its file.
    pub file: PathBuf,
    /// The open-loop command's points (t s, p1 MPa), read at load time.
    pub command_points: Option<Vec<(f64, f64)>>,
}

impl Scenario {
    /// The plant's state at the start: at rest with every chamber at p_min, or at `initial_theta` held
    /// statically by chamber 1.
    pub fn initial_state(&self) -> crate::State {
        let plant = &self.plant;
        let reg = plant.regulator;
        let rest = self.initial_theta.unwrap_or_else(|| plant.rest_angle());
        let p1 = if self.initial_theta.is_some() { plant.holding_pressure(rest) } else { reg.p_min };
        crate::State { theta: rest, theta_dot: 0.0, p: [p1, reg.p_min, reg.p_min] }
    }

    /// Parses TOML; `file` labels errors.
    pub fn from_toml(file: &str, text: &str) -> Result<Self, SimError> {
        toml::from_str(text).map_err(|e| {
            // A 2-DOF scenario's first field (`dof`) is unknown here: say what the file is instead.
            let message = match toml::from_str::<toml::Table>(text) {
                Ok(t) if t.contains_key("dof") => {
                    "a 2-DOF scenario (it sets `dof`): expected a planar one, the only kind this command runs".into()
                }
                _ => e.to_string(),
            };
            SimError::Scenario { file: file.into(), message }
        })
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        if let Some(t) = self.initial_theta {
            check("initial_theta", t, (-1.5..=0.0).contains(&t), "an angle in [-1.5, 0] rad")?;
        }
        if !(1..=100).contains(&self.trials) {
            return Err(SimError::InvalidParameter {
                field: "trials".into(),
                value: self.trials as f64,
                expected: "1 to 100 trials",
            });
        }
        self.settings.validate().map_err(SimError::Settings)?;
        check_duration(self.duration, self.settings.period)?;
        self.plant.validate()?;
        self.capture.validate()?;
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(i)?;
        }
        let scenario_error = |message: String| SimError::Scenario { file: String::new(), message };
        if let Some(x) = &self.excitation {
            // As the rig reads the file (`softsmart_rig::runtime::ControlSpec`).
            softsmart_control::excitation::check_drive_tables(
                self.controller == Drive::OpenLoop,
                self.reference.is_some(),
                true,
            )
            .map_err(|m| scenario_error(m.into()))?;
            if self.pressure_command.is_some() {
                return Err(scenario_error(
                    "[excitation] and [pressure_command]: an open-loop scenario runs one of them".into(),
                ));
            }
            x.validate(self.settings.period)
                .and_then(|()| x.check_limits(&self.settings.limits))
                .map_err(|e| scenario_error(e.to_string()))?;
            return Ok(());
        }
        match (self.controller, &self.reference, &self.pressure_command) {
            (Drive::OpenLoop, _, None) => {
                return Err(scenario_error(
                    "controller = \"open-loop\" needs a [pressure_command] or an [excitation]".into(),
                ));
            }
            (Drive::OpenLoop, _, Some(PressureCommand::Ramp { from, to, duration })) => {
                check("pressure_command.from", *from, *from >= 0.0, "a pressure >= 0 MPa")?;
                check("pressure_command.to", *to, *to >= 0.0, "a pressure >= 0 MPa")?;
                check("pressure_command.duration", *duration, *duration > 0.0, "a duration > 0 s")?;
            }
            (Drive::OpenLoop, _, Some(PressureCommand::File { .. })) => {}
            (_, None, _) => {
                return Err(scenario_error("a closed-loop scenario needs a [reference]".into()));
            }
            (_, Some(r), _) => {
                Reference::new(r.clone()).map_err(|e| scenario_error(format!("reference: {e}")))?;
            }
        }
        Ok(())
    }
}

/// A run's duration: at least one control period (a shorter one has no tick, and took the executor's end time
/// below zero), at most an hour.
pub(crate) fn check_duration(duration: f64, period: f64) -> Result<(), SimError> {
    check(
        "duration",
        duration,
        duration >= period && duration <= 3600.0,
        "a duration in [period, 3600] s: at least one control period",
    )
}

/// Reads controller settings from a TOML file (unknown fields rejected) over the defaults and validates them; errors
/// name the file.
pub fn load_settings(path: &Path) -> Result<Settings, SimError> {
    load_settings_over(&Settings::default(), path)
}

/// Reads a settings file over `base` (a scenario's `[settings]`, a command's defaults): what the file gives replaces
/// the base's, what it leaves out stays the base's ([`softsmart_control::settings_file`]); validated, and errors name
/// the file (and, for what the file itself cannot hold, its line).
pub fn load_settings_over(base: &Settings, path: &Path) -> Result<Settings, SimError> {
    settings_file(base, path, Settings::validate)
}

/// Reads a settings file over `base` that will run on `model` (a model file given beside it), and validates it so:
/// the result's `[model]` is `model`'s, whatever the base's or the file's, so that what the settings ask of the model
/// (a `change` detector's `discount = "trials"` needs the trials' spread) is checked against the model they will run
/// on.
pub fn load_settings_for(base: &Settings, path: &Path, model: &softsmart_model::Model) -> Result<Settings, SimError> {
    let s = settings_file(base, path, |s: &Settings| Settings { model: *model, ..*s }.validate())?;
    Ok(Settings { model: *model, ..s })
}

/// The settings file at `path` over `base`, checked with `check`; errors name the file.
fn settings_file(
    base: &Settings,
    path: &Path,
    check: impl Fn(&Settings) -> Result<(), softsmart_control::ControlError>,
) -> Result<Settings, SimError> {
    let file = path.display().to_string();
    let err = |message: String| SimError::Scenario { file: file.clone(), message };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read settings: {e}")))?;
    let s = softsmart_control::settings_file::layered(base, &text).map_err(|e| err(e.to_string()))?;
    check(&s).map_err(|e| err(invalid_setting(&text, "", &e)))?;
    Ok(s)
}

/// "invalid settings: …" of `e`, with the line at which `text` writes its field (under `prefix`: `settings.` in a
/// scenario), if it does.
pub(crate) fn invalid_setting(text: &str, prefix: &str, e: &softsmart_control::ControlError) -> String {
    softsmart_control::settings_file::at_setting_line(text, prefix, e, format!("invalid settings: {e}"))
}

/// `e`'s message, with the line at which `text` writes its field if it is a parameter out of its range.
pub(crate) fn with_line(text: &str, e: &SimError) -> String {
    match e {
        SimError::InvalidParameter { field, .. } => softsmart_control::settings_file::at_line(text, field, e),
        _ => e.to_string(),
    }
}

/// Reads a TOML file of `what` (unknown fields rejected) and validates it with `check`; errors name the file.
fn load_toml<T: serde::de::DeserializeOwned, E: std::fmt::Display>(
    path: &Path,
    what: &str,
    check: impl Fn(&T) -> Result<(), E>,
) -> Result<T, SimError> {
    let file = path.display().to_string();
    let err = |message: String| SimError::Scenario { file: file.clone(), message };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read {what}: {e}")))?;
    let v: T = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
    check(&v).map_err(|e| err(format!("invalid {what}: {e}")))?;
    Ok(v)
}

/// `base` with the file at `settings` over it ([`load_settings_over`]: what the file gives replaces the base's, the
/// rest stays) and their nominal model replaced by the file at `model`, each if given (a command's `--settings` and
/// `--model`). A settings file given with a model file is checked on that model ([`load_settings_for`]).
pub fn settings_with(base: Settings, settings: Option<&Path>, model: Option<&Path>) -> Result<Settings, SimError> {
    let model = model.map(load_model).transpose()?;
    let s = match (settings, &model) {
        (Some(p), Some(m)) => load_settings_for(&base, p, m)?,
        (Some(p), None) => load_settings_over(&base, p)?,
        (None, _) => base,
    };
    Ok(Settings { model: model.unwrap_or(s.model), ..s })
}

/// Reads a model file (TOML of `softsmart_model::Model`, as `identify` writes it) and validates it.
pub fn load_model(path: &Path) -> Result<softsmart_model::Model, SimError> {
    load_toml(path, "model", softsmart_model::Model::validate)
}

/// Reads a robot's geometry (`identify --geometry`): a model file's `[geometry]`, or a TOML of the geometry's own
/// fields (mass, length, l_tri, width, gravity; any left out the authors'), checked with the default offset (the
/// triangle must leave the half chord positive); errors name the file.
pub fn load_geometry(path: &Path) -> Result<softsmart_model::Geometry, SimError> {
    let is_model = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
        .is_some_and(|t| t.contains_key("geometry"));
    if is_model {
        return Ok(load_model(path)?.geometry);
    }
    let check =
        |g: &softsmart_model::Geometry| softsmart_model::Model { geometry: *g, ..Default::default() }.validate();
    load_toml(path, "geometry", check)
}

/// Reads plant parameters (TOML of a scenario's `[plant]` table) and validates them.
pub fn load_plant(path: &Path) -> Result<PlantParams, SimError> {
    load_toml(path, "plant parameters", PlantParams::validate)
}

/// Trial `trial` of the scenario in `file`, which has `trials`: refused beyond them, naming the file and the range.
pub(crate) fn check_trial(file: &str, trial: u32, trials: u32) -> Result<(), SimError> {
    if trial < trials {
        return Ok(());
    }
    let last = trials.saturating_sub(1);
    let message = format!("trial {trial}: the scenario has {trials} trials (0 to {last})");
    Err(SimError::Scenario { file: file.to_string(), message })
}

impl LoadedScenario {
    /// Whether it has trial `trial` (each trial its own noise seed): refused naming the file and its trials.
    pub fn check_trial(&self, trial: u32) -> Result<(), SimError> {
        check_trial(&self.file.display().to_string(), trial, self.scenario.trials)
    }

    /// Runs the scenario on `plant` (a `--plant` file, a fitted plant: the robot's), its own bending plane ψ kept.
    pub fn set_plant(&mut self, plant: &PlantParams) {
        self.scenario.plant = PlantParams { psi: self.scenario.plant.psi, ..*plant };
    }

    /// Reads, parses and validates a scenario file (errors name the file).
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let file = path.display().to_string();
        let err = |message: String| SimError::Scenario { file: file.clone(), message };
        let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let text = String::from_utf8(bytes).map_err(|_| err("not UTF-8 text: expected a TOML scenario".into()))?;
        let scenario = Scenario::from_toml(&file, &text)?;
        // A value out of its range is named with its line, as the parser names a field it cannot read.
        scenario.validate().map_err(|e| match e {
            SimError::Scenario { message, .. } => err(message),
            SimError::Settings(e) => err(invalid_setting(&text, "settings.", &e)),
            other => err(with_line(&text, &other)),
        })?;
        let command_points = match &scenario.pressure_command {
            Some(PressureCommand::File { path: p }) => {
                let full = path.parent().unwrap_or(Path::new(".")).join(p);
                let text = std::fs::read_to_string(&full).map_err(|e| err(format!("{}: {e}", full.display())))?;
                let spec = ReferenceSpec::piecewise_from_csv(&full.display().to_string(), &text)
                    .map_err(|e| err(e.to_string()))?;
                match spec {
                    ReferenceSpec::Piecewise { points } => Some(points),
                    _ => unreachable!("piecewise_from_csv returns a piecewise reference"),
                }
            }
            _ => None,
        };
        Ok(Self { scenario, file: path.to_path_buf(), command_points })
    }
}

/// A seed in a scenario file: TOML's integers are signed 64-bit, and a study draws its trials' seeds from all of
/// u64, so one beyond i64::MAX is written as a string of its digits (`seed = "10451216379200822465"`) and read back
/// from either form.
pub mod seed_format {
    use serde::{Deserializer, Serializer};

    /// An integer where TOML holds it, else the string of its digits.
    pub fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
        match i64::try_from(*seed) {
            Ok(v) => s.serialize_i64(v),
            Err(_) => s.serialize_str(&seed.to_string()),
        }
    }

    /// An integer ≥ 0, or a string of the digits of one up to 2⁶⁴ − 1.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        d.deserialize_any(SeedVisitor)
    }

    struct SeedVisitor;

    impl serde::de::Visitor<'_> for SeedVisitor {
        type Value = u64;

        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a seed: an integer from 0 to 18446744073709551615, or a string of its digits")
        }

        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }

        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }

        fn visit_str<E: serde::de::Error>(self, t: &str) -> Result<u64, E> {
            t.parse().map_err(|_| E::invalid_value(serde::de::Unexpected::Str(t), &self))
        }
    }
}
