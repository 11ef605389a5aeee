//! The rig's nodes — the virtual rig, the controller node, the pressure node — on a simulated clock under the
//! one executor, deterministic and fast: the stiff-obstacle run end to end, and the faults: packet loss,
//! duplication, corruption and delay, a killed controller, a stalled capture, forged commands, NatNet frames.

use std::collections::VecDeque;
use std::path::PathBuf;

use softsmart_control::{ControlTask, ReferenceOrigin, TaskSettings, reference::Reference};
use softsmart_nodes::{
    ControllerNode, Executor, Faults, FaultyLink, Graph, Link, MemLink, Nanos, Node, Observer, PoseInput, Sender,
    SimClock, mem_pair, nanos,
};
use softsmart_sim::runner::{Driver, Links};
use softsmart_sim::{LoadedScenario, RunOptions, SimGraph};
use softsmart_wire::{Kind, Message, Receiver};

type L = FaultyLink<MemLink>;

fn scenario() -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    LoadedScenario::load(&p).unwrap()
}

fn graph(faults: Faults, key: Option<Vec<u8>>) -> SimGraph<L> {
    let f = |(a, b): (MemLink, MemLink), s: u64| (FaultyLink::new(a, faults, s), FaultyLink::new(b, faults, s + 1));
    let links = Links { capture: f(mem_pair(), 1), command: f(mem_pair(), 3), regulators: f(mem_pair(), 5) };
    SimGraph::build_with(&scenario(), 0, &RunOptions::default(), key, links).unwrap()
}

fn controller(g: &SimGraph<L>) -> &ControllerNode<L, L> {
    match &g.driver {
        Driver::Closed(c) => c,
        Driver::Open(_) => panic!("closed loop"),
    }
}

/// The observer of these tests: the modes the controller went through, and every θ it decoded checked, bit for
/// bit, against what the virtual rig sent recently (no corrupted or forged pose is ever taken, and nothing is
/// lost in the encoding).
#[derive(Default)]
struct Watch {
    sent: VecDeque<f64>,
    last_sent: Option<f64>,
    checked: usize,
    modes: Vec<u8>,
    stalled_after: Option<(f64, usize, usize)>,
}

impl Observer<SimGraph<L>> for Watch {
    fn after_tick(&mut self, g: &SimGraph<L>, node: usize, now: Nanos) {
        if node == 0 {
            if let Some(th) = g.rig.last_pose_theta.filter(|t| Some(*t) != self.last_sent) {
                self.sent.push_back(th);
                self.last_sent = Some(th);
                if self.sent.len() > 40 {
                    self.sent.pop_front();
                }
            }
            return;
        }
        if node != 1 {
            return;
        }
        let c = controller(g);
        if let Some(th) = c.pose_theta() {
            assert!(self.sent.iter().any(|s| s.to_bits() == th.to_bits()), "t = {now} ns: decoded θ {th} was not sent");
            self.checked += 1;
        }
        if let Some((rec, _)) = c.last().filter(|_| c.started()) {
            if self.modes.last() != Some(&rec.trace.mode) {
                self.modes.push(rec.trace.mode);
            }
            if let Some((t0, n, stale)) = self.stalled_after.as_mut()
                && now as f64 * 1e-9 > *t0
            {
                *n += 1;
                *stale += usize::from(rec.status == 1);
            }
        }
    }
}

fn run(g: &mut SimGraph<L>, ex: &mut Executor<SimClock>, until: f64, w: &mut Watch) {
    ex.run(g, nanos(until), w, &|| false);
}

#[test]
fn stiff_obstacle_end_to_end_with_and_without_faults() {
    // Clean: tracking → compliance → recovery → tracking, the contact force below 1.6 N, nothing dropped.
    let mut g = graph(Faults::default(), Some(b"0123456789abcdef".to_vec()));
    let mut ex = Executor::new(SimClock::new(0));
    let mut w = Watch::default();
    run(&mut g, &mut ex, 40.0, &mut w);
    assert_eq!(w.modes, [0, 1, 2, 0], "modes {:?}", w.modes);
    assert_eq!(g.drops().total(), 0);
    assert!(w.checked > 3900, "decoded θ checked on {} ticks", w.checked);
    assert!(g.rig.peak_force > 0.5 && g.rig.peak_force < 1.6, "peak force {}", g.rig.peak_force);

    // 10 % loss, 5 % duplicates, 5 % corrupted bytes, every datagram held back by one send, on every link: the
    // receivers drop what is malformed, duplicate or stale, count it, and the run keeps its result.
    let faults = Faults { loss: 0.10, duplicate: 0.05, corrupt: 0.05, delay: 1 };
    let mut g = graph(faults, Some(b"0123456789abcdef".to_vec()));
    let mut ex = Executor::new(SimClock::new(0));
    let mut w = Watch::default();
    run(&mut g, &mut ex, 40.0, &mut w);
    assert_eq!(w.modes.first(), Some(&0));
    assert!(w.modes.contains(&1), "contact still detected: {:?}", w.modes);
    assert_eq!(w.modes.last(), Some(&0), "back to tracking: {:?}", w.modes);
    let d = controller(&g).drops();
    assert!(d.malformed > 0 && d.stale > 0, "corrupted and duplicated packets must be dropped and counted: {d:?}");
    assert!(g.pressure.drops().total() > 0 && g.rig.drops().total() > 0);
    assert!(w.checked > 3900, "decoded θ checked on {} ticks", w.checked);
}

/// The graph with the controller stopped from `kill` (ns): it no longer runs, as a killed process.
struct Killed<'a> {
    g: &'a mut SimGraph<L>,
    kill: Nanos,
}

