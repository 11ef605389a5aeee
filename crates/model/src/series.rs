//! `sinc(x) = sin x / x` and its first two derivatives, analytic through `x = 0`.
//!
//! Every removable singularity of the model at θ = 0 (SPEC §2) is one of these three functions. Near 0
//! the closed forms cancel catastrophically (`x cos x − sin x ≈ −x³/3` is the difference of two O(x)
//! terms), so for `|x| < SERIES_RADIUS` we sum the Taylor series in `x²` with Horner's rule; beyond it
//! the closed forms lose at most a few ulps (the cancellation factor at `|x| = 1` is about 3 for
//! `sinc'` and 15 for `sinc''`). The series has [`TERMS`] terms: the first neglected term at `|x| = 1`
//! is at most `22·21/23! < 2e-20` (sinc″; `1/21!` for sinc), far below one ulp of values of order 1/3 to 1.

/// Below this |x| the series are used (see the module docs).
pub const SERIES_RADIUS: f64 = 1.0;
/// Number of series terms.
pub const TERMS: usize = 10;

const fn factorial(n: usize) -> f64 {
    let mut f = 1.0;
    let mut i = 2;
    while i <= n {
        f *= i as f64;
        i += 1;
    }
    f
}

/// Coefficients of sinc(x) = Σ c_n (x²)^n, c_n = (−1)^n / (2n+1)!.
const SINC: [f64; TERMS] = {
    let mut c = [0.0; TERMS];
    let mut n = 0;
    while n < TERMS {
        let s = if n % 2 == 0 { 1.0 } else { -1.0 };
        c[n] = s / factorial(2 * n + 1);
        n += 1;
    }
    c
};

/// sinc'(x) = x · Σ c_n (x²)^n, c_n = (−1)^(n+1) (2n+2) / (2n+3)!.
const DSINC: [f64; TERMS] = {
    let mut c = [0.0; TERMS];
    let mut n = 0;
    while n < TERMS {
        let k = n + 1;
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        c[n] = s * (2 * k) as f64 / factorial(2 * k + 1);
        n += 1;
    }
    c
};

/// sinc''(x) = Σ c_n (x²)^n, c_n = (−1)^(n+1) (2n+2)(2n+1) / (2n+3)!.
const D2SINC: [f64; TERMS] = {
    let mut c = [0.0; TERMS];
    let mut n = 0;
    while n < TERMS {
        let k = n + 1;
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        c[n] = s * ((2 * k) * (2 * k - 1)) as f64 / factorial(2 * k + 1);
        n += 1;
    }
    c
};

#[inline]
fn horner(c: &[f64; TERMS], x2: f64) -> f64 {
    let mut acc = 0.0;
    let mut i = TERMS;
    while i > 0 {
        i -= 1;
        acc = acc * x2 + c[i];
    }
    acc
}

/// sin x / x, equal to 1 at x = 0.
#[inline]
pub fn sinc(x: f64) -> f64 {
    if x.abs() < SERIES_RADIUS { horner(&SINC, x * x) } else { x.sin() / x }
}

/// d/dx (sin x / x) = (x cos x − sin x) / x², equal to 0 at x = 0 (slope −1/3).
#[inline]
pub fn dsinc(x: f64) -> f64 {
    if x.abs() < SERIES_RADIUS {
        x * horner(&DSINC, x * x)
    } else {
        // Written term by term so that no intermediate overflows for huge finite x.
        x.cos() / x - x.sin() / x / x
    }
}

/// d²/dx² (sin x / x) = (2 sin x − 2x cos x − x² sin x) / x³, equal to −1/3 at x = 0.
#[inline]
pub fn d2sinc(x: f64) -> f64 {
    if x.abs() < SERIES_RADIUS {
        horner(&D2SINC, x * x)
    } else {
        let (s, c) = x.sin_cos();
        -s / x - 2.0 * c / x / x + 2.0 * s / x / x / x
    }
}

/// sinc'(x)/x = (x cos x − sin x)/x³, equal to −1/3 at x = 0: the same series as [`dsinc`] without its
/// factor x (the segment's curvature terms, `crate::segment_dynamics`).
#[inline]
pub fn dsinc_over_x(x: f64) -> f64 {
    if x.abs() < SERIES_RADIUS { horner(&DSINC, x * x) } else { dsinc(x) / x }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dsinc_over_x_is_continuous_at_the_switch_and_minus_a_third_at_zero() {
        assert!((dsinc_over_x(0.0) + 1.0 / 3.0).abs() < 1e-16);
        for x in [0.999_999_999f64, 1.0, -1.0] {
            let closed = (x.cos() / x - x.sin() / (x * x)) / x;
            assert!((closed - horner(&DSINC, x * x)).abs() < 1e-15, "at {x}");
        }
        assert!((dsinc_over_x(0.3) * 0.3 - dsinc(0.3)).abs() < 1e-17);
    }

    #[test]
    fn series_and_closed_forms_agree_at_the_switch() {
        // Just inside and outside the radius both branches are accurate to a few ulps.
        for &x in &[0.999_999f64, 1.0, 1.000_001, -1.0] {
            let closed_d = x.cos() / x - x.sin() / (x * x);
            let series_d = x * horner(&DSINC, x * x);
            assert!((closed_d - series_d).abs() < 1e-15, "dsinc at {x}");
            let (s, c) = f64::sin_cos(x);
            let closed_dd = (2.0 * s - 2.0 * x * c - x * x * s) / (x * x * x);
            assert!((closed_dd - horner(&D2SINC, x * x)).abs() < 1e-14, "d2sinc at {x}");
            assert!((s / x - horner(&SINC, x * x)).abs() < 4e-16, "sinc at {x}");
        }
    }

    #[test]
    fn values_at_zero() {
        assert_eq!(sinc(0.0), 1.0);
        assert_eq!(dsinc(0.0), 0.0);
        assert!((d2sinc(0.0) + 1.0 / 3.0).abs() < 1e-16);
    }

    #[test]
    fn finite_for_huge_arguments() {
        for &x in &[1e10, -1e200, f64::MAX, f64::MIN_POSITIVE, -f64::MIN_POSITIVE] {
            assert!(sinc(x).is_finite() && dsinc(x).is_finite() && d2sinc(x).is_finite(), "{x}");
        }
    }
}
