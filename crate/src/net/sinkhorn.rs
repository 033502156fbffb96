//! From the score map to matching probabilities: DCP's row softmax and BPNet's log-domain
//! Sinkhorn with an outlier bin (the reference's `optimal_transport_layer`).
//!
//! Sinkhorn, as the reference code: the scores are divided by λ, a bin column and a bin row
//! of the fixed score `bin_score` (not divided by λ) are appended, and with log-marginals
//! `log a = log [1, …, 1, N]`, `log b = log [1, …, 1, M]` the potentials are updated
//! `f = λ·log a − LSE_j(S + g)`, `g = λ·log b − LSE_i(S + f)`; `P = exp(S + f + g)`.
//! The prescribed marginals are therefore `a^λ` (rows) and `b^λ` (columns). The two totals
//! (`N + N^λ` and `M + M^λ`) differ when `N ≠ M`, so only the last-updated side — the
//! columns, one per target point, which is what hard selection reads — is met exactly; for
//! `N = M` both converge. Every step is a max-shifted log-sum-exp, so scores of any size stay
//! finite in f32.

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor, TensorData};

use super::config::SinkhornConfig;
use super::vector;

/// The smallest row / column sum the scaling form divides by (well above f32's subnormals).
const TINY: f32 = 1e-30;

/// `log Σ exp(x)` along `dim` (kept), shifted by the (detached) maximum.
pub fn logsumexp<const D: usize>(x: Tensor<D>, dim: usize) -> Tensor<D> {
    let max = x.clone().max_dim(dim).detach();
    (x - max.clone()).exp().sum_dim(dim).log() + max
}

/// The scores `[B, N, M]` divided by λ and bordered by the bin: `[B, N + 1, M + 1]`.
pub fn augment(scores: Tensor<3>, config: &SinkhornConfig) -> Tensor<3> {
    let [b, n, m] = scores.dims();
    let device = scores.device();
    let scaled = scores.div_scalar(config.lambda as f64);
    let column = Tensor::<3>::full([b, n, 1], config.bin_score, &device);
    let with_column = Tensor::cat(vec![scaled, column], 2);
    let row = Tensor::<3>::full([b, 1, m + 1], config.bin_score, &device);
    Tensor::cat(vec![with_column, row], 1)
}

/// The log-marginals `λ·log [1, …, 1, count]` of length `len + 1`, as `[1, len + 1]`.
fn log_marginal(len: usize, count: usize, lambda: f32, device: &Device) -> Tensor<2> {
    let mut v = vec![0.0f32; len + 1];
    v[len] = lambda * (count.max(1) as f32).ln();
    Tensor::from_data(TensorData::new(v, [1, len + 1]), device)
}

