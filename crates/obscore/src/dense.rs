//! Dense kernels on row-major slices: matrix products through faer (sequential: callers
//! parallelise over blocks themselves, which keeps results independent of the thread count),
//! and the small Cholesky-based kernels of the placement methods (`log det`, triangular
//! solves, whitened Gram matrices).

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// Cleans the vector register state after faer's AVX/AVX-512 kernels.
///
/// faer's gemm leaves the AVX-512 registers zmm16–31 dirty; the SSE-encoded code that follows
/// (libm's `tanh`, `exp`, ... in the tapes and native models) then pays a state-transition
/// penalty on every instruction. Measured on this machine: `tanh` over 16384 values took
/// 0.14 ms before one 64×64 gemm and 3.5 ms after it; zeroing zmm16–31 and `vzeroupper`
/// restores 0.17 ms (`vzeroupper` alone does not, as it leaves zmm16–31 alone).
#[inline]
pub fn clear_upper_registers() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F is available; the asm only zeroes caller-saved registers it
            // declares as clobbered.
            unsafe { zero_avx512() }
        } else if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: AVX is available.
            unsafe { std::arch::x86_64::_mm256_zeroupper() }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn zero_avx512() {
    // SAFETY: the registers are declared as outputs (clobbered); no memory is touched.
    unsafe {
        std::arch::asm!(
            "vpxord zmm16, zmm16, zmm16",
            "vpxord zmm17, zmm17, zmm17",
            "vpxord zmm18, zmm18, zmm18",
            "vpxord zmm19, zmm19, zmm19",
            "vpxord zmm20, zmm20, zmm20",
            "vpxord zmm21, zmm21, zmm21",
            "vpxord zmm22, zmm22, zmm22",
            "vpxord zmm23, zmm23, zmm23",
            "vpxord zmm24, zmm24, zmm24",
            "vpxord zmm25, zmm25, zmm25",
            "vpxord zmm26, zmm26, zmm26",
            "vpxord zmm27, zmm27, zmm27",
            "vpxord zmm28, zmm28, zmm28",
            "vpxord zmm29, zmm29, zmm29",
            "vpxord zmm30, zmm30, zmm30",
            "vpxord zmm31, zmm31, zmm31",
            "vzeroupper",
            out("zmm16") _, out("zmm17") _, out("zmm18") _, out("zmm19") _,
            out("zmm20") _, out("zmm21") _, out("zmm22") _, out("zmm23") _,
            out("zmm24") _, out("zmm25") _, out("zmm26") _, out("zmm27") _,
            out("zmm28") _, out("zmm29") _, out("zmm30") _, out("zmm31") _,
            options(nomem, nostack, preserves_flags),
        );
    }
}

/// dst (r × c) = alpha · a (r × k) · b (k × c) [+ dst when `accumulate`], all row-major.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    dst: &mut [f64],
    a: &[f64],
    b: &[f64],
    r: usize,
    k: usize,
    c: usize,
    alpha: f64,
    accumulate: bool,
) {
    if r == 0 || c == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..r * c].fill(0.0);
        }
        return;
    }
    let dst = MatMut::from_row_major_slice_mut(&mut dst[..r * c], r, c);
    let a = MatRef::from_row_major_slice(&a[..r * k], r, k);
    let b = MatRef::from_row_major_slice(&b[..k * c], k, c);
    let beta = if accumulate {
        Accum::Add
    } else {
        Accum::Replace
    };
    matmul(dst, beta, a, b, alpha, Par::Seq);
    clear_upper_registers();
}

/// w (s × s) += alpha · dᵀ d for d (rows × s) row-major.
pub fn add_gram(w: &mut [f64], d: &[f64], rows: usize, s: usize, alpha: f64) {
    if rows == 0 || s == 0 {
        return;
    }
    if rows * s * s <= 4096 {
        for r in 0..rows {
            let row = &d[r * s..(r + 1) * s];
            for i in 0..s {
                let ai = alpha * row[i];
                if ai != 0.0 {
                    for (wij, &dj) in w[i * s..(i + 1) * s].iter_mut().zip(row) {
                        *wij += ai * dj;
                    }
                }
            }
        }
        return;
    }
    let dst = MatMut::from_row_major_slice_mut(&mut w[..s * s], s, s);
    let dm = MatRef::from_row_major_slice(&d[..rows * s], rows, s);
    matmul(dst, Accum::Add, dm.transpose(), dm, alpha, Par::Seq);
    clear_upper_registers();
}

