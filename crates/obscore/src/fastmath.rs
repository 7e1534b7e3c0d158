//! Branch-free `exp`, `expm1`, `tanh`, `sin` and `cos` over slices, written so that the compiler
//! vectorises them (libm's scalar calls cost 8–20 ns each and dominate tanh networks and
//! unicycles).
//!
//! exp: Cody–Waite reduction y = k·ln2 + r with |r| ≤ ln2/2, a degree-13 Taylor polynomial for
//! e^r − 1 (truncation below 2⁻⁵⁶ relative), and 2^k applied in two halves so that subnormal
//! results come out right. tanh(x) = e/(e + 2) with e = expm1(2|x|), which has no cancellation
//! for small |x|. sin/cos: x = k·π/2 + r with π/2 as two 33-bit parts (k·part exact for
//! |k| < 2^19) and the double nearest the rest, fdlibm's kernels `__kernel_sin`/`__kernel_cos` on |r| ≤ π/4, the quadrant k mod 4
//! chosen by arithmetic; |x| > [`TRIG_LIMIT`] and non-finite x go to libm in a second pass.
//! Measured errors against libm are in the tests (a few ulp).

const LOG2E: f64 = std::f64::consts::LOG2_E;
// ln 2 split so that k·LN2_HI is exact for |k| < 2^11
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5·2^52: adding and subtracting it rounds to the nearest integer.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// a·b + c, fused when `F` (only in code compiled for FMA: elsewhere `mul_add` is a libm call).
#[inline(always)]
fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// e^r − 1 for |r| ≤ ln2/2 (Taylor to r^13/13!), by Estrin's scheme: four levels of
/// independent multiply-adds instead of a chain of eleven, so vector units stay busy.
#[inline(always)]
fn expm1_reduced<const F: bool>(r: f64) -> f64 {
    const C: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362880.0,
        1.0 / 3628800.0,
        1.0 / 39916800.0,
        1.0 / 479001600.0,
        1.0 / 6227020800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let q0 = madd::<F>(C[1], r, C[0]);
    let q1 = madd::<F>(C[3], r, C[2]);
    let q2 = madd::<F>(C[5], r, C[4]);
    let q3 = madd::<F>(C[7], r, C[6]);
    let q4 = madd::<F>(C[9], r, C[8]);
    let q5 = madd::<F>(C[11], r, C[10]);
    let s0 = madd::<F>(q1, r2, q0);
    let s1 = madd::<F>(q3, r2, q2);
    let s2 = madd::<F>(q5, r2, q4);
    let p = madd::<F>(madd::<F>(s2, r4, s1), r4, s0);
    madd::<F>(r2, p, r)
}

/// Splits y into (k, r) with y = k·ln2 + r; k returned as an integer in an i64.
#[inline(always)]
fn reduce(y: f64) -> (i64, f64) {
    let t = y * LOG2E + ROUND;
    let kf = t - ROUND;
    let k = (t.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    (k, (y - kf * LN2_HI) - kf * LN2_LO)
}

#[inline(always)]
fn pow2(k: i64) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// e^x, branch-free.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_impl::<false>(x)
}

/// e^x; `F` selects fused multiply-adds (see [`madd`]).
#[inline(always)]
pub fn exp_impl<const F: bool>(x: f64) -> f64 {
    let y = x.clamp(-746.0, 710.0);
    let (k, r) = reduce(y);
    let p = 1.0 + expm1_reduced::<F>(r);
    let k1 = k >> 1;
    let v = p * pow2(k1) * pow2(k - k1);
    // NaN stays NaN (clamp keeps it); the clamp makes ±∞ give ∞ and 0
    if x.is_nan() {
        x
    } else {
        v
    }
}

/// e^x − 1 for 0 ≤ x ≤ 40 (what tanh needs), accurate for small x.
#[inline(always)]
fn expm1_nonneg<const F: bool>(x: f64) -> f64 {
    let (k, r) = reduce(x);
    let s = pow2(k);
    // 2^k (e^r − 1) + (2^k − 1): exact for k = 0, no cancellation for k ≥ 1
    madd::<F>(s, expm1_reduced::<F>(r), s - 1.0)
}

/// tanh x, branch-free; tanh(±20) is ±1 to double precision, so |x| is clamped there.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    tanh_impl::<false>(x)
}

/// tanh x; `F` selects fused multiply-adds (see [`madd`]).
#[inline(always)]
pub fn tanh_impl<const F: bool>(x: f64) -> f64 {
    let a = x.abs().min(20.0);
    let e = expm1_nonneg::<F>(2.0 * a);
    let t = e / (e + 2.0);
    let t = t.copysign(x);
    if x.is_nan() {
        x
    } else {
        t
    }
}

/// |x| up to which the vectorised sin/cos reduce accurately (x = k·π/2 + r with |k| < 2^19).
pub const TRIG_LIMIT: f64 = 823_549.6;
const INV_PIO2: f64 = f64::from_bits(0x3fe4_5f30_6dc9_c883);
// π/2 = PIO2_1 + PIO2_2 + PIO2_3 + O(2^-119): two 33-bit parts (k·part exact) and the double
// nearest the rest (fdlibm e_rem_pio2.c's pio2_1, pio2_2, pio2_2t)
const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e03_7073);

