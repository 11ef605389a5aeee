//! The one control task every runner uses (simulator, replay, the rig's controller node, the tests): reference
//! sampling (absolute, or relative to the first pose, the arm at rest), the controller's `step` (velocity
//! estimation inside it), the safety gates and the telemetry. No clock, no I/O, no allocation: the caller
//! passes the time, the latest pose and pressures, and sends the command it returns.
//!
//! Gates (SPEC §7): no pose yet, or a pose older than `pose_timeout` → the vent pressure on every chamber,
//! [`TaskStatus::StalePose`]; a failed step (non-finite input, time not advancing, an unusable lever) → the vent
//! pressure, [`TaskStatus::StepFailed`] with the error; the command itself is clamped by the controller to the
//! pressure limits (the clamp is in the telemetry) and again, independently, by the pressure node.

use serde::{Deserialize, Serialize};

use crate::excitation::{Multisine, MultisineSignal};
use crate::{
    AnyController, Command, ControlError, Controller, ControllerKind, Measurement, RefSample, Reference, Settings,
    Telemetry,
};

/// Where θ_d(t) is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceOrigin {
    /// θ_d as written.
    Absolute,
    /// θ_d offset by the first measured θ (the arm at rest when the run starts): what a rig can know.
    FirstPose,
}

/// The task's gates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSettings {
    /// A pose older than this stops control (s).
    pub pose_timeout: f64,
    /// Pressure commanded on every chamber when control stops (MPa).
    pub p_vent: f64,
    /// Where θ_d is measured from.
    pub origin: ReferenceOrigin,
}

impl Default for TaskSettings {
    fn default() -> Self {
        Self { pose_timeout: 0.05, p_vent: 0.006, origin: ReferenceOrigin::FirstPose }
    }
}

/// A pose as the capture delivered it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// When it was received (s, the task's clock).
    pub received: f64,
    /// θ (rad).
    pub theta: f64,
    /// ψ (rad).
    pub psi: f64,
}

/// How a tick went.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskStatus {
    /// Controlled.
    Ok,
    /// No pose, or one older than the timeout: vented.
    StalePose {
        /// Its age (s); infinite without any pose.
        age: f64,
    },
    /// The controller refused the step: vented.
    StepFailed(ControlError),
}

/// One tick's result.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskOutput {
    /// Pressures to send (MPa).
    pub command: [f64; 3],
    /// θ_d(t) as tracked (origin applied).
    pub reference: RefSample,
    /// Time since the task's first tick (s): the reference's time.
    pub t: f64,
    /// The pose used.
    pub pose: Option<Pose>,
    /// The controller's telemetry, when it stepped.
    pub telemetry: Option<Telemetry>,
    /// The controller's own command (with its clamp and p1 before the clamp), when it stepped.
    pub controller_command: Option<Command>,
    /// How the tick went.
    pub status: TaskStatus,
}

/// What drives chamber 1. The closed-loop variant is the larger by far; a task holds one drive and nothing stores
/// many, so it is kept inline rather than boxed, as the 2-DOF task's (`crate::segment`).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
enum Drive {
    /// A controller closing the loop on the pose.
    Closed(AnyController),
    /// The identification excitation, open loop: chamber 1 of the multisine (`crate::excitation`), chambers 2
    /// and 3 at `p_min` (MPa), as the paper's controller holds them.
    Excitation { signal: MultisineSignal, p_min: f64 },
}

/// The control task.
#[derive(Debug, Clone)]
pub struct ControlTask {
    drive: Drive,
    reference: Option<Reference>,
    settings: TaskSettings,
    offset: Option<f64>,
    start: Option<f64>,
    /// Ticks vented for a stale pose.
    pub stale_ticks: u64,
    /// Ticks vented for a failed step.
    pub failed_ticks: u64,
}

impl ControlTask {
    /// Controller `kind` with `settings`, tracking `reference` (none: hold the origin).
    pub fn new(
        kind: ControllerKind,
        settings: &Settings,
        reference: Option<Reference>,
        task: TaskSettings,
    ) -> Result<Self, ControlError> {
        Self::check_task(&task)?;
        Ok(Self {
            drive: Drive::Closed(AnyController::new(kind, settings)?),
            reference,
            settings: task,
            offset: None,
            start: None,
            stale_ticks: 0,
            failed_ticks: 0,
        })
    }