/// Log matching probabilities `[B, N + 1, M + 1]` (last row and column: the outlier bin):
/// the reference's iterates, computed in the stabilised scaling form.
///
/// The first iteration runs in the log domain (from `g = 0`, as the reference); its potentials
/// `(f, g)` are then absorbed into `K = exp(A + f + g)` (entries bounded: column sums are
/// `b^λ`), and the following iterations scale `u = a^λ / (K v)`, `v = b^λ / (Kᵀ u)` — two
/// matrix-vector products instead of two log-sum-exp passes — absorbing `log u`, `log v`
/// into the potentials every `absorb_every` iterations (and at the end). In exact arithmetic
/// these are the reference's `f` and `g` after every iteration; the full-matrix `exp` runs
/// once per absorption instead of twice per iteration. `absorb_every = 1` is the log domain.
pub fn log_sinkhorn(scores: Tensor<3>, config: &SinkhornConfig) -> Tensor<3> {
    if config.absorb_every <= 1 {
        return log_sinkhorn_log_domain(scores, config);
    }
    let [b, n, m] = scores.dims();
    let device = scores.device();
    let s = augment(scores, config);
    let log_a = log_marginal(n, n, config.lambda, &device).reshape([1, n + 1, 1]);
    let log_b = log_marginal(m, m, config.lambda, &device).reshape([1, 1, m + 1]);
    // Iteration 1 in the log domain, from g = 0.
    let mut f = log_a.clone() - logsumexp(s.clone(), 2);
    let mut g = log_b.clone() - logsumexp(s.clone() + f.clone(), 1);
    let a = log_a.exp().repeat_dim(0, b); // [B, N+1, 1]
    let bm = log_b.exp().repeat_dim(0, b); // [B, 1, M+1]
    let mut k = (s.clone() + f.clone() + g.clone()).exp();
    let mut v = Tensor::<3>::ones([b, 1, m + 1], &device);
    let mut pending = 0;
    for it in 1..config.iterations {
        // A row or column of K whose entries all underflowed (very confident scores) would
        // give 0 / 0: the sums are clamped to the smallest safe f32, which leaves the scaling
        // finite, and the next absorption (whose log-domain recomputation of K is exact)
        // repairs the potentials.
        let u = a.clone() / k.clone().matmul(v.swap_dims(1, 2)).clamp_min(TINY); // [B, N+1, 1]
        v = bm.clone() / u.clone().swap_dims(1, 2).matmul(k.clone()).clamp_min(TINY); // [B, 1, M+1]
        pending += 1;
        let last = it + 1 == config.iterations;
        if pending == config.absorb_every || last {
            f = f + u.clone().log();
            g = g + v.clone().log();
            pending = 0;
            if !last {
                k = (s.clone() + f.clone() + g.clone()).exp();
                v = Tensor::ones([b, 1, m + 1], &device);
            }
        }
    }
    s + f + g
}

/// The reference's log-domain loop, verbatim: two log-sum-exp passes per iteration.
pub fn log_sinkhorn_log_domain(scores: Tensor<3>, config: &SinkhornConfig) -> Tensor<3> {
    let [b, n, m] = scores.dims();
    let device = scores.device();
    let s = augment(scores, config);
    let log_a = log_marginal(n, n, config.lambda, &device).reshape([1, n + 1, 1]);
    let log_b = log_marginal(m, m, config.lambda, &device).reshape([1, 1, m + 1]);
    let mut f = Tensor::<3>::zeros([b, n + 1, 1], &device);
    let mut g = Tensor::<3>::zeros([b, 1, m + 1], &device);
    for _ in 0..config.iterations {
        f = log_a.clone() - logsumexp(s.clone() + g, 2);
        g = log_b.clone() - logsumexp(s.clone() + f.clone(), 1);
    }
    s + f + g
}

/// DCP's matcher: the softmax of each source row over the target points, `[B, N, M]`.
pub fn row_softmax(scores: Tensor<3>) -> Tensor<3> {
    softmax(scores, 2)
}

