//! Order statistics, and the normal distribution truncated to an interval.

/// The `q`-quantile of `v` by nearest rank (`v` is reordered in place); 0 for an empty slice.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

/// The complementary error function `erfc(x)`, by the Chebyshev fit of
/// Numerical Recipes (`erfcc`): fractional error under 1.2e-7 for every `x`.
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98 + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = if z.is_finite() { t * (-z * z + poly).exp() } else { 0.0 };
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The standard normal's upper tail `P(X > x)` (`x = +-inf` allowed).
fn upper_tail(x: f64) -> f64 {
    0.5 * erfc(x * std::f64::consts::FRAC_1_SQRT_2)
}

/// The standard normal's density (0 at `+-inf`).
fn density(x: f64) -> f64 {
    if x.is_finite() {
        (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
    } else {
        0.0
    }
}

/// `P(a < X < b)` of the standard normal, from the tail the interval lies
/// in (so that an interval far in one tail keeps its relative accuracy).
fn mass(a: f64, b: f64) -> f64 {
    if a >= 0.0 {
        upper_tail(a) - upper_tail(b)
    } else if b <= 0.0 {
        upper_tail(-b) - upper_tail(-a)
    } else {
        1.0 - upper_tail(-a) - upper_tail(b)
    }
}

/// A normal distribution `N(mu, sigma^2)` truncated to `[lo, hi]` (either
/// bound may be infinite): its mean and the half-width of its central 95 %
/// interval about that mean (the larger of the two sides: the truncated
/// distribution is skewed). `None` when `sigma` is not positive, the
/// interval is empty, or it holds none of the distribution in `f64` (a
/// bound beyond about 37 sigma on the far side).
pub fn truncated_normal(mu: f64, sigma: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    if !(sigma > 0.0 && lo < hi && mu.is_finite()) {
        return None;
    }
    let (a, b) = ((lo - mu) / sigma, (hi - mu) / sigma);
    let z = mass(a, b);
    if !(z > 0.0) {
        return None;
    }
    let mean = mu + sigma * (density(a) - density(b)) / z;
    // the quantiles by bisection of the truncated distribution function, on
    // the part of the interval within 40 sigma of mu (finite, and all of the mass)
    let (x0, x1) = (a.max(-40.0), b.min(40.0));
    let quantile = |p: f64| {
        let (mut l, mut h) = (x0, x1);
        for _ in 0..100 {
            let m = 0.5 * (l + h);
            if mass(a, m) < p * z {
                l = m;
            } else {
                h = m;
            }
        }
        mu + sigma * 0.5 * (l + h)
    };
    let half = (mean - quantile(0.025)).max(quantile(0.975) - mean);
    Some((mean, half))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfc_matches_tabulated_values() {
        // erfc(0.5), erfc(1), erfc(2), erfc(3) to 9 digits (Abramowitz and Stegun, table 7.1)
        for (x, v) in [(0.5, 0.479_500_122), (1.0, 0.157_299_207), (2.0, 0.004_677_735), (3.0, 2.209_050e-5)] {
            assert!((erfc(x) - v).abs() < 1.2e-7 * v, "erfc({x}) = {}", erfc(x));
            assert!((erfc(-x) - (2.0 - v)).abs() < 1e-7, "erfc(-{x})");
        }
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
    }

    #[test]
    fn a_normal_truncated_far_from_its_mean_piles_up_at_the_bound() {
        // untruncated: the mean, and 1.96 sigma
        let (m, h) = truncated_normal(1.0, 2.0, f64::NEG_INFINITY, f64::INFINITY).unwrap();
        assert!((m - 1.0).abs() < 1e-9 && (h - 1.96 * 2.0).abs() < 1e-3, "{m} {h}");
        // cut at the mean: the half-normal's mean mu - sigma sqrt(2 / pi)
        let (m, _) = truncated_normal(0.0, 1.0, f64::NEG_INFINITY, 0.0).unwrap();
        assert!((m + (2.0 / std::f64::consts::PI).sqrt()).abs() < 1e-6, "{m}");
        // a bound 1.17 sigma below the mean: mean mu - sigma phi(b) / Phi(b) (1.663 sigma)
        let (m, h) = truncated_normal(0.0, 1.0, f64::NEG_INFINITY, -1.17).unwrap();
        assert!((m + 1.663).abs() < 2e-3 && m < -1.17 && h > 0.0 && h < 1.96, "{m} {h}");
        // far in the upper tail (8 to 9 sigma): the mean just inside the lower bound,
        // about sigma / 8 from it (the Mills ratio)
        let (m, h) = truncated_normal(0.0, 1.0, 8.0, 9.0).unwrap();
        assert!(m > 8.0 && m < 8.0 + 1.0 / 8.0 + 1e-3 && h < 0.5, "{m} {h}");
        // beyond what the prior can say, or empty
        assert!(truncated_normal(0.0, 1.0, 50.0, 60.0).is_none());
        assert!(truncated_normal(0.0, 1.0, 1.0, 1.0).is_none());
        assert!(truncated_normal(0.0, 0.0, -1.0, 1.0).is_none());
    }
}