/// (sin r, cos r) for |r| ≤ π/4: fdlibm's `__kernel_sin` and `__kernel_cos` (tail y = 0),
/// minimax polynomials with errors below 2^-58.
#[inline(always)]
fn sin_cos_reduced<const F: bool>(r: f64) -> (f64, f64) {
    // fdlibm's coefficients, bit for bit
    const S: [f64; 6] = [
        f64::from_bits(0xbfc5_5555_5555_5549),
        f64::from_bits(0x3f81_1111_1110_f8a6),
        f64::from_bits(0xbf2a_01a0_19c1_61d5),
        f64::from_bits(0x3ec7_1de3_57b1_fe7d),
        f64::from_bits(0xbe5a_e5e6_8a2b_9ceb),
        f64::from_bits(0x3de5_d93a_5acf_d57c),
    ];
    const C: [f64; 6] = [
        f64::from_bits(0x3fa5_5555_5555_554c),
        f64::from_bits(0xbf56_c16c_16c1_5177),
        f64::from_bits(0x3efa_01a0_19cb_1590),
        f64::from_bits(0xbe92_7e4f_809c_52ad),
        f64::from_bits(0x3e21_ee9e_bdb4_b1c4),
        f64::from_bits(0xbda8_fae9_be88_38d4),
    ];
    let z = r * r;
    let ps = madd::<F>(
        z,
        madd::<F>(z, madd::<F>(z, madd::<F>(z, S[5], S[4]), S[3]), S[2]),
        S[1],
    );
    let sin = madd::<F>(r * z, madd::<F>(z, ps, S[0]), r);
    let pc = madd::<F>(
        z,
        madd::<F>(
            z,
            madd::<F>(z, madd::<F>(z, madd::<F>(z, C[5], C[4]), C[3]), C[2]),
            C[1],
        ),
        C[0],
    );
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos = w + (((1.0 - w) - hz) + z * (z * pc));
    (sin, cos)
}

/// (sin x, cos x) for |x| ≤ [`TRIG_LIMIT`], branch-free (outside it the value is meaningless:
/// the slice functions redo those lanes with libm).
#[inline(always)]
pub fn sin_cos_impl<const F: bool>(x: f64) -> (f64, f64) {
    let t = x * INV_PIO2 + ROUND;
    let kf = t - ROUND;
    let k = (t.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let (s, c) = sin_cos_reduced::<F>(r);
    // quadrant q = k mod 4: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s)
    let odd = (k & 1) != 0;
    let (s1, c1) = if odd { (c, s) } else { (s, c) };
    let sin_neg = (k & 2) != 0;
    let cos_neg = ((k + 1) & 2) != 0;
    (
        if sin_neg { -s1 } else { s1 },
        if cos_neg { -c1 } else { c1 },
    )
}

/// Lanes the vectorised trig cannot reduce (|x| > [`TRIG_LIMIT`], ±∞, NaN) get libm's value.
#[inline(always)]
fn trig_fixup(src: &[f64], mut f: impl FnMut(usize, f64)) {
    for (i, &x) in src.iter().enumerate() {
        // NaN fails the comparison too
        if x.abs().partial_cmp(&TRIG_LIMIT) != Some(std::cmp::Ordering::Less) {
            f(i, x);
        }
    }
}

/// dst[i] = sin(src[i]); `F` selects fused multiply-adds.
#[inline(always)]
pub fn sin_into<const F: bool>(dst: &mut [f64], src: &[f64]) {
    map(dst, src, |x| sin_cos_impl::<F>(x).0);
    trig_fixup(src, |i, x| dst[i] = x.sin());
}

/// dst[i] = cos(src[i]); `F` selects fused multiply-adds.
#[inline(always)]
pub fn cos_into<const F: bool>(dst: &mut [f64], src: &[f64]) {
    map(dst, src, |x| sin_cos_impl::<F>(x).1);
    trig_fixup(src, |i, x| dst[i] = x.cos());
}

/// sin[i], cos[i] = sin(src[i]), cos(src[i]); `F` selects fused multiply-adds.
#[inline(always)]
pub fn sin_cos_into<const F: bool>(sin: &mut [f64], cos: &mut [f64], src: &[f64]) {
    for ((s, c), &x) in sin.iter_mut().zip(cos.iter_mut()).zip(src) {
        (*s, *c) = sin_cos_impl::<F>(x);
    }
    trig_fixup(src, |i, x| (sin[i], cos[i]) = x.sin_cos());
}

/// The (sin, cos) of a slice, vectorised for AVX2 + FMA when the CPU has them.
pub fn sin_cos_slice(sin: &mut [f64], cos: &mut [f64], src: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn fused(sin: &mut [f64], cos: &mut [f64], src: &[f64]) {
            sin_cos_into::<true>(sin, cos, src)
        }
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { fused(sin, cos, src) };
        return;
    }
    sin_cos_into::<false>(sin, cos, src)
}