/// [`log_sinkhorn`] of one pair on the host: `scores` row-major `n × m` → the log matching
/// probabilities, row-major `(n + 1) × (m + 1)`. The same iterates (log domain for
/// `absorb_every = 1`, else the stabilised scaling form with the same absorption schedule),
/// with the vectorised [`vector::exp`] instead of libm's; inference runs this after reading
/// the score map back, training the tensor version (it needs autodiff). Tested equal to it.
pub fn log_sinkhorn_host(scores: &[f32], n: usize, m: usize, config: &SinkhornConfig) -> Vec<f32> {
    assert_eq!(scores.len(), n * m, "scores are n × m");
    let (rows, cols) = (n + 1, m + 1);
    let lambda = config.lambda;
    let mut s = vec![config.bin_score; rows * cols];
    for i in 0..n {
        let row = &mut s[i * cols..i * cols + m];
        for (o, &x) in row.iter_mut().zip(&scores[i * m..(i + 1) * m]) {
            *o = x / lambda;
        }
    }
    let marginal = |len: usize| {
        let mut v = vec![0.0f32; len + 1];
        v[len] = lambda * (len.max(1) as f32).ln();
        v
    };
    let (log_a, log_b) = (marginal(n), marginal(m));
    let mut f = vec![0.0f32; rows];
    let mut g = vec![0.0f32; cols];
    let mut scratch = vec![0.0f32; cols];
    let mut col_max = vec![0.0f32; cols];
    let mut col_sum = vec![0.0f32; cols];
    // One log-domain iteration: f from g, then g from f.
    let mut log_iteration = |f: &mut [f32], g: &mut [f32]| {
        for i in 0..rows {
            let row = &s[i * cols..(i + 1) * cols];
            for ((o, &x), &gj) in scratch.iter_mut().zip(row).zip(g.iter()) {
                *o = x + gj;
            }
            let mx = vector::max(&scratch);
            for o in scratch.iter_mut() {
                *o = vector::exp(*o - mx);
            }
            f[i] = log_a[i] - (vector::sum(&scratch).ln() + mx);
        }
        col_max.fill(f32::NEG_INFINITY);
        for i in 0..rows {
            let (row, fi) = (&s[i * cols..(i + 1) * cols], f[i]);
            for (c, &x) in col_max.iter_mut().zip(row) {
                let v = x + fi;
                *c = if v > *c { v } else { *c };
            }
        }
        col_sum.fill(0.0);
        for i in 0..rows {
            let (row, fi) = (&s[i * cols..(i + 1) * cols], f[i]);
            for ((c, &x), &mx) in col_sum.iter_mut().zip(row).zip(col_max.iter()) {
                *c += vector::exp(x + fi - mx);
            }
        }
        for j in 0..cols {
            g[j] = log_b[j] - (col_sum[j].ln() + col_max[j]);
        }
    };
    if config.absorb_every <= 1 {
        for _ in 0..config.iterations {
            log_iteration(&mut f, &mut g);
        }
    } else {
        log_iteration(&mut f, &mut g);
        let a: Vec<f32> = log_a.iter().map(|x| x.exp()).collect();
        let b: Vec<f32> = log_b.iter().map(|x| x.exp()).collect();
        // K = exp(S + f ⊕ g), rewritten in place at every absorption.
        let kernel = |f: &[f32], g: &[f32], k: &mut [f32]| {
            for ((kr, row), &fi) in k.chunks_exact_mut(cols).zip(s.chunks_exact(cols)).zip(f) {
                for ((o, &x), &gj) in kr.iter_mut().zip(row).zip(g) {
                    *o = vector::exp(x + fi + gj);
                }
            }
        };
        let mut k = vec![0.0f32; rows * cols];
        kernel(&f, &g, &mut k);
        let mut u = vec![1.0f32; rows];
        let mut v = vec![1.0f32; cols];
        let mut pending = 0;
        for it in 1..config.iterations {
            // u = a / (K v) and the column sums Kᵀ u in one pass over K (each row is used
            // while it is in cache: the map is larger than the L2 cache at 1024 / 768).
            col_sum.fill(0.0);
            for ((kr, ui), &ai) in k.chunks_exact(cols).zip(u.iter_mut()).zip(&a) {
                *ui = ai / vector::dot(kr, &v).max(TINY);
                vector::axpy(*ui, kr, &mut col_sum);
            }
            for j in 0..cols {
                v[j] = b[j] / col_sum[j].max(TINY);
            }
            pending += 1;
            let last = it + 1 == config.iterations;
            if pending == config.absorb_every || last {
                f.iter_mut().zip(&u).for_each(|(fi, ui)| *fi += ui.ln());
                g.iter_mut().zip(&v).for_each(|(gj, vj)| *gj += vj.ln());
                pending = 0;
                if !last {
                    kernel(&f, &g, &mut k);
                    v.fill(1.0);
                }
            }
        }
    }
    for i in 0..rows {
        let fi = f[i];
        for (x, &gj) in s[i * cols..(i + 1) * cols].iter_mut().zip(&g) {
            *x += fi + gj;
        }
    }
    s
}

