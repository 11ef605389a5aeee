//! The 2-DOF segment on the rig's processes (issue 13, item 5): the virtual rig in 2-DOF, the pressure node
//! driving all three chambers, and the 2-DOF controller node, each on CLOCK_MONOTONIC over loopback UDP in its own
//! thread, as `softsmart rig virtual|pressure|controller` run them, for 2 s of the circle scenario.

use std::path::PathBuf;

use softsmart_rig::runtime::{self, Ports, RigConfig};

#[test]
fn the_2dof_segment_runs_on_the_rig_processes() {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/circle-smart.toml");
    let ports = Ports::free().unwrap();
    let cfg = |seconds: f64| RigConfig {
        scenario: scenario.clone(),
        base_port: ports.0,
        seconds,
        key_hex: None,
        log: None,
        mcap: None,
        stats: None,
        natnet: None,
    };
    let spec = runtime::ControlSpec::from_scenario(&scenario).unwrap();
    assert!(spec.segment.is_some() && spec.reference.is_none(), "a 2-DOF scenario");
    let (v, p) = (cfg(2.0), cfg(2.0));
    let rig = std::thread::spawn(move || runtime::run_virtual(&v).unwrap());
    let press = std::thread::spawn(move || {
        let backend = runtime::virtual_backend(&p).unwrap();
        runtime::run_pressure(&p, backend, p.seconds + 0.5).unwrap().0
    });
    std::thread::sleep(std::time::Duration::from_millis(100));
    let log = std::env::temp_dir().join(format!("softsmart-segment-rig-{}.csv", std::process::id()));
    let mcap = log.with_extension("mcap");
    let controller =
        runtime::run_controller(&RigConfig { log: Some(log.clone()), mcap: Some(mcap.clone()), ..cfg(2.0) }).unwrap();
    let (rig, press) = (rig.join().unwrap(), press.join().unwrap());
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