struct Dead;
impl Node for Dead {
    fn next_wake(&self) -> Nanos {
        Nanos::MAX
    }
    fn tick(&mut self, _: Nanos) {}
}

impl Graph for Killed<'_> {
    fn len(&self) -> usize {
        3
    }
    fn node(&mut self, i: usize) -> &mut dyn Node {
        self.g.node(i)
    }
    fn node_ref(&self, i: usize) -> &dyn Node {
        if i == 1 && self.g.node_ref(1).next_wake() >= self.kill { &Dead } else { self.g.node_ref(i) }
    }
}

#[test]
fn a_killed_controller_makes_the_pressure_node_vent_within_100_ms() {
    let mut g = graph(Faults::default(), None);
    let mut ex = Executor::new(SimClock::new(0));
    let kill = nanos(8.0);
    ex.run(&mut Killed { g: &mut g, kill }, nanos(10.0), &mut (), &|| false);
    let vented = g.pressure.vented_at.expect("the node vented");
    assert!(vented - 8.0 <= 0.1 + 0.011, "vented {:.3} s after the last command", vented - 8.0);
    assert_eq!(g.pressure.applied, [0.006; 3]);
    assert!(g.pressure.status & softsmart_wire::status::VENT_TIMEOUT != 0);
}

#[test]
fn a_stalled_capture_makes_the_controller_hold_a_safe_output_and_say_so() {
    let mut g = graph(Faults::default(), None);
    let mut ex = Executor::new(SimClock::new(0));
    let mut w = Watch::default();
    run(&mut g, &mut ex, 3.0, &mut w);
    g.rig.stall_capture = true;
    w.stalled_after = Some((3.1, 0, 0));
    run(&mut g, &mut ex, 3.5, &mut w);
    let (_, n, stale) = w.stalled_after.unwrap();
    assert!(n >= 30 && stale == n, "every tick after the stall reports it: {stale} of {n}");
    assert!(controller(&g).task().stale_ticks >= 30);
    assert!(
        g.pressure.applied.iter().all(|&p| (p - 0.006).abs() < 1e-12),
        "vent pressure held: {:?}",
        g.pressure.applied
    );
}

#[test]
fn unauthenticated_commands_are_never_acted_on() {
    // A sender without the right key cannot move the regulators: the forger writes on the controller's link.
    let mut g = graph(Faults::default(), Some(b"the-right-key-123".to_vec()));
    let mut ex = Executor::new(SimClock::new(0));
    let mut forger = Sender::new(Some(b"a-wrong-key-12345".to_vec()));
    // The forged set point is one the controller never commands.
    const FORGED: f64 = 0.2345;
    let mut tick = |g: &SimGraph<L>, node: usize, now: Nanos| {
        if node == 2 {
            assert!((g.pressure.applied[0] - FORGED).abs() > 1e-9, "forged command applied at {now} ns");
        }
    };
    for k in 0..50u64 {
        let t = k * 10_000_000;
        if let Driver::Closed(c) = &mut g.driver {
            forger.send(&mut c.pressure, t, Message::Command { p: [FORGED, 0.006, 0.006] });
        }
        ex.run(&mut g, t + 1, &mut tick, &|| false);
    }
    assert_eq!(g.pressure.drops().unauthenticated, 50, "{:?}", g.pressure.drops());
}

#[test]
fn natnet_frames_drive_the_controller() {
    // Motive's frames (from the natnet crate's synthetic server) on the capture link instead of our stream.
    use natnet::{PlannedBody, SyntheticServer, Version};
    let ls = scenario();
    let sc = &ls.scenario;
    let reference = Reference::new(sc.reference.clone().unwrap()).unwrap();
    let task = ControlTask::new(
        sc.controller.controller().unwrap(),
        &sc.settings,
        Some(reference),
        TaskSettings { origin: ReferenceOrigin::FirstPose, ..TaskSettings::default() },
    )
    .unwrap();
    let nat = softsmart_nodes::natnet_input::NatNetPoses::new(4, 1, 1, 2).unwrap();
    let (mut cap_tx, cap_rx) = mem_pair();
    let (p_a, mut p_b) = mem_pair();
    let mut node = ControllerNode::new(task, 0, 10_000_000, cap_rx, p_a, PoseInput::NatNet(nat), None);
    let server = SyntheticServer::new(Version::V4_1, 1_000_000);
    let q = [0.0, 0.0, 0.0, 1.0];
    let mut ex = Executor::new(SimClock::new(0));
    for k in 0..50u64 {
        let t = k * 10_000_000;
        let base = PlannedBody::tracked(1, [0.12, 0.0024, -0.0797], q);
        let top = PlannedBody::tracked(2, [0.127, 0.1801, -0.0710], q);
        cap_tx.send(t, &server.datagram(k as i32, t as f64 * 1e-9, &[base, top]).unwrap());
        cap_tx.send(t, b"garbage");
        ex.run(&mut node, t + 1, &mut (), &|| false);
        assert_eq!(node.last().unwrap().0.status, 0, "tick {k}");
    }
    let mut buf = [0u8; 128];
    let mut rx = Receiver::new(None, Kind::Command);
    let mut commands = 0;
    while let Some(n) = p_b.recv(Nanos::MAX, &mut buf) {
        assert!(rx.accept(&buf[..n]).is_some());
        commands += 1;
    }
    assert_eq!(commands, 50);
    assert!(node.natnet_errors() <= 50, "garbage datagrams give no pose: {}", node.natnet_errors());
}
