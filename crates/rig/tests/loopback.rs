//! The three nodes stepped together on a fake clock over in-memory links (deterministic, no sleeping):
//! the stiff-obstacle run end to end, with and without faults, a killed controller, a stalled capture.

use std::path::PathBuf;

use softsmart_control::{AnyController, reference::Reference};
use softsmart_rig::link::{Faults, FaultyLink, Link, MemLink, mem_pair};
use softsmart_rig::nodes::{ControllerNode, PressureNode, Safety, VirtualBackend, VirtualRig};
use softsmart_sim::LoadedScenario;

struct Rig {
    ctl: ControllerNode,
    press: PressureNode<VirtualBackend<FaultyLink<MemLink>>>,
    rig: VirtualRig,
    // controller <-> rig (poses), controller <-> pressure, pressure <-> rig
    c_mocap: FaultyLink<MemLink>,
    r_mocap: FaultyLink<MemLink>,
    c_press: FaultyLink<MemLink>,
    p_ctl: FaultyLink<MemLink>,
    r_press: FaultyLink<MemLink>,
    /// θ of the poses the rig sent, newest last (the last 40: 333 ms at 120 Hz).
    sent: std::collections::VecDeque<f64>,
    /// Controller ticks whose decoded θ was checked against what the rig sent.
    checked: usize,
}

fn scenario() -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    LoadedScenario::load(&p).unwrap()
}

fn build(faults: Faults, key: Option<Vec<u8>>) -> Rig {
    let ls = scenario();
    let sc = &ls.scenario;
    let ctl = AnyController::new(sc.controller.controller().unwrap(), &sc.settings).unwrap();
    let reference = Reference::new(sc.reference.clone().unwrap()).unwrap();
    let ctl = ControllerNode::new(ctl, reference, true, key.clone(), None);
    let (a, b) = mem_pair();
    let (c, d) = mem_pair();
    let (e, f) = mem_pair();
    let fl = |l: MemLink, s: u64| FaultyLink::new(l, faults, s);
    let backend = VirtualBackend::new(fl(e, 5), key.clone());
    let safety = Safety { p_max: sc.settings.limits.p_max, p_vent: sc.settings.limits.p_min, ..Safety::default() };
    Rig {
        ctl,
        press: PressureNode::new(backend, safety, key.clone()),
        rig: VirtualRig::new(sc.plant, &sc.obstacles, sc.capture.theta_noise, 1, key),
        c_mocap: fl(a, 1),
        r_mocap: fl(b, 2),
        c_press: fl(c, 3),
        p_ctl: fl(d, 4),
        r_press: fl(f, 6),
        sent: Default::default(),
        checked: 0,
    }
}

impl Rig {
    /// Runs until `t_end` (s) in 1/1200-s steps: the rig at 240 Hz, both loops at 100 Hz.
    fn run(&mut self, t_end: f64, controller_alive: impl Fn(f64) -> bool) -> Vec<(f64, f64, Option<bool>)> {
        let mut out = Vec::new();
        let dt = 1.0 / 1200.0;
        let mut k = 0u64;
        loop {
            let t = k as f64 * dt;
            if t > t_end {
                break;
            }
            if k.is_multiple_of(5) {
                let before = self.rig.last_pose_theta;
                self.rig.tick(t, &mut self.r_mocap, &mut self.r_press);
                if let Some(th) = self.rig.last_pose_theta.filter(|th| Some(*th) != before) {
                    self.sent.push_back(th);
                    if self.sent.len() > 40 {
                        self.sent.pop_front();
                    }
                }
            }
            if k.is_multiple_of(12) {
                self.press.backend.at(t);
                self.press.tick(t, &mut self.p_ctl);
                let stalled = if controller_alive(t) {
                    let tick = self.ctl.tick(t, &mut self.c_mocap, &mut self.c_press);
                    // The θ the controller decoded is, bit for bit, one the rig sent recently: no corrupted or
                    // forged pose is ever taken, and nothing is lost in the encoding.
                    if let Some(th) = self.ctl.pose_theta() {
                        assert!(
                            self.sent.iter().any(|s| s.to_bits() == th.to_bits()),
                            "t = {t}: decoded θ {th} was not sent (recent: {:?})",
                            self.sent.iter().rev().take(3).collect::<Vec<_>>()
                        );
                        self.checked += 1;
                    }
                    Some(tick.stalled)
                } else {
                    None
                };
                out.push((t, self.rig.theta(), stalled));
            }
            k += 1;
        }
        out
    }
}

fn mode_sequence(log: &std::path::Path) -> Vec<u8> {
    let t = softsmart_data::read_trace_csv(log).unwrap();
    let mut v: Vec<u8> = Vec::new();
    for r in &t.rows {
        if v.last() != Some(&r.mode) {
            v.push(r.mode);
        }
    }
    v
}

fn run_logged(faults: Faults, key: Option<Vec<u8>>, name: &str) -> (Vec<u8>, Rig) {
    let log = std::env::temp_dir().join(format!("softsmart-loopback-{}-{name}.csv", std::process::id()));
    let mut r = build(faults, key.clone());
    let ls = scenario();
    let sc = &ls.scenario;
    let ctl = AnyController::new(sc.controller.controller().unwrap(), &sc.settings).unwrap();
    r.ctl = ControllerNode::new(
        ctl,
        Reference::new(sc.reference.clone().unwrap()).unwrap(),
        true,
        key,
        Some(softsmart_rig::nodes::TickLog::create(&log, None).unwrap()),
    );
    r.run(40.0, |_| true);
    r.ctl.close_log();
    let seq = mode_sequence(&log);
    let _ = std::fs::remove_file(&log);
    (seq, r)
}

