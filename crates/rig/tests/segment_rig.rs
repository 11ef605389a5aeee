//! The 2-DOF segment on the rig's processes (issue 13, item 5): the virtual rig in 2-DOF, the pressure node
//! driving all three chambers, and the 2-DOF controller node, each on CLOCK_MONOTONIC over loopback UDP in its own
//! thread, as `softsmart rig virtual|pressure|controller` run them: 2 s of the circle scenario, and 3 s of the
//! identification excitation; and 3 s of the planar arm's identification excitation on the same processes.

use std::path::{Path, PathBuf};

use softsmart_rig::runtime::{self, Ports, RigConfig};

/// The tests of this file run one at a time: `Ports::free` finds ports free when it looks, and two runs looking
/// at once would find the same ones.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `scenario` on the three processes (virtual rig, pressure node, controller) over loopback UDP for
/// `seconds`, the pressure node 0.5 s longer, the controller writing its CSV tick log to `log` (and MCAP to `mcap`).
/// One run at a time (`ONE_AT_A_TIME`). Returns the three nodes' statistics: controller, pressure node, rig.
fn run_processes(
    scenario: &Path,
    seconds: f64,
    log: &Path,
    mcap: Option<&Path>,
) -> (runtime::NodeStats, runtime::NodeStats, runtime::NodeStats) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let ports = Ports::free().unwrap();
    let cfg = RigConfig::new(scenario.to_path_buf(), ports.0, seconds);
    let (v, p) = (cfg.clone(), cfg.clone());
    let rig = std::thread::spawn(move || runtime::run_virtual(&v).unwrap());
    let press = std::thread::spawn(move || {
        let backend = runtime::virtual_backend(&p).unwrap();
        runtime::run_pressure(&p, backend, p.seconds + 0.5).unwrap().0
    });
    std::thread::sleep(std::time::Duration::from_millis(100));
    let c = RigConfig { log: Some(log.to_path_buf()), mcap: mcap.map(Path::to_path_buf), ..cfg };
    let controller = runtime::run_controller(&c).unwrap();
    (controller, press.join().unwrap(), rig.join().unwrap())
}

#[test]
fn the_2dof_segment_runs_on_the_rig_processes() {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/circle-smart.toml");
    let spec = runtime::ControlSpec::from_scenario(&scenario).unwrap();
    assert!(spec.segment.is_some() && spec.reference.is_none(), "a 2-DOF scenario");
    let log = std::env::temp_dir().join(format!("softsmart-segment-rig-{}.csv", std::process::id()));
    let mcap = log.with_extension("mcap");
    let (controller, press, rig) = run_processes(&scenario, 2.0, &log, Some(&mcap));
    // 100 Hz for 2 s; poses arrive from the first frames on (a few ticks may run before the first).
    assert!(controller.ticks >= 180, "{controller:?}");
    assert!(controller.stalled_ticks <= 10, "{controller:?}");
    assert_eq!(controller.dropped_packets, 0, "{controller:?}");
    // The pressure node runs 0.5 s past the controller, venting once its commands are 0.1 s old: 40 ticks, and a
    // few before the first command.
    assert!(press.ticks >= 230 && press.vent_ticks <= 50, "{press:?}");
    assert!(rig.ticks > 0 && rig.dropped_packets == 0, "{rig:?}");
    // The controller's tick log: one row per controlled tick, the measured pose near the reference at rest.
    let mut r = csv::Reader::from_path(&log).unwrap();
    let rows: Vec<softsmart_nodes::SegmentTickRecord> = r.deserialize().map(|x| x.unwrap()).collect();
    assert!(rows.len() >= 180 && rows.len() <= 202, "{} rows", rows.len());
    let controlled: Vec<_> = rows.iter().filter(|x| x.status == 0).collect();
    assert!(controlled.len() >= 180, "{} controlled", controlled.len());
    for x in &controlled {
        let e = (x.theta_x - x.theta_x_d).hypot(x.theta_y - x.theta_y_d);
        assert!(e < 0.05 && x.mode == 0, "{x:?}");
    }
    // The MCAP log holds the same ticks, one JSON message each on /softsmart/segment_tick.
    let bytes = std::fs::read(&mcap).unwrap();
    let messages: Vec<softsmart_nodes::SegmentTickRecord> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            assert_eq!(m.channel.topic, "/softsmart/segment_tick");
            serde_json::from_slice(&m.data).unwrap()
        })
        .collect();
    assert_eq!(messages.len(), rows.len());
    assert!(messages.iter().zip(&rows).all(|(a, b)| a.t == b.t && a.mode == b.mode && a.status == b.status));
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_file(&mcap);
}

