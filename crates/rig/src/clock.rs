//! Injected time: a clock trait, the system's monotonic clock, a fake one for tests, and a periodic loop
//! helper on absolute deadlines that counts overruns and records the period jitter.

use std::cell::Cell;

/// A clock in seconds on a machine-wide monotonic time base.
pub trait Clock {
    /// Now (s).
    fn now(&self) -> f64;
    /// Blocks until `t` (s).
    fn sleep_until(&self, t: f64);
}

/// CLOCK_MONOTONIC: the same time base in every process of the machine, so time stamps in packets compare.
/// `sleep_until` sleeps to `spin` seconds before the deadline and spins the rest.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    /// Spin margin (s).
    pub spin: f64,
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self { spin: SPIN_MARGIN }
    }
}

/// Default spin margin of [`MonotonicClock`] (s).
pub const SPIN_MARGIN: f64 = 1e-3;

/// CLOCK_MONOTONIC in seconds.
pub fn monotonic_now() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC is always available on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

impl Clock for MonotonicClock {
    fn now(&self) -> f64 {
        monotonic_now()
    }

    /// Sleeps to `spin` before `t`, then spins: the kernel's (and, on a virtual machine, the hypervisor's)
    /// wake-up latency would otherwise be the jitter. Costs `spin`/period of a core.
    fn sleep_until(&self, t: f64) {
        // An absolute-deadline sleep (clock_nanosleep with TIMER_ABSTIME) to `spin` before `t`: no drift from
        // computing a relative interval, and a late wake-up does not shift the next deadline.
        let wake = t - self.spin;
        if wake > monotonic_now() {
            let ts = libc::timespec {
                tv_sec: wake.floor() as libc::time_t,
                tv_nsec: ((wake - wake.floor()) * 1e9) as libc::c_long,
            };
            // SAFETY: clock_nanosleep reads the timespec we own; a signal interrupting it only shortens the
            // sleep, and the spin below covers the rest.
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        }
        while monotonic_now() < t {
            std::hint::spin_loop();
        }
    }
}

/// A clock that only moves when told to (tests): `sleep_until` jumps to the deadline.
#[derive(Debug, Default)]
pub struct FakeClock {
    t: Cell<f64>,
}

impl FakeClock {
    /// Starting at `t`.
    pub fn new(t: f64) -> Self {
        Self { t: Cell::new(t) }
    }
    /// Moves time forward.
    pub fn advance(&self, dt: f64) {
        self.t.set(self.t.get() + dt);
    }
}

impl Clock for FakeClock {
    fn now(&self) -> f64 {
        self.t.get()
    }
    fn sleep_until(&self, t: f64) {
        if t > self.t.get() {
            self.t.set(t);
        }
    }
}

/// A loop on absolute deadlines t₀ + k·T.
#[derive(Debug, Clone)]
pub struct Periodic {
    period: f64,
    next: f64,
    last_wake: Option<f64>,
    /// |actual period − T| of every tick (s).
    pub jitter: Vec<f64>,
    /// Ticks whose work (wake-up to the next wait) took longer than the period.
    pub overruns: u64,
    /// Deadlines for which no tick ran at all (the loop was late by more than a period: its own work, or the
    /// process was not scheduled).
    pub missed_deadlines: u64,
}

/// The outcome of waiting for a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tick {
    /// On time: the deadline and the wake-up time.
    OnTime {
        /// The deadline (s).
        deadline: f64,
        /// When the loop woke (s).
        woke: f64,
    },
    /// The loop came back after the next deadline had passed: the schedule skipped ahead (s of the new deadline).
    Overrun {
        /// The deadline now aimed at (s).
        deadline: f64,
    },
}

impl Periodic {
    /// Starting at `start` (s) with period `period` (s).
    pub fn new(start: f64, period: f64) -> Self {
        Self {
            period,
            next: start,
            last_wake: None,
            jitter: Vec::with_capacity(1 << 16),
            overruns: 0,
            missed_deadlines: 0,
        }
    }

    /// Waits for the next deadline.
    pub fn wait(&mut self, clock: &dyn Clock) -> Tick {
        let now = clock.now();
        if let Some(w) = self.last_wake
            && now - w > self.period
        {
            self.overruns += 1;
        }
        if now > self.next + self.period {
            let missed = ((now - self.next) / self.period).floor();
            self.missed_deadlines += missed as u64;
            self.next += missed * self.period;
            self.last_wake = None;
            return Tick::Overrun { deadline: self.next };
        }
        clock.sleep_until(self.next);
        let woke = clock.now();
        if let Some(prev) = self.last_wake {
            self.jitter.push(((woke - prev) - self.period).abs());
        }
        self.last_wake = Some(woke);
        let deadline = self.next;
        self.next += self.period;
        Tick::OnTime { deadline, woke }
    }
}

/// p50, p99 and max of samples (in the samples' unit).
pub fn percentiles(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let at = |q: f64| s[((q * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    (at(0.5), at(0.99), s[s.len() - 1])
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_on_a_fake_clock_is_exact_and_counts_overruns() {
        let c = FakeClock::new(10.0);
        let mut p = Periodic::new(10.0, 0.01);
        for _ in 0..100 {
            assert!(matches!(p.wait(&c), Tick::OnTime { .. }));
        }
        assert!((c.now() - 10.99).abs() < 1e-9);
        assert!(p.jitter.iter().all(|j| *j < 1e-9) && p.overruns == 0);
        c.advance(0.035); // the work of one tick took 35 ms
        assert!(matches!(p.wait(&c), Tick::Overrun { .. }));
        assert_eq!((p.overruns, p.missed_deadlines), (1, 2));
        assert!(matches!(p.wait(&c), Tick::OnTime { .. }));
        assert_eq!(percentiles(&[3.0, 1.0, 2.0]), (2.0, 3.0, 3.0));
    }
}
