//! Time: integer nanoseconds on one time base; the clocks that provide it (simulated, CLOCK_MONOTONIC); the
//! periodic schedule of a node; and distributions of durations in bounded memory.

use std::cell::Cell;

/// A time or a duration in nanoseconds.
pub type Nanos = u64;

/// Nanoseconds per second.
pub const NS_PER_S: Nanos = 1_000_000_000;

/// Seconds of a time in nanoseconds.
#[inline]
pub fn secs(t: Nanos) -> f64 {
    t as f64 * 1e-9
}

/// Nanoseconds of a duration in seconds (rounded; negative and non-finite give 0).
#[inline]
pub fn nanos(s: f64) -> Nanos {
    if s.is_finite() && s > 0.0 { (s * 1e9).round() as Nanos } else { 0 }
}

/// A clock on a machine-wide time base.
pub trait Clock {
    /// Now (ns).
    fn now(&self) -> Nanos;
    /// Blocks until `t` (ns); a simulated clock jumps there.
    fn sleep_until(&self, t: Nanos);
}

/// A clock that only moves when slept on: the simulator's, and the tests'. Deterministic.
#[derive(Debug, Default)]
pub struct SimClock {
    t: Cell<Nanos>,
}

impl SimClock {
    /// Starting at `t`.
    pub fn new(t: Nanos) -> Self {
        Self { t: Cell::new(t) }
    }
    /// Moves time forward (a tick's work taking time, in tests).
    pub fn advance(&self, dt: Nanos) {
        self.t.set(self.t.get() + dt);
    }
}

impl Clock for SimClock {
    fn now(&self) -> Nanos {
        self.t.get()
    }
    fn sleep_until(&self, t: Nanos) {
        if t > self.t.get() {
            self.t.set(t);
        }
    }
}

/// CLOCK_MONOTONIC: the same time base in every process of the machine, so time stamps in packets compare.
/// `sleep_until` sleeps (absolute deadline) to `spin` before the deadline and spins the rest.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    /// Spin margin (ns); 0 only sleeps.
    pub spin: Nanos,
}

/// Default spin margin (ns).
pub const SPIN_MARGIN: Nanos = 1_000_000;

impl Default for MonotonicClock {
    fn default() -> Self {
        Self { spin: SPIN_MARGIN }
    }
}

/// CLOCK_MONOTONIC (ns).
pub fn monotonic_now() -> Nanos {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC is always available on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as Nanos * NS_PER_S + ts.tv_nsec as Nanos
}

impl Clock for MonotonicClock {
    fn now(&self) -> Nanos {
        monotonic_now()
    }

    /// An absolute-deadline `clock_nanosleep` (no drift from relative intervals; a late wake-up does not shift
    /// the next deadline) to `spin` before `t`, then a spin: the kernel's (and a hypervisor's) wake-up latency
    /// would otherwise be the jitter. Costs `spin`/period of a core.
    fn sleep_until(&self, t: Nanos) {
        let wake = t.saturating_sub(self.spin);
        if wake > monotonic_now() {
            let ts = libc::timespec {
                tv_sec: (wake / NS_PER_S) as libc::time_t,
                tv_nsec: (wake % NS_PER_S) as libc::c_long,
            };
            // SAFETY: clock_nanosleep reads the timespec we own; a signal only shortens the sleep, and the spin
            // below covers the rest.
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        }
        while monotonic_now() < t {
            std::hint::spin_loop();
        }
    }
}

/// Deadlines phase + k·period of a periodic node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Period (ns).
    pub period: Nanos,
    next: Nanos,
    /// Deadlines no tick served (the node came back later than the next one).
    pub missed: u64,
}

impl Schedule {
    /// First deadline at `start`, then every `period` (> 0).
    pub fn new(start: Nanos, period: Nanos) -> Self {
        Self { period: period.max(1), next: start, missed: 0 }
    }
    /// The next deadline.
    #[inline]
    pub fn due(&self) -> Nanos {
        self.next
    }
    /// After a tick that served `due()` and finished at `now`: the next deadline. When the tick ran past
    /// later deadlines, the latest of them is served next, at once and late (its lateness and its long period
    /// then show in the executor's timing), and the ones before it are counted as missed: no tick serves them.
    pub fn advance(&mut self, now: Nanos) {
        self.next += self.period;
        if self.next + self.period <= now {
            let skip = (now - self.next) / self.period;
            self.missed += skip;
            self.next += skip * self.period;
        }
    }
}

/// A distribution of durations in bounded memory, for runs of hours: an HDR histogram (`hdrhistogram`) of
/// nanoseconds at 3 significant digits (≈ 0.1 % resolution). It starts small and grows with the largest
/// duration recorded, never past 60 s (about 400 KiB whatever the run's length): a simulated run, whose
/// durations are all near 0, holds a few KiB instead of allocating and zeroing the whole range for every trial
/// (that was 5 % of a 60-s trial in the bench). Longer durations are recorded as 60 s, and the exact maximum is
/// kept beside it.
#[derive(Debug, Clone)]
pub struct Durations {
    h: hdrhistogram::Histogram<u64>,
    /// Zero durations, counted beside the histogram: on a simulated clock nearly every lateness and jitter is 0,
    /// and counting them costs nothing where recording each cost 6 % of a simulated trial (criterion bench).
    zeros: u64,
    max: Nanos,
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
    pub const HIGHEST_NS: Nanos = 60_000_000_000;