/// `inv = L⁻¹` (row-major, zero above the diagonal) for the row-major lower factor `L` of
/// [`cholesky_logdet`] (its strict upper part is not read).
pub(crate) fn lower_inverse(l: &[f64], s: usize, inv: &mut [f64]) {
    inv[..s * s].fill(0.0);
    // column c of L⁻¹ solves L x = e_c; x_i = 0 for i < c
    for c in 0..s {
        inv[c * s + c] = 1.0 / l[c * s + c];
        for i in c + 1..s {
            let mut v = 0.0;
            for k in c..i {
                v += l[i * s + k] * inv[k * s + c];
            }
            inv[i * s + c] = -v / l[i * s + i];
        }
    }
}

/// `dst = A · Y` for `A` row-major `m × s` and the columns of `y` (each of length `s`,
/// concatenated; `dst` likewise with columns of length `m`).
pub(crate) fn times_columns(a: &[f64], m: usize, s: usize, y: &[f64], dst: &mut [f64]) {
    let n = y.len() / s.max(1);
    if n == 0 || s == 0 || m == 0 {
        return;
    }
    let am = MatRef::from_row_major_slice(&a[..m * s], m, s);
    let ym = MatRef::from_column_major_slice(&y[..n * s], s, n);
    let dm = MatMut::from_column_major_slice_mut(&mut dst[..n * m], m, n);
    matmul(dm, Accum::Replace, am, ym, 1.0, Par::Seq);
    clear_upper_registers();
}

// Small dense kernels of the placement methods (s is a few tens: unblocked row-major loops beat a
// general library here).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Cholesky factorisation in place of the symmetric row-major `s x s` matrix `a` (the lower
/// triangle is read, `L` is written there). Returns `log det a`, or `None` when a pivot is not
/// above `tol` (the matrix is treated as singular) or not finite.
pub fn cholesky_logdet(a: &mut [f64], s: usize, tol: f64) -> Option<f64> {
    cholesky::<true>(a, s, tol)
}

/// The factorisation of [`cholesky_logdet`] without the determinant (no logarithms; the same
/// factor bit for bit): `false` when a pivot is not above `tol` or not finite.
pub fn cholesky_in_place(a: &mut [f64], s: usize, tol: f64) -> bool {
    cholesky::<false>(a, s, tol).is_some()
}

fn cholesky<const LOGDET: bool>(a: &mut [f64], s: usize, tol: f64) -> Option<f64> {
    let mut logdet = 0.0;
    for i in 0..s {
        let (lo, hi) = a.split_at_mut(i * s);
        let ri = &mut hi[..s];
        for j in 0..i {
            let rj = &lo[j * s..j * s + s];
            let v = (ri[j] - dot(&ri[..j], &rj[..j])) / rj[j];
            ri[j] = v;
        }
        let d = ri[i] - dot(&ri[..i], &ri[..i]);
        if !(d > tol && d.is_finite()) {
            return None;
        }
        let l = d.sqrt();
        ri[i] = l;
        if LOGDET {
            logdet += l.ln();
        }
    }
    Some(2.0 * logdet)
}

/// Solves `L y = b` in place (`L` from [`cholesky_logdet`]).
#[inline]
pub(crate) fn forward_solve(l: &[f64], s: usize, y: &mut [f64]) {
    for i in 0..s {
        let row = &l[i * s..i * s + s];
        let v = (y[i] - dot(&row[..i], &y[..i])) / row[i];
        y[i] = v;
    }
}

