//! f32 kernels for the host side of inference (Sinkhorn, softmax, probabilities), written so
//! that the compiler vectorises them: SSE2 natively, `simd128` in the wasm build.
//!
//! Why: libm's `expf` is scalar, and an inference pass of the network at 1024 / 768 points
//! takes a few million exponentials in the Sinkhorn loop alone (`BENCHMARKS.md`, "Forward
//! pass"). [`exp`] is a branch-free Cody–Waite reduction and a degree-7 polynomial: within
//! 2 ulp of `f32::exp` on the range that matters (test), 0 below `MIN_EXP_ARG` (where `f32::exp`
//! is below 1.2e-38), saturated at `exp(88)` above 88, NaN for NaN. Reductions keep
//! [`LANES`] partial results, the pattern LLVM turns into vector registers without fast-math.

/// Partial sums / maxima kept by the reductions.
pub const LANES: usize = 8;

/// Below this `exp` returns 0 (`f32::exp` is below 1.2e-38 there: the smallest normal f32
/// or a subnormal).
pub const MIN_EXP_ARG: f32 = -87.33;
const MAX_EXP_ARG: f32 = 88.0;

/// `e^x` (see the module docs for its accuracy).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that k · LN2_HI is exact for |k| ≤ 128.
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5 · 2²³: adding it rounds to the nearest integer and leaves it in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    let c = x.clamp(MIN_EXP_ARG, MAX_EXP_ARG);
    let t = c * LOG2E + ROUND;
    let k = t - ROUND;
    let ki = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let r = c - k * LN2_HI - k * LN2_LO;
    // Taylor to degree 7 on |r| ≤ ln 2 / 2: truncation below 1.5e-8 relative.
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let scale = f32::from_bits(((ki + 127) as u32) << 23);
    let y = p * scale;
    if x < MIN_EXP_ARG {
        0.0
    } else if x.is_nan() {
        x
    } else {
        y
    }
}

/// `xs[i] = e^(xs[i])`.
pub fn exp_in_place(xs: &mut [f32]) {
    for x in xs {
        *x = exp(*x);
    }
}

/// `Σ xs`, in [`LANES`] partial sums.
pub fn sum(xs: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let chunks = xs.chunks_exact(LANES);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for l in 0..LANES {
            acc[l] += c[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `max xs` (−∞ for an empty slice; NaN entries are skipped).
pub fn max(xs: &[f32]) -> f32 {
    let mut acc = [f32::NEG_INFINITY; LANES];
    let chunks = xs.chunks_exact(LANES);
    let tail = chunks
        .remainder()
        .iter()
        .fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    for c in chunks {
        for l in 0..LANES {
            acc[l] = if c[l] > acc[l] { c[l] } else { acc[l] };
        }
    }
    acc.iter().fold(tail, |a, &b| a.max(b))
}

/// `Σ a[i] · b[i]`, in [`LANES`] partial sums.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    let mut acc = [0.0f32; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `max(x, 0)` by a comparison (NaN → 0), not `f32::max`, which is a libm call in wasm.
#[inline(always)]
pub fn relu(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

/// `xs[i] *= a`.
pub fn scale(xs: &mut [f32], a: f32) {
    for x in xs {
        *x *= a;
    }
}

/// `ys[i] += a · xs[i]`.
pub fn axpy(a: f32, xs: &[f32], ys: &mut [f32]) {
    assert_eq!(xs.len(), ys.len());
    for (y, &x) in ys.iter_mut().zip(xs) {
        *y += a * x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i32).abs_diff(b.to_bits() as i32)
    }

    #[test]
    fn exp_is_within_two_ulp_of_libm_where_the_result_is_normal() {
        let mut worst = (0u32, 0.0f32);
        let mut x = -87.0f32;
        while x < 88.0 {
            let d = ulps(exp(x), x.exp());
            if d > worst.0 {
                worst = (d, x);
            }
            x += 0.000_731;
        }
        for x in [0.0f32, -0.0, 1.0, -1.0, 1e-8, -1e-8, 0.5, 88.0, -87.0] {
            let d = ulps(exp(x), x.exp());
            if d > worst.0 {
                worst = (d, x);
            }
        }
        assert!(worst.0 <= 2, "{} ulp at {}", worst.0, worst.1);
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn exp_edges() {
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(-1e30), 0.0);
        assert_eq!(exp(-100.0), 0.0);
        assert!(exp(f32::NAN).is_nan());
        assert!(exp(1e30).is_finite() && exp(1e30) == exp(88.0));
        assert!(exp(MIN_EXP_ARG + 0.01) > 0.0);
    }

    #[test]
    fn reductions_match_the_plain_loops() {
        for n in [0usize, 1, 7, 8, 9, 31, 100] {
            let a: Vec<f32> = (0..n).map(|i| ((i * 37) % 11) as f32 - 5.0).collect();
            let b: Vec<f32> = (0..n).map(|i| ((i * 13) % 7) as f32 * 0.5).collect();
            assert_eq!(sum(&a), a.iter().sum::<f32>());
            assert_eq!(
                dot(&a, &b),
                a.iter().zip(&b).map(|(x, y)| x * y).sum::<f32>()
            );
            assert_eq!(max(&a), a.iter().fold(f32::NEG_INFINITY, |m, &x| m.max(x)));
            let mut y = b.clone();
            axpy(0.5, &a, &mut y);
            assert!(
                y.iter()
                    .zip(a.iter().zip(&b))
                    .all(|(y, (a, b))| *y == b + 0.5 * a)
            );
        }
        assert_eq!(max(&[f32::NAN, 1.0, -2.0]), 1.0);
        assert_eq!(
            [relu(-1.0), relu(2.5), relu(0.0), relu(f32::NAN)],
            [0.0, 2.5, 0.0, 0.0]
        );
    }
}