/// The identification excitation on the rig's processes (`scenarios/excitation-segment.toml`, open loop) for 3 s:
/// the controller runs the excitation task (no controller), every controlled tick sends the signal's commands at
/// the tick's time, the measured pressures fill toward the middle pressure during the rest, and the tick log is a
/// 2-DOF log that `identify --dof 2` reads.
#[test]
fn the_excitation_runs_on_the_rig_processes() {
    use softsmart_control::excitation::MultisineSignal;
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/excitation-segment.toml");
    let spec = runtime::ControlSpec::from_scenario(&scenario).unwrap();
    let x = spec.segment.as_ref().and_then(|s| s.excitation).expect("an excitation");
    assert!(spec.kind.is_none() && spec.segment.as_ref().is_some_and(|s| s.reference.is_none()), "{spec:?}");
    let signal = MultisineSignal::new(x, spec.settings.period).unwrap();
    let log = std::env::temp_dir().join(format!("softsmart-excitation-rig-{}.csv", std::process::id()));
    let (controller, press, _) = run_processes(&scenario, 3.0, &log, None);
    assert!(controller.ticks >= 280 && controller.stalled_ticks <= 10, "{controller:?}");
    assert!(press.ticks >= 330, "{press:?}");
    let mut r = csv::Reader::from_path(&log).unwrap();
    let rows: Vec<softsmart_nodes::SegmentTickRecord> = r.deserialize().map(|x| x.unwrap()).collect();
    let controlled: Vec<_> = rows.iter().filter(|x| x.status == 0).collect();
    assert!(controlled.len() >= 270, "{} controlled", controlled.len());
    for t in &controlled {
        let want = signal.pressures(t.t).expect("within the excitation");
        assert_eq!([t.p1_cmd, t.p2_cmd, t.p3_cmd], want, "t = {}", t.t);
        assert_eq!(t.mode, 0);
    }
    // The regulators (fill τ 0.9 s) take the chambers from p_min toward the middle pressure during the 2-s rest.
    let mid = 0.5 * (x.p_low + x.p_high);
    let at_rest_end = controlled.iter().rev().find(|t| t.t < x.rest).unwrap();
    assert!(
        [at_rest_end.p1, at_rest_end.p2, at_rest_end.p3].iter().all(|p| (0.7 * mid..=mid).contains(p)),
        "{at_rest_end:?}"
    );
    let l = softsmart_data::read_segment_log(&log).unwrap();
    assert_eq!(l.t.len(), rows.len());
    let _ = std::fs::remove_file(&log);
}

/// The planar identification excitation on the rig's processes (`scenarios/excitation-multisine.toml`, open loop)
/// for 3 s: the controller runs the planar excitation task, every controlled tick commands chamber 1 of the signal
/// at the tick's time and chambers 2 and 3 at p_min, and the MCAP tick log holds what identification reads beside
/// θ: the measured ψ (the plant's bending plane, within the capture's noise) and the three measured pressures,
/// chamber 1 filling toward the middle pressure during the rest.
#[test]
fn the_planar_excitation_runs_on_the_rig_processes() {
    use softsmart_control::excitation::MultisineSignal;
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/excitation-multisine.toml");
    let spec = runtime::ControlSpec::from_scenario(&scenario).unwrap();
    let x = spec.excitation.expect("an excitation");
    assert!(spec.kind.is_none() && spec.segment.is_none() && spec.task().unwrap().is_excitation(), "{spec:?}");
    let signal = MultisineSignal::new(x, spec.settings.period).unwrap();
    let log = std::env::temp_dir().join(format!("softsmart-planar-excitation-rig-{}.csv", std::process::id()));
    let mcap = log.with_extension("mcap");
    let (controller, press, _) = run_processes(&scenario, 3.0, &log, Some(&mcap));
    assert!(controller.ticks >= 280 && controller.stalled_ticks <= 10, "{controller:?}");
    assert!(press.ticks >= 330, "{press:?}");
    let ticks = softsmart_data::read_rig_ticks(&mcap).unwrap();
    let controlled: Vec<_> = ticks.iter().filter(|k| k.status == 0).collect();
    assert!(controlled.len() >= 270, "{} controlled", controlled.len());
    let p_min = spec.settings.limits.p_min;
    for k in &controlled {
        let want = signal.pressures(k.trace.t).expect("within the excitation");
        assert_eq!(k.command, [want[0], p_min, p_min], "t = {}", k.trace.t);
        assert_eq!(k.trace.p1_cmd, want[0]);
        assert!((k.psi - 5.3).abs() < 0.01, "ψ {}", k.psi);
    }
    let mid = 0.5 * (x.p_low + x.p_high);
    let at_rest_end = controlled.iter().rev().find(|k| k.trace.t < x.rest).unwrap();
    let p = at_rest_end.pressures;
    assert!((0.7 * mid..=mid).contains(&p[0]) && p[1] < 0.01 && p[2] < 0.01, "{p:?}");
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_file(&mcap);
    // The simulator's eq.-20 command file is no rig drive, and an [excitation] runs only open loop: each refused,
    // naming the file and saying why.
    let dir = scenario.parent().unwrap();
    let e = runtime::ControlSpec::from_scenario(&dir.join("excitation.toml")).unwrap_err().to_string();
    assert!(e.contains("excitation.toml") && e.contains("[pressure_command] is the simulator's"), "{e}");
    let text = std::fs::read_to_string(&scenario).unwrap().replace("\"open-loop\"", "\"smart\"");
    let closed = std::env::temp_dir().join(format!("softsmart-closed-excitation-{}.toml", std::process::id()));
    std::fs::write(&closed, text).unwrap();
    let e = runtime::ControlSpec::from_scenario(&closed).unwrap_err().to_string();
    assert!(e.contains("[excitation]: only controller = \"open-loop\" runs one"), "{e}");
    let _ = std::fs::remove_file(&closed);
}