#[test]
fn stiff_obstacle_end_to_end_matches_simulate_qualitatively() {
    // As in `simulate scenarios/stiff-smart.toml`: contact detected, compliance, recovery after the plate is
    // removed at 22 s, back to tracking; the contact force stays below 1.6 N.
    let (seq, r) = run_logged(Faults::default(), Some(b"0123456789abcdef".to_vec()), "clean");
    assert_eq!(seq, [0, 1, 2, 0], "modes {seq:?}");
    assert_eq!(r.ctl.drops().total(), 0);
    assert!(r.checked > 3900, "decoded θ checked on {} ticks", r.checked);
    // Without faults the controller holds the newest pose: the last one sent.
    assert_eq!(r.ctl.pose_theta(), r.sent.back().copied());
    assert!(r.rig.peak_force > 0.5 && r.rig.peak_force < 1.6, "peak force {}", r.rig.peak_force);
}

#[test]
fn the_loop_survives_loss_delay_duplication_and_corruption() {
    // 10 % loss, 5 % duplicates, 5 % corrupted bytes, every datagram held back by one send: the receivers drop
    // what is malformed, duplicate or stale, count it, and the run keeps its qualitative result.
    let faults = Faults { loss: 0.10, duplicate: 0.05, corrupt: 0.05, delay: 1 };
    let (seq, r) = run_logged(faults, Some(b"0123456789abcdef".to_vec()), "faulty");
    assert_eq!(seq.first(), Some(&0));
    assert!(seq.contains(&1), "contact still detected: {seq:?}");
    assert_eq!(seq.last(), Some(&0), "back to tracking: {seq:?}");
    let d = r.ctl.drops();
    assert!(d.malformed > 0 && d.stale > 0, "corrupted and duplicated packets must be dropped and counted: {d:?}");
    assert!(r.checked > 3900, "decoded θ checked on {} ticks", r.checked);
    assert!(r.press.drops().total() > 0);
}

#[test]
fn a_killed_controller_makes_the_pressure_node_vent_within_100_ms() {
    let mut r = build(Faults::default(), None);
    let kill = 8.0;
    r.run(10.0, |t| t < kill);
    let vented = r.press.vented_at.expect("the node vented");
    assert!(vented - kill <= 0.1 + 0.011, "vented {:.3} s after the last command", vented - kill);
    assert_eq!(r.press.applied, [0.006; 3]);
    assert!(r.press.status & softsmart_rig::wire::status::VENT_TIMEOUT != 0);
}

#[test]
fn a_stalled_capture_makes_the_controller_hold_a_safe_output_and_say_so() {
    let mut r = build(Faults::default(), None);
    r.run(3.0, |_| true);
    r.rig.stall_capture = true;
    let out = r.run(3.5, |_| true);
    let late: Vec<_> = out.iter().filter(|x| x.0 > 3.1).collect();
    assert!(late.iter().all(|x| x.2 == Some(true)), "every tick after the stall reports it");
    assert!(r.ctl.stalled_ticks >= 30);
    assert!(r.press.applied.iter().all(|&p| (p - 0.006).abs() < 1e-12), "vent pressure held: {:?}", r.press.applied);
}

#[test]
fn unauthenticated_commands_are_never_acted_on() {
    // A sender without the key (or with another) cannot move the regulators.
    let mut r = build(Faults::default(), Some(b"the-right-key-123".to_vec()));
    let mut forger = softsmart_rig::nodes::Sender::new(Some(b"a-wrong-key-12345".to_vec()));
    for k in 0..50 {
        let t = k as f64 * 0.01;
        forger.send(&mut r.c_press, t, softsmart_rig::wire::Message::Command { p: [0.27, 0.006, 0.006] });
        r.press.backend.at(t);
        r.press.tick(t, &mut r.p_ctl);
        assert!(r.press.applied[0] < 0.01, "forged command applied at {t}");
    }
    assert_eq!(r.press.drops().unauthenticated, 50);
    let _ = r.c_press.foreign();
}

#[test]
fn natnet_frames_drive_the_controller() {
    // Motive's frames (from the natnet crate's synthetic server) on the capture link instead of our stream.
    use natnet::{PlannedBody, SyntheticServer, Version};
    let ls = scenario();
    let sc = &ls.scenario;
    let ctl = AnyController::new(sc.controller.controller().unwrap(), &sc.settings).unwrap();
    let reference = Reference::new(sc.reference.clone().unwrap()).unwrap();
    let nat = softsmart_rig::natnet_input::NatNetPoses::new(4, 1, 1, 2).unwrap();
    let mut node = ControllerNode::new(ctl, reference, true, None, None).with_natnet(nat);
    let (mut cap_tx, mut cap_rx) = mem_pair();
    let (mut p_a, mut p_b) = mem_pair();
    let server = SyntheticServer::new(Version::V4_1, 1_000_000);
    let q = [0.0, 0.0, 0.0, 1.0];
    for k in 0..50 {
        let t = k as f64 * 0.01;
        let base = PlannedBody::tracked(1, [0.12, 0.0024, -0.0797], q);
        let top = PlannedBody::tracked(2, [0.127, 0.1801, -0.0710], q);
        cap_tx.send(&server.datagram(k, t, &[base, top]).unwrap());
        cap_tx.send(b"garbage");
        let tick = node.tick(t, &mut cap_rx, &mut p_a);
        assert!(!tick.stalled, "tick {k}");
    }
    let mut buf = [0u8; 128];
    let mut commands = 0;
    while let Some(n) = p_b.recv(&mut buf) {
        assert!(softsmart_rig::wire::decode(&buf[..n], None).is_ok());
        commands += 1;
    }
    assert_eq!(commands, 50);
    assert!(node.natnet_errors <= 50);
}
