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

/// A distribution of durations in bounded memory, for runs of hours: an HDR histogram (`hdrhistogram`) of
/// nanoseconds from 1 ns to 60 s at 3 significant digits (≈ 0.1 % resolution, about 400 KiB whatever the run's
/// length); longer durations are recorded as 60 s, and the exact maximum is kept beside it.
#[derive(Debug, Clone)]
pub struct Durations {
    h: hdrhistogram::Histogram<u64>,
    max: f64,
}

/// Quantiles of a [`Durations`] in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Quantiles {
    /// Number of samples.
    #[serde(default)]
    pub count: u64,
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// 99.9th percentile (µs).
    #[serde(default)]
    pub p99_9: f64,
    /// Largest sample (µs).
    pub max: f64,
}

impl Default for Durations {
    fn default() -> Self {
        Self::new()
    }
}

impl Durations {
    /// Longest duration resolved (ns).
    pub const HIGHEST_NS: u64 = 60_000_000_000;

    /// Empty.
    pub fn new() -> Self {
        let h = hdrhistogram::Histogram::new_with_bounds(1, Self::HIGHEST_NS, 3).expect("valid histogram bounds");
        Self { h, max: 0.0 }
    }

    /// Records a duration (s); negative and non-finite values count as 0 and as the maximum respectively.
    pub fn record(&mut self, seconds: f64) {
        let s = if seconds.is_finite() { seconds.max(0.0) } else { 60.0 };
        self.max = self.max.max(s);
        self.h.saturating_record((s * 1e9).round() as u64);
    }

    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.h.len()
    }

    /// Whether no sample was recorded.
    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }

    /// p50, p99, p99.9 (to the histogram's resolution) and the exact max, in µs; zeros when empty.
    pub fn quantiles(&self) -> Quantiles {
        if self.h.is_empty() {
            return Quantiles::default();
        }
        let q = |x: f64| self.h.value_at_quantile(x) as f64 * 1e-3;
        Quantiles { count: self.h.len(), p50: q(0.5), p99: q(0.99), p99_9: q(0.999), max: self.max * 1e6 }
    }
}

/// A loop on absolute deadlines t₀ + k·T.
#[derive(Debug, Clone)]
pub struct Periodic {
    period: f64,
    next: f64,
    last_wake: Option<f64>,
    /// |actual period − T| of every tick after the first (s), late ticks included.
    pub jitter: Durations,
    /// Ticks whose work (wake-up to the next wait) took longer than the period.
    pub overruns: u64,
    /// Deadlines for which no tick ran at all (the loop was late by more than a period: its own work, or the
    /// process was not scheduled).
    pub missed_deadlines: u64,
}

/// A tick of a [`Periodic`] loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The deadline this tick serves (s).
    pub deadline: f64,
    /// When the loop woke (s); after a deadline when the loop came back late.
    pub woke: f64,
    /// Deadlines skipped before this one (0 when on time).
    pub missed: u64,
}

impl Periodic {
    /// Starting at `start` (s) with period `period` (s).
    pub fn new(start: f64, period: f64) -> Self {
        Self { period, next: start, last_wake: None, jitter: Durations::new(), overruns: 0, missed_deadlines: 0 }
    }

    /// Waits for the next deadline and returns the tick to run. When the loop comes back after the next
    /// deadline has passed, the deadlines no tick can serve any more are counted as missed, and the tick runs at
    /// once, late: its period (from the previous wake-up) enters the jitter like any other.
    pub fn wait(&mut self, clock: &dyn Clock) -> Tick {
        let now = clock.now();
        if let Some(w) = self.last_wake
            && now - w > self.period
        {
            self.overruns += 1;
        }
        let mut missed = 0;
        let woke = if now > self.next {
            if now > self.next + self.period {
                missed = ((now - self.next) / self.period).floor() as u64;
                self.missed_deadlines += missed;
                self.next += missed as f64 * self.period;
            }
            now
        } else {
            clock.sleep_until(self.next);
            clock.now()
        };
        if let Some(prev) = self.last_wake {
            self.jitter.record(((woke - prev) - self.period).abs());
        }
        self.last_wake = Some(woke);
        let deadline = self.next;
        self.next += self.period;
        Tick { deadline, woke, missed }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_on_a_fake_clock_is_exact_and_counts_late_ticks() {
        let c = FakeClock::new(10.0);
        let mut p = Periodic::new(10.0, 0.01);
        for _ in 0..100 {
            assert_eq!(p.wait(&c).missed, 0);
        }
        assert!((c.now() - 10.99).abs() < 1e-9);
        let q = p.jitter.quantiles();
        assert_eq!(q.count, 99);
        assert!(q.max < 1e-3 && p.overruns == 0, "{q:?}");
        c.advance(0.035); // the work of one tick took 35 ms: deadlines 11.00, 11.01 and 11.02 passed
        let t = p.wait(&c);
        assert_eq!((t.missed, p.overruns, p.missed_deadlines), (2, 1, 2));
        assert!((t.woke - 11.025).abs() < 1e-9 && (t.deadline - 11.02).abs() < 1e-9, "{t:?}");
        // The late tick's lateness is a jitter sample: a period of 35 ms against 10 ms.
        let q = p.jitter.quantiles();
        assert_eq!(q.count, 100);
        assert!((q.max - 25_000.0).abs() < 1.0, "{q:?}");
        // Then the loop is back on its deadlines.
        let t = p.wait(&c);
        assert_eq!(t.missed, 0);
        assert!((t.woke - 11.03).abs() < 1e-9);
    }

    #[test]
    fn durations_are_bounded_and_resolve_to_a_thousandth() {
        let mut d = Durations::new();
        for i in 1..=100_000u32 {
            d.record(f64::from(i) * 1e-6); // 1 µs … 100 ms
        }
        let q = d.quantiles();
        assert_eq!(q.count, 100_000);
        for (got, want) in [(q.p50, 50_000.0), (q.p99, 99_000.0), (q.p99_9, 99_900.0)] {
            assert!((got - want).abs() <= 1e-3 * want, "{got} vs {want}");
        }
        assert!((q.max - 100_000.0).abs() < 1e-6);
        // Memory does not grow with the number of samples.
        let before = d.h.distinct_values();
        for _ in 0..1_000_000 {
            d.record(0.5e-3);
        }
        assert_eq!(d.h.distinct_values(), before);
        d.record(3600.0);
        assert_eq!(d.quantiles().max, 3.6e9);
        assert_eq!(Durations::new().quantiles(), Quantiles::default());
    }
}