    /// The identification excitation `x` on chamber 1, open loop, at the control period of `settings` and within
    /// its pressure limits (chambers 2 and 3 at `limits.p_min`): its commands from the first tick, then the vent
    /// pressure once it has ended. The task's gates stay, as for the 2-DOF excitation (`crate::SegmentTask`): with
    /// no fresh pose the chambers are vented (the log would have no pose to fit), and θ_d is the first pose.
    pub fn excitation(x: Multisine, settings: &Settings, task: TaskSettings) -> Result<Self, ControlError> {
        Self::check_task(&task)?;
        settings.validate()?;
        x.check_limits(&settings.limits)?;
        Ok(Self {
            drive: Drive::Excitation {
                signal: MultisineSignal::new(x, settings.period)?,
                p_min: settings.limits.p_min,
            },
            reference: None,
            settings: TaskSettings { origin: ReferenceOrigin::FirstPose, ..task },
            offset: None,
            start: None,
            stale_ticks: 0,
            failed_ticks: 0,
        })
    }

    /// Whether this task runs the open-loop excitation.
    pub fn is_excitation(&self) -> bool {
        matches!(self.drive, Drive::Excitation { .. })
    }

    fn check_task(task: &TaskSettings) -> Result<(), ControlError> {
        if !(task.pose_timeout.is_finite() && task.pose_timeout > 0.0) {
            return Err(ControlError::InvalidSetting {
                field: "task.pose_timeout",
                value: task.pose_timeout,
                expected: "a timeout > 0 s",
            });
        }
        if !(task.p_vent.is_finite() && task.p_vent >= 0.0) {
            return Err(ControlError::InvalidSetting {
                field: "task.p_vent",
                value: task.p_vent,
                expected: "a pressure >= 0 MPa",
            });
        }
        Ok(())
    }

    /// The gates.
    pub fn settings(&self) -> &TaskSettings {
        &self.settings
    }

    fn vent(&self) -> [f64; 3] {
        [self.settings.p_vent; 3]
    }