/// DCP's log row softmax of one pair on the host: `n × m` scores → `n × m` log probabilities.
pub fn log_softmax_host(scores: &[f32], n: usize, m: usize) -> Vec<f32> {
    assert_eq!(scores.len(), n * m, "scores are n × m");
    let mut out = scores.to_vec();
    let mut scratch = vec![0.0f32; m];
    for row in out.chunks_exact_mut(m.max(1)).take(n) {
        let mx = vector::max(row);
        for (o, &x) in scratch.iter_mut().zip(row.iter()) {
            *o = vector::exp(x - mx);
        }
        let lse = vector::sum(&scratch).ln() + mx;
        row.iter_mut().for_each(|x| *x -= lse);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::activation::log_softmax;

    fn device() -> Device {
        Device::flex()
    }

    fn scores(b: usize, n: usize, m: usize, scale: f32) -> Tensor<3> {
        let v: Vec<f32> = (0..b * n * m)
            .map(|i| (((i * 7919) % 97) as f32 / 48.5 - 1.0) * scale)
            .collect();
        Tensor::from_data(TensorData::new(v, [b, n, m]), &device())
    }

    fn sums(p: &[f32], rows: usize, cols: usize) -> (Vec<f32>, Vec<f32>) {
        let mut r = vec![0.0; rows];
        let mut c = vec![0.0; cols];
        for i in 0..rows {
            for j in 0..cols {
                r[i] += p[i * cols + j];
                c[j] += p[i * cols + j];
            }
        }
        (r, c)
    }

    #[test]
    fn column_marginals_are_met_and_square_row_marginals_converge() {
        let config = SinkhornConfig::default();
        for (n, m) in [(6, 6), (7, 5)] {
            let log_p = log_sinkhorn(scores(1, n, m, 3.0), &config);
            let p: Vec<f32> = log_p.exp().into_data().try_to_vec().unwrap();
            let (rows, cols) = sums(&p, n + 1, m + 1);
            // Columns b^λ = [1, …, 1, M^λ]; rows a^λ = [1, …, 1, N^λ].
            for c in &cols[..m] {
                assert!((c - 1.0).abs() < 1e-4, "column {c}");
            }
            assert!((cols[m] - (m as f32).powf(config.lambda)).abs() < 1e-3);
            if n == m {
                for r in &rows[..n] {
                    assert!((r - 1.0).abs() < 1e-3, "row {r}");
                }
                assert!((rows[n] - (n as f32).powf(config.lambda)).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn the_scaling_form_gives_the_log_domain_iterates() {
        for (n, m, scale) in [(9, 7, 3.0f32), (30, 20, 20.0), (12, 12, 60.0)] {
            let sc = scores(2, n, m, scale);
            let log_domain = SinkhornConfig {
                absorb_every: 1,
                ..SinkhornConfig::default()
            };
            let reference: Vec<f32> = log_sinkhorn(sc.clone(), &log_domain)
                .exp()
                .into_data()
                .try_to_vec()
                .unwrap();
            for absorb_every in [2, 5, 10, 25] {
                let c = SinkhornConfig {
                    absorb_every,
                    ..SinkhornConfig::default()
                };
                let fast: Vec<f32> = log_sinkhorn(sc.clone(), &c)
                    .exp()
                    .into_data()
                    .try_to_vec()
                    .unwrap();
                let worst = crate::net::test_support::max_abs_diff(&reference, &fast);
                assert!(
                    worst < 1e-4,
                    "n {n} m {m} scale {scale} absorb {absorb_every}: {worst}"
                );
            }
        }
    }

    #[test]
    fn hand_computed_one_by_one() {
        // N = M = 1, λ = 1, bin 0, score 0: a = b = [1, 1]; the 2×2 kernel is all ones and
        // the balanced plan is 1/2 everywhere.
        let config = SinkhornConfig {
            iterations: 200,
            lambda: 1.0,
            bin_score: 0.0,
            ..SinkhornConfig::default()
        };
        let s = Tensor::<3>::zeros([1, 1, 1], &device());
        let p: Vec<f32> = log_sinkhorn(s, &config)
            .exp()
            .into_data()
            .try_to_vec()
            .unwrap();
        for x in p {
            assert!((x - 0.5).abs() < 1e-5, "{x}");
        }
    }

    #[test]
    fn huge_scores_stay_finite() {
        for (scale, absorb_every) in [1e2f32, 1e3, 1e4]
            .into_iter()
            .flat_map(|s| [(s, 1), (s, 5), (s, 10)])
        {
            let config = SinkhornConfig {
                absorb_every,
                ..SinkhornConfig::default()
            };
            let log_p = log_sinkhorn(scores(2, 9, 7, scale), &config);
            let v: Vec<f32> = log_p.clone().into_data().try_to_vec().unwrap();
            assert!(
                v.iter().all(|x| x.is_finite()),
                "scale {scale} absorb {absorb_every}"
            );
            let p: Vec<f32> = log_p.exp().into_data().try_to_vec().unwrap();
            assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0));
        }
    }

    #[test]
    fn gradients_of_confident_scores_stay_finite() {
        // Scores whose rows of K underflow after the first iteration (the NaN that a run
        // with confident invariant features hit at iteration 9 before the clamp).
        let device = Device::flex().autodiff();
        for (scale, absorb_every) in [(30.0f32, 10), (200.0, 10), (200.0, 1)] {
            let v: Vec<f32> = (0..2 * 20 * 15)
                .map(|i| (((i * 7919) % 97) as f32 / 48.5 - 1.0) * scale)
                .collect();
            let s = Tensor::<3>::from_data(TensorData::new(v, [2, 20, 15]), &device).require_grad();
            let config = SinkhornConfig {
                absorb_every,
                ..SinkhornConfig::default()
            };
            let log_p = log_sinkhorn(s.clone(), &config);
            let loss = log_p
                .clone()
                .slice([0..2, 0..20, 0..15])
                .exp()
                .add_scalar(1e-6)
                .log()
                .neg()
                .mean();
            let grads = loss.backward();
            let g: Vec<f32> = s.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
            assert!(
                g.iter().all(|x| x.is_finite()),
                "scale {scale} absorb {absorb_every}: non-finite gradient"
            );
        }
    }

    #[test]
    fn the_host_version_gives_the_tensor_version() {
        for (n, m, scale) in [(9, 7, 3.0f32), (30, 20, 20.0), (12, 12, 60.0), (1, 1, 1.0)] {
            let sc = scores(1, n, m, scale);
            let host_scores: Vec<f32> = sc.clone().into_data().try_to_vec().unwrap();
            for (iterations, absorb_every) in [(10, 1), (50, 1), (50, 10), (7, 3), (1, 10)] {
                let c = SinkhornConfig {
                    iterations,
                    absorb_every,
                    ..SinkhornConfig::default()
                };
                let want: Vec<f32> = log_sinkhorn(sc.clone(), &c)
                    .into_data()
                    .try_to_vec()
                    .unwrap();
                let got = log_sinkhorn_host(&host_scores, n, m, &c);
                assert_eq!(got.len(), want.len());
                // Probabilities to 1e-5; the log of every probability above 1e-3 to 1e-4.
                let worst = want
                    .iter()
                    .zip(&got)
                    .map(|(a, b)| {
                        let p = (a.exp() - b.exp()).abs();
                        if a.exp() > 1e-3 {
                            p.max((a - b).abs() * 0.1)
                        } else {
                            p
                        }
                    })
                    .fold(0.0f32, f32::max);
                assert!(
                    worst < 1e-5,
                    "n {n} m {m} scale {scale} {iterations}/{absorb_every}: {worst}"
                );
            }
        }
        let sc = scores(1, 6, 5, 1e4);
        let host_scores: Vec<f32> = sc.clone().into_data().try_to_vec().unwrap();
        let log_p = log_sinkhorn_host(&host_scores, 6, 5, &SinkhornConfig::default());
        assert!(log_p.iter().all(|x| x.is_finite()));
        let want: Vec<f32> = log_softmax(sc, 2).into_data().try_to_vec().unwrap();
        let got = log_softmax_host(&host_scores, 6, 5);
        assert!(
            want.iter()
                .zip(&got)
                .all(|(a, b)| (a - b).abs() <= 1e-3 * a.abs().max(1.0))
        );
    }

    #[test]
    fn softmax_rows_sum_to_one() {
        let p: Vec<f32> = row_softmax(scores(1, 4, 5, 1e4))
            .into_data()
            .try_to_vec()
            .unwrap();
        for row in p.chunks(5) {
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
    }
}