/// True when the CPU has AVX2 and FMA (the hot loops have a version compiled for them).
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[inline(always)]
fn map(dst: &mut [f64], src: &[f64], f: impl Fn(f64) -> f64) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = f(s);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn map_avx2(dst: &mut [f64], src: &[f64], f: impl Fn(f64) -> f64) {
    map(dst, src, f)
}

#[inline(always)]
fn map_dispatch(
    dst: &mut [f64],
    src: &[f64],
    fused: impl Fn(f64) -> f64,
    plain: impl Fn(f64) -> f64,
) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { map_avx2(dst, src, fused) };
        return;
    }
    let _ = fused;
    map(dst, src, plain)
}

/// dst[i] = exp(src[i]).
pub fn exp_slice(dst: &mut [f64], src: &[f64]) {
    map_dispatch(dst, src, exp_impl::<true>, exp_impl::<false>)
}

/// dst[i] = tanh(src[i]).
pub fn tanh_slice(dst: &mut [f64], src: &[f64]) {
    map_dispatch(dst, src, tanh_impl::<true>, tanh_impl::<false>)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let ulp = f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / ulp
    }

    #[test]
    fn exp_matches_libm_within_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut x = -700.0;
        while x < 700.0 {
            worst = worst.max(ulps(exp(x), x.exp()));
            x += 0.01379;
        }
        for &x in &[0.0, 1e-300, -1e-300, 1e-10, -1e-10, 0.5, -0.5, 88.7, -708.3] {
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst < 4.0, "worst {worst} ulp");
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        // subnormal results
        let s = exp(-740.0);
        assert!((s - (-740.0f64).exp()).abs() <= 2.0 * 4.9e-324, "{s}");
    }

    /// Error in ulp of the larger of |value| and 2^-60 (sin near its zeros is compared in
    /// absolute terms there).
    fn trig_err(a: f64, b: f64) -> f64 {
        let scale = f64::EPSILON * b.abs().max(1.0 / (1u64 << 60) as f64);
        (a - b).abs() / scale
    }

    #[test]
    fn sin_cos_match_libm_within_a_few_ulp() {
        let mut worst = [0.0f64; 4];
        let mut check = |x: f64| {
            let (s, c) = sin_cos_impl::<false>(x);
            let (sf, cf) = sin_cos_impl::<true>(x);
            let (ls, lc) = x.sin_cos();
            for (w, e) in worst.iter_mut().zip([
                trig_err(s, ls),
                trig_err(c, lc),
                trig_err(sf, ls),
                trig_err(cf, lc),
            ]) {
                *w = w.max(e);
            }
        };
        let mut x = -50.0;
        while x < 50.0 {
            check(x);
            x += 0.000_731;
        }
        let mut x = -TRIG_LIMIT;
        while x < TRIG_LIMIT {
            check(x);
            x += 17.123_456_7;
        }
        let pi = std::f64::consts::PI;
        for &x in &[
            0.0,
            -0.0,
            1e-300,
            -1e-12,
            0.785,
            pi / 4.0,
            pi / 2.0,
            pi,
            1.5 * pi,
            2.0 * pi,
            -pi / 2.0,
            1e5 * pi,
            TRIG_LIMIT,
        ] {
            check(x);
        }
        assert!(worst.iter().all(|&w| w < 4.0), "worst {worst:?} ulp");
    }

    #[test]
    fn sin_cos_slices_fall_back_to_libm_outside_the_reduction() {
        let src = [
            0.3,
            1e7,
            -3e12,
            f64::INFINITY,
            f64::NAN,
            -2.5,
            TRIG_LIMIT * 1.01,
        ];
        let (mut s, mut c) = ([0.0; 7], [0.0; 7]);
        sin_cos_slice(&mut s, &mut c, &src);
        let (mut s1, mut c1) = ([0.0; 7], [0.0; 7]);
        sin_into::<false>(&mut s1, &src);
        cos_into::<false>(&mut c1, &src);
        for (i, &x) in src.iter().enumerate() {
            for (v, l) in [
                (s[i], x.sin()),
                (c[i], x.cos()),
                (s1[i], x.sin()),
                (c1[i], x.cos()),
            ] {
                assert!(
                    (v.is_nan() && l.is_nan()) || trig_err(v, l) < 4.0,
                    "x = {x}: {v} vs {l}"
                );
            }
        }
    }

    #[test]
    fn tanh_matches_libm_within_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut x = -25.0;
        while x < 25.0 {
            worst = worst.max(ulps(tanh(x), x.tanh()));
            x += 0.000917;
        }
        for &x in &[
            1e-300, -1e-300, 1e-12, -3e-9, 0.3465, 0.3466, 19.99, -20.0, 40.0, 1e300,
        ] {
            worst = worst.max(ulps(tanh(x), x.tanh()));
        }
        assert!(worst < 4.0, "worst {worst} ulp");
        let mut worst_fused = 0.0f64;
        let mut x = -25.0;
        while x < 25.0 {
            worst_fused = worst_fused.max(ulps(tanh_impl::<true>(x), x.tanh()));
            x += 0.00917;
        }
        assert!(worst_fused < 4.0, "fused: worst {worst_fused} ulp");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert!(tanh(f64::NAN).is_nan());
    }
}