    /// One tick at `now` (s) with the latest pose and measured pressures; `reference` overrides θ_d (replay
    /// feeds the logged one).
    pub fn step(
        &mut self,
        now: f64,
        pose: Option<Pose>,
        pressures: [f64; 3],
        reference: Option<RefSample>,
    ) -> TaskOutput {
        let start = *self.start.get_or_insert(now);
        let t = now - start;
        let origin = self.offset.unwrap_or(0.0);
        let sample = |offset: f64, r: &Option<Reference>| -> RefSample {
            match (reference, r) {
                (Some(r), _) => r,
                (None, Some(r)) => {
                    let mut s = r.sample(t);
                    s.theta += offset;
                    s
                }
                (None, None) => RefSample { theta: offset, ..RefSample::default() },
            }
        };
        let fresh = pose.filter(|p| now - p.received <= self.settings.pose_timeout);
        let Some(p) = fresh else {
            self.stale_ticks += 1;
            let age = pose.map_or(f64::INFINITY, |p| now - p.received);
            return TaskOutput {
                command: self.vent(),
                reference: sample(origin, &self.reference),
                t,
                pose,
                telemetry: None,
                controller_command: None,
                status: TaskStatus::StalePose { age },
            };
        };
        let offset = *self.offset.get_or_insert(match self.settings.origin {
            ReferenceOrigin::Absolute => 0.0,
            ReferenceOrigin::FirstPose => p.theta,
        });
        let r = sample(offset, &self.reference);
        let vent = self.vent();
        let controller = match &mut self.drive {
            Drive::Closed(c) => c,
            Drive::Excitation { signal, p_min } => {
                let command = signal.pressures(t).map_or(vent, |x| [x[0], *p_min, *p_min]);
                return TaskOutput {
                    command,
                    reference: r,
                    t,
                    pose: Some(p),
                    telemetry: None,
                    controller_command: None,
                    status: TaskStatus::Ok,
                };
            }
        };
        let m = Measurement { t: now, theta: p.theta, psi: p.psi, pressures };
        match controller.step(&m, &r) {
            Ok(o) => TaskOutput {
                command: o.command.pressures,
                reference: r,
                t,
                pose: Some(p),
                telemetry: Some(o.telemetry),
                controller_command: Some(o.command),
                status: TaskStatus::Ok,
            },
            Err(e) => {
                self.failed_ticks += 1;
                TaskOutput {
                    command: self.vent(),
                    reference: r,
                    t,
                    pose: Some(p),
                    telemetry: None,
                    controller_command: None,
                    status: TaskStatus::StepFailed(e),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ReferenceSpec;

    fn task(origin: ReferenceOrigin) -> ControlTask {
        let r = Reference::new(ReferenceSpec::Ramp { theta0: 0.0, rate: -0.01, start: 0.0 }).unwrap();
        ControlTask::new(
            ControllerKind::Smart,
            &Settings::default(),
            Some(r),
            TaskSettings { origin, ..TaskSettings::default() },
        )
        .unwrap()
    }

    #[test]
    fn reference_is_taken_from_the_first_pose_or_as_written() {
        let p = |t: f64| Some(Pose { received: t, theta: -0.2, psi: 5.3 });
        let mut a = task(ReferenceOrigin::FirstPose);
        let o = a.step(10.0, p(10.0), [0.006; 3], None);
        assert_eq!(o.status, TaskStatus::Ok);
        assert_eq!((o.t, o.reference.theta), (0.0, -0.2));
        let o = a.step(11.0, p(11.0), [0.006; 3], None);
        assert!((o.t - 1.0).abs() < 1e-12 && (o.reference.theta + 0.21).abs() < 1e-12, "{o:?}");
        let mut b = task(ReferenceOrigin::Absolute);
        assert_eq!(b.step(10.0, p(10.0), [0.006; 3], None).reference.theta, 0.0);
        // A given reference overrides the task's own.
        let given = RefSample { theta: -0.3, theta_dot: 0.0, theta_ddot: 0.0 };
        assert_eq!(b.step(10.01, p(10.01), [0.006; 3], Some(given)).reference, given);
    }

    /// The planar excitation commands chamber 1 of the multisine from the first tick, chambers 2 and 3 at p_min,
    /// vents once it has ended and with no fresh pose, and refuses pressures outside the limits.
    #[test]
    fn the_excitation_task_commands_chamber_one_then_vents() {
        let s = Settings::default();
        let x = Multisine { period: 10.0, harmonics: 3, periods: 1, rest: 1.0, fade: 1.0, ..Multisine::default() };
        let signal = MultisineSignal::new(x, s.period).unwrap();
        let mut task = ControlTask::excitation(x, &s, TaskSettings::default()).unwrap();
        assert!(task.is_excitation());
        let pose = |t: f64| Some(Pose { received: t, theta: -0.1, psi: 5.3 });
        let mut varied = 0.0f64;
        for i in 0..1200 {
            let now = 100.0 + 0.01 * f64::from(i);
            let o = task.step(now, pose(now), [0.006; 3], None);
            assert_eq!(o.status, TaskStatus::Ok);
            let want = signal.pressures(o.t).map_or([s.limits.p_min; 3], |p| [p[0], s.limits.p_min, s.limits.p_min]);
            assert_eq!(o.command, want, "t = {}", o.t);
            assert!(o.telemetry.is_none() && o.reference.theta == -0.1);
            varied = varied.max((o.command[0] - 0.1).abs());
        }
        assert!(varied > 0.05, "chamber 1 swept the range: {varied}");
        assert_eq!(task.step(112.5, pose(100.0), [0.006; 3], None).command, [0.006; 3], "a stale pose vents");
        let high = Multisine { p_high: 1.0, ..x };
        assert!(matches!(
            ControlTask::excitation(high, &s, TaskSettings::default()),
            Err(ControlError::InvalidSetting { field: "excitation.p_high", .. })
        ));
    }

    #[test]
    fn stale_poses_and_failed_steps_vent() {
        let mut a = task(ReferenceOrigin::FirstPose);
        let o = a.step(0.0, None, [0.006; 3], None);
        assert_eq!(o.command, [0.006; 3]);
        assert!(matches!(o.status, TaskStatus::StalePose { age } if age.is_infinite()));
        let old = Some(Pose { received: 0.0, theta: -0.2, psi: 5.3 });
        assert!(matches!(a.step(0.06, old, [0.006; 3], None).status, TaskStatus::StalePose { .. }));
        let ok = Some(Pose { received: 0.1, theta: -0.2, psi: 5.3 });
        assert_eq!(a.step(0.1, ok, [0.006; 3], None).status, TaskStatus::Ok);
        let nan = Some(Pose { received: 0.11, theta: f64::NAN, psi: 5.3 });
        let o = a.step(0.11, nan, [0.006; 3], None);
        assert!(matches!(o.status, TaskStatus::StepFailed(ControlError::NonFiniteMeasurement { .. })), "{o:?}");
        assert_eq!(o.command, [0.006; 3]);
        assert_eq!((a.stale_ticks, a.failed_ticks), (2, 1));
    }
}