    /// Empty.
    pub fn new() -> Self {
        // Auto-resizing: the counts cover [0, largest recorded], grown as needed.
        let h = hdrhistogram::Histogram::new(3).expect("3 significant digits are valid");
        Self { h, zeros: 0, max: 0 }
    }

    /// Records a duration (ns). The zero case inline: the executor records two a wake, on a simulated clock zeros.
    #[inline]
    pub fn record(&mut self, d: Nanos) {
        self.max = self.max.max(d);
        if d == 0 {
            self.zeros += 1;
            return;
        }
        self.record_nonzero(d);
    }

    fn record_nonzero(&mut self, d: Nanos) {
        // `record` grows an auto-resizing histogram (`saturating_record` would clamp it at its current size); the
        // value is within the 60-s range, so it cannot fail.
        self.h.record(d.min(Self::HIGHEST_NS)).expect("an auto-resizing histogram takes any value up to 60 s");
    }

    /// Records a duration in seconds (negative counts as 0, non-finite as 60 s).
    pub fn record_secs(&mut self, s: f64) {
        self.record(if s.is_finite() { nanos(s) } else { Self::HIGHEST_NS });
    }

    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.h.len() + self.zeros
    }

    /// Whether no sample was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Distinct buckets held (constant: the memory does not grow with samples).
    pub fn buckets(&self) -> usize {
        self.h.distinct_values()
    }

    /// p50, p99, p99.9 (to the histogram's resolution) and the exact max, in µs; zeros when empty.
    pub fn quantiles(&self) -> Quantiles {
        if self.is_empty() {
            return Quantiles::default();
        }
        let n = self.len();
        // The quantile x is the zeros' while they hold at least x of the samples; above, the histogram's own
        // quantile of what is left ((x·n − zeros) of its h.len() samples).
        let q = |x: f64| {
            let rank = x * n as f64;
            if rank <= self.zeros as f64 {
                0.0
            } else {
                let y = ((rank - self.zeros as f64) / self.h.len() as f64).min(1.0);
                self.h.value_at_quantile(y) as f64 * 1e-3
            }
        };
        Quantiles { count: n, p50: q(0.5), p99: q(0.99), p99_9: q(0.999), max: self.max as f64 * 1e-3 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_counts_missed_deadlines() {
        let mut s = Schedule::new(1_000, 10);
        assert_eq!(s.due(), 1_000);
        s.advance(1_000);
        assert_eq!((s.due(), s.missed), (1_010, 0));
        // The tick for 1 010 finished at 1 045: 1 020, 1 030 and 1 040 passed; 1 040 is served late, the two
        // before it are missed.
        s.advance(1_045);
        assert_eq!((s.due(), s.missed), (1_040, 2));
        s.advance(1_046);
        assert_eq!((s.due(), s.missed), (1_050, 2));
    }

    #[test]
    fn durations_are_bounded_and_resolve_to_a_thousandth() {
        let mut d = Durations::new();
        for i in 1..=100_000u64 {
            d.record(i * 1_000); // 1 µs … 100 ms
        }
        let q = d.quantiles();
        assert_eq!(q.count, 100_000);
        for (got, want) in [(q.p50, 50_000.0), (q.p99, 99_000.0), (q.p99_9, 99_900.0)] {
            assert!((got - want).abs() <= 1e-3 * want, "{got} vs {want}");
        }
        assert!((q.max - 100_000.0).abs() < 1e-9);
        let before = d.buckets();
        for _ in 0..1_000_000 {
            d.record(500_000);
        }
        assert_eq!(d.buckets(), before, "memory does not grow with samples");
        d.record_secs(3600.0);
        assert_eq!(d.quantiles().max, 3.6e9);
        // Bounded by the 60-s range, whatever is recorded; and small while the durations are small.
        let full = d.buckets();
        d.record_secs(1e6);
        assert_eq!(d.buckets(), full);
        let mut small = Durations::new();
        small.record(0);
        small.record(2_000);
        assert!(small.buckets() * 10 < full, "{} of {full}", small.buckets());
        assert_eq!(Durations::new().quantiles(), Quantiles::default());
        // Zeros, counted beside the histogram, give the quantiles a histogram of all the samples would.
        let (mut z, mut h) = (Durations::new(), hdrhistogram::Histogram::<u64>::new(3).unwrap());
        for i in 0..10_000u64 {
            let v = if i % 10 < 7 { 0 } else { 1_000 * (i % 97) };
            z.record(v);
            h.record(v).unwrap();
        }
        let q = z.quantiles();
        assert_eq!(q.count, 10_000);
        for (got, x) in [(q.p50, 0.5), (q.p99, 0.99), (q.p99_9, 0.999)] {
            let want = h.value_at_quantile(x) as f64 * 1e-3;
            assert!((got - want).abs() <= 1e-3 * want.max(1.0), "quantile {x}: {got} vs {want}");
        }
        assert_eq!(q.p50, 0.0);
    }

    #[test]
    fn sim_clock_jumps_and_conversions_round() {
        let c = SimClock::new(5);
        c.sleep_until(3);
        assert_eq!(c.now(), 5);
        c.sleep_until(1_000);
        assert_eq!(c.now(), 1_000);
        assert_eq!(nanos(0.01), 10_000_000);
        assert_eq!(nanos(-1.0), 0);
        assert_eq!(secs(1_500_000_000), 1.5);
    }
}
