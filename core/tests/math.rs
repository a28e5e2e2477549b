//! The deterministic `exp` against f64.

use sgreg_core::math::{exp, sum_exp, sum_exp_offset};

#[test]
fn exp_is_accurate_over_the_whole_range() {
    let mut worst = 0.0f64;
    let mut x = -87.3f32;
    while x < 88.7 {
        let (got, want) = (f64::from(exp(x)), f64::from(x).exp());
        worst = worst.max(((got - want) / want).abs());
        x += 0.001_37;
    }
    assert!(worst < 2e-7, "worst relative error {worst:e}");
}

#[test]
fn exp_saturates_and_is_exact_at_zero() {
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(-100.0), 0.0);
    assert_eq!(exp(f32::NEG_INFINITY), 0.0);
    assert!(exp(100.0) > 3.0e38 && exp(100.0).is_finite());
}

#[test]
fn split_sums_match_a_plain_sum() {
    let values: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
    let offsets: Vec<f32> = (0..37).map(|i| (i as f32 * 0.11).cos()).collect();
    let plain: f64 = values.iter().map(|&v| f64::from(v - 1.0).exp()).sum();
    assert!((f64::from(sum_exp(&values, 1.0)) - plain).abs() < 1e-5 * plain);
    let plain: f64 = values.iter().zip(&offsets).map(|(&v, &o)| f64::from(v + o - 1.0).exp()).sum();
    assert!((f64::from(sum_exp_offset(&values, &offsets, 1.0)) - plain).abs() < 1e-5 * plain);
}
