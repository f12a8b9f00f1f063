//! The ELU activation (α = 1) and its slope, with an `exp(x) − 1` of our
//! own for its negative half.
//!
//! Why not `f64::exp_m1`: the activation runs on every hidden unit of
//! every sample of every minibatch, and libm's scalar `expm1` took a third
//! of an update (`perf`, session 22). The one here is branch-free
//! arithmetic the compiler can vectorise, within 2 ulp of libm's (tested),
//! and the same bits on every machine and C library — libm's `expm1` is
//! the platform's.

/// ELU with α = 1: `x` for x > 0, `eˣ − 1` otherwise (NaN stays NaN).
#[inline]
pub fn elu(x: f64) -> f64 {
    if x > 0.0 {
        x
    } else {
        exp_m1_nonpositive(x)
    }
}

/// d ELU / dx from the pre-activation `x` and the ELU's output `y`: for
/// x ≤ 0 the slope eˣ is y + 1, so the backward pass needs no exponential
/// of its own (the forward pass's output is kept as the next layer's input).
#[inline]
pub fn elu_slope(x: f64, y: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else {
        y + 1.0
    }
}

/// Below this, `eˣ − 1` rounds to −1 (e⁻⁴⁰ ≈ 4·10⁻¹⁸, under half an ulp
/// of 1).
const SATURATED: f64 = -40.0;

/// 1/n! for n = 2 … 13.
const TAYLOR: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// `eˣ − 1` for x ≤ 0 (NaN for NaN), without cancellation near 0.
///
/// x = k·ln 2 + r with |r| ≤ ln 2 / 2 (Cody–Waite: ln 2 in two parts, so
/// k·ln2_hi is exact), `eʳ − 1` by its Taylor series to r¹³ (the first term
/// left out, r¹⁴/14!, is under 10⁻¹⁷ of r), and `eˣ − 1 = 2ᵏ·(eʳ − 1) +
/// (2ᵏ − 1)`, where both products by 2ᵏ and 2ᵏ − 1 are exact for the k
/// that occur (−58 … 0).
#[inline]
fn exp_m1_nonpositive(x: f64) -> f64 {
    // fdlibm's split: ln2_hi has 32 significant bits, so k · ln2_hi is
    // exact for |k| < 2²⁰; ln2_lo is the rest of ln 2.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // Adding 1.5 · 2⁵² rounds a number below 2⁵¹ to an integer.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // Written so that NaN fails the comparison and stays NaN.
    let x = if x < SATURATED { SATURATED } else { x };
    let shifted = x * std::f64::consts::LOG2_E + ROUND;
    let k = shifted - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // (eʳ − 1 − r) / r² = 1/2! + r/3! + … + r¹¹/13!, by Horner.
    let mut q = TAYLOR[TAYLOR.len() - 1];
    for c in TAYLOR[..TAYLOR.len() - 1].iter().rev() {
        q = c + r * q;
    }
    let p = r + r * r * q;
    // 2ᵏ from its exponent bits (k ≥ −58: a normal number); `shifted`
    // lies in [2⁵², 2⁵³), where the ulp is 1, so its bits are ROUND's plus
    // k — integer arithmetic the compiler vectorises, unlike a cast. NaN
    // gives nonsense bits here, but `p` is NaN and carries it.
    let k_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let two_k = f64::from_bits(k_bits.wrapping_add(1023) << 52);
    two_k * p + (two_k - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite numbers of
    /// the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0; // 0 and −0 too
        }
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn exp_m1_is_within_two_ulp_of_libm_over_the_negative_half() {
        let mut worst = 0;
        // Dense near 0 (where cancellation would show), then out to where
        // it saturates, and across the range reduction's boundaries.
        let near_zero = (1..=2000).map(|i| -f64::from(i) * 1e-6);
        let wide = (0..=200_000).map(|i| -f64::from(i) * 2.5e-4);
        let tiny = [-1e-300, -1e-20, -1e-10, -f64::MIN_POSITIVE];
        for x in near_zero.chain(wide).chain(tiny) {
            let (ours, libm) = (exp_m1_nonpositive(x), x.exp_m1());
            worst = worst.max(ulps(ours, libm));
            assert!(ulps(ours, libm) <= 2, "{x}: {ours:e} vs {libm:e}");
        }
        assert!(
            worst >= 1,
            "an identical result everywhere would mean libm was called"
        );
    }

    #[test]
    fn exp_m1_saturates_and_keeps_its_edge_cases() {
        assert_eq!(exp_m1_nonpositive(0.0), 0.0);
        assert_eq!(exp_m1_nonpositive(-40.0), -1.0);
        assert_eq!(exp_m1_nonpositive(-1e6), -1.0);
        assert_eq!(exp_m1_nonpositive(f64::NEG_INFINITY), -1.0);
        assert!(exp_m1_nonpositive(f64::NAN).is_nan());
        assert!(elu(f64::NAN).is_nan());
    }

    #[test]
    fn elu_is_the_identity_above_zero_and_its_slope_the_exponential_below() {
        for k in -400..=400 {
            let x = f64::from(k) / 20.0;
            let y = elu(x);
            if x > 0.0 {
                assert_eq!(y, x);
            }
            let exact = if x > 0.0 { 1.0 } else { x.exp() };
            let slope = elu_slope(x, y);
            assert!(
                (slope - exact).abs() <= 4.0 * f64::EPSILON,
                "{x}: {slope} vs {exact}"
            );
        }
    }
}