/// For the factor `gcols` (q columns of length s): `B = L^{-1} G`, and the small Gram matrix
/// `B^T B` (q x q, row-major) written to `gram`. `y` is scratch of length `q * s`.
pub(crate) fn whitened_gram(
    l: &[f64],
    s: usize,
    gcols: &[f64],
    q: usize,
    y: &mut [f64],
    gram: &mut [f64],
) {
    y[..q * s].copy_from_slice(gcols);
    for c in 0..q {
        forward_solve(l, s, &mut y[c * s..(c + 1) * s]);
    }
    for a in 0..q {
        for b in 0..=a {
            let v = dot(&y[a * s..(a + 1) * s], &y[b * s..(b + 1) * s]);
            gram[a * q + b] = v;
            gram[b * q + a] = v;
        }
    }
}

/// `log det(I + A)` for a small PSD `A` (q x q, row-major; overwritten).
pub(crate) fn logdet_identity_plus(a: &mut [f64], q: usize) -> f64 {
    for i in 0..q {
        a[i * q + i] += 1.0;
    }
    cholesky_logdet(a, q, 0.0).unwrap_or(f64::NEG_INFINITY)
}

/// Makes a row-major square matrix exactly symmetric: w ← (w + wᵀ)/2.
pub fn symmetrize(w: &mut [f64], s: usize) {
    for i in 0..s {
        for j in i + 1..s {
            let v = 0.5 * (w[i * s + j] + w[j * s + i]);
            w[i * s + j] = v;
            w[j * s + i] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_kernels_match_the_loops() {
        let s = 7;
        let mut a: Vec<f64> = (0..s * s).map(|i| (i as f64 * 0.37).sin()).collect();
        for i in 0..s {
            a[i * s + i] += 4.0;
        }
        let mut m = vec![0.0; s * s];
        gemm(&mut m, &a, &transpose(&a, s), s, s, s, 1.0, false);
        let mut l = m.clone();
        cholesky_logdet(&mut l, s, 0.0).unwrap();
        let y: Vec<f64> = (0..5 * s).map(|i| (i as f64 * 0.11).cos()).collect();
        let mut slow = y.clone();
        for col in slow.chunks_exact_mut(s) {
            forward_solve(&l, s, col);
        }
        let mut inv = vec![0.0; s * s];
        lower_inverse(&l, s, &mut inv);
        let mut viainv = vec![0.0; 5 * s];
        times_columns(&inv, s, s, &y, &mut viainv);
        for (f, w) in viainv.iter().zip(&slow) {
            assert!((f - w).abs() <= 1e-12 * (1.0 + w.abs()));
        }
        let mut prod = vec![0.0; 5 * s];
        times_columns(&a, s, s, &y, &mut prod);
        for c in 0..5 {
            for r in 0..s {
                let want: f64 = (0..s).map(|k| a[r * s + k] * y[c * s + k]).sum();
                assert!((prod[c * s + r] - want).abs() <= 1e-13 * (1.0 + want.abs()));
            }
        }
    }

    fn transpose(a: &[f64], s: usize) -> Vec<f64> {
        (0..s * s).map(|t| a[(t % s) * s + t / s]).collect()
    }

    #[test]
    fn gemm_matches_loops() {
        let (r, k, c) = (3, 4, 5);
        let a: Vec<f64> = (0..r * k).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..k * c).map(|i| (i as f64 * 0.11).cos()).collect();
        let mut d = vec![1.0; r * c];
        gemm(&mut d, &a, &b, r, k, c, 2.0, true);
        for i in 0..r {
            for j in 0..c {
                let e: f64 = (0..k).map(|l| a[i * k + l] * b[l * c + j]).sum::<f64>() * 2.0 + 1.0;
                assert!((d[i * c + j] - e).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn gram_small_and_large_agree() {
        for &(rows, s) in &[(3usize, 4usize), (40, 30)] {
            let d: Vec<f64> = (0..rows * s).map(|i| (i as f64 * 0.7).sin()).collect();
            let mut w = vec![0.0; s * s];
            add_gram(&mut w, &d, rows, s, 0.5);
            for i in 0..s {
                for j in 0..s {
                    let e: f64 = (0..rows).map(|r| d[r * s + i] * d[r * s + j]).sum::<f64>() * 0.5;
                    assert!((w[i * s + j] - e).abs() < 1e-12);
                }
            }
        }
    }
}
