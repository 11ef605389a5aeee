//! The excitation the synthetic identification tests share.

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use softsmart_ident::Trial;
use softsmart_model::pressure_map;

/// An eq. 20 excitation (10 sines, 0.001–0.1 Hz, amplitude 2.5 psi each, phases seeded by `seed`, clipped to
/// [1, 25] psi) through an ideal regulator (measured = commanded), sampled at 48 Hz for 69 s at ψ = 5.3 rad; θ is
/// −0.09 rad throughout, for the caller to simulate from that rest.
#[allow(dead_code)] // each test crate that includes this module uses one of the two
pub fn excitation(seed: u64) -> Trial {
    excitation_from(&mut ChaCha8Rng::seed_from_u64(seed), seed)
}

/// [`excitation`] with its phases drawn from `rng` (which the caller may go on drawing from).
#[allow(dead_code)]
pub fn excitation_from(rng: &mut ChaCha8Rng, seed: u64) -> Trial {
    let phases: Vec<f64> = (0..10).map(|_| rng.random_range(0.0..std::f64::consts::TAU)).collect();
    let psi = 5.3;
    let map = pressure_map(psi);
    let n = (69.0 * 48.0) as usize;
    let mut tr = Trial::empty(&format!("synthetic-{seed}"));
    for i in 0..n {
        let t = i as f64 / 48.0;
        let p_psi = if t < 60.0 {
            (0..10)
                .map(|j| 2.5 * (std::f64::consts::TAU * (0.001 + 0.011 * j as f64) * t + phases[j]).sin() + 1.25)
                .sum::<f64>()
                .clamp(1.0, 25.0)
        } else {
            1.0
        };
        let p1 = p_psi * 0.006_894_757;
        let u = map[0] * p1 + (map[1] + map[2]) * 0.006_894_757;
        tr.t.push(t);
        tr.psi.push(psi);
        tr.u.push(u);
        tr.u_cmd.push(u);
        tr.theta.push(-0.09);
        tr.top.push([0.0, 0.0, 0.185]);
    }
    tr
}
