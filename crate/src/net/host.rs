//! Inference kernels on the host for burn's CPU device: the layers whose burn-flex kernels
//! cost more in memory traffic and scalar code than in arithmetic at this network's sizes.
//!
//! Why: at 1024 / 768 points the small network's forward was a third element-wise passes
//! and allocations (DGCNN's `[B·N·k, C]` edge tensors go through a matrix product, a copy
//! to re-align its output, five batch-norm passes, a ReLU and a maximum, each a fresh 5 MB
//! buffer) and a quarter the fused attention kernel, whose online softmax and `expf` are
//! scalar (`BENCHMARKS.md`, "Forward pass"). Here an edge convolution is one matrix product
//! into a reused buffer, two passes for the batch statistics and one for the affine map, the
//! ReLU and the maximum over the neighbours; attention is tiled — a block of queries
//! against every key by the matrix product, the row softmax with [`vector::exp`], then the
//! values — so no `Lq × Lk` matrix is ever held.
//!
//! Only where [`on_host`] says so: the CPU device without autodiff (inference natively and
//! in wasm). Training and the WebGPU device keep the tensor versions, which the tests hold
//! these to.

use burn::tensor::{Device, Tensor};

use super::vector;

/// Whether a forward pass on `device` runs these kernels: burn's CPU device, no autodiff.
/// (`Device`'s equality ignores the autodiff wrapper, hence the explicit check: on an
/// autodiff device the host kernels would cut the graph.)
pub fn on_host(device: &Device) -> bool {
    !device.is_autodiff() && *device == Device::flex()
}

/// A tensor's values, row-major.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec_as::<f32>()
        .expect("a float tensor reads back as f32")
}

/// A row-major matrix view: `rows × cols` values `cols` apart per row within a buffer whose
/// rows are `stride` apart (`stride ≥ cols`; a column block of a wider matrix).
#[derive(Clone, Copy, Debug)]
pub struct Matrix<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub stride: usize,
}

impl<'a> Matrix<'a> {
    /// A dense `rows × cols` matrix.
    pub fn dense(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Matrix {
            data,
            rows,
            cols,
            stride: cols,
        }
    }

    /// The `rows × cols` block of a row-major matrix with rows `stride` apart, starting at
    /// `data[offset]`.
    pub fn block(data: &'a [f32], offset: usize, rows: usize, cols: usize, stride: usize) -> Self {
        Matrix {
            data: &data[offset..],
            rows,
            cols,
            stride,
        }
    }

    fn check(&self, what: &str) {
        assert!(self.cols <= self.stride, "{what}: cols beyond the stride");
        assert!(
            self.stride <= isize::MAX as usize,
            "{what}: stride beyond isize"
        );
        if self.rows > 0 && self.cols > 0 {
            let end = (self.rows - 1)
                .checked_mul(self.stride)
                .and_then(|x| x.checked_add(self.cols));
            assert!(
                end.is_some_and(|e| e <= self.data.len()),
                "{what}: {} × {} (stride {}) does not fit {} values",
                self.rows,
                self.cols,
                self.stride,
                self.data.len()
            );
        }
    }
}

/// `out = a · b` (`transpose_b`: `a · bᵀ`) into the `a.rows × n` row-major `out` (rows
/// `out_stride` apart), by the `gemm` crate (burn's CPU matrix product).
pub fn matmul(a: Matrix, b: Matrix, transpose_b: bool, out: &mut [f32], out_stride: usize) {
    a.check("lhs");
    b.check("rhs");
    let (m, k) = (a.rows, a.cols);
    let (kb, n) = if transpose_b {
        (b.cols, b.rows)
    } else {
        (b.rows, b.cols)
    };
    assert_eq!(k, kb, "inner dimensions differ");
    assert!(n <= out_stride, "out: cols beyond the stride");
    assert!(
        out_stride <= isize::MAX as usize,
        "out: stride beyond isize"
    );
    if m == 0 || n == 0 {
        return;
    }
    let end = (m - 1)
        .checked_mul(out_stride)
        .and_then(|x| x.checked_add(n));
    assert!(
        end.is_some_and(|e| e <= out.len()),
        "out: {m} × {n} does not fit"
    );
    // b's element (p, j): row-major b[p·stride + j], or bᵀ's: b[j·stride + p].
    let (rhs_rs, rhs_cs) = if transpose_b {
        (1, b.stride as isize)
    } else {
        (b.stride as isize, 1)
    };
    if k == 0 {
        for row in out.chunks_mut(out_stride).take(m) {
            row[..n].fill(0.0);
        }
        return;
    }
    // SAFETY: every index the product touches is in bounds by the checks above: out[(i,
    // j)] = out[i·out_stride + j] for i < m, j < n; a[(i, p)] = a[i·stride + p] for p < k;
    // b as `rhs_rs` / `rhs_cs` say for p < k, j < n. The buffers do not overlap (`out` is
    // borrowed mutably, `a` and `b` shared).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            out_stride as isize,
            false,
            a.data.as_ptr(),
            1,
            a.stride as isize,
            b.data.as_ptr(),
            rhs_cs,
            rhs_rs,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Query rows per attention tile: the tile's `QUERY_BLOCK × Lk` scores stay in cache.
const QUERY_BLOCK: usize = 64;

/// One head of `softmax(q kᵀ · scale) v`: `q` `Lq × dk`, `k` and `v` `Lk × dk` → `out`
/// `Lq × dk` (rows `out_stride` apart: a head's column block of `[Lq, d]`).
pub fn attention(q: Matrix, k: Matrix, v: Matrix, scale: f32, out: &mut [f32], out_stride: usize) {
    let (lq, lk, dk) = (q.rows, k.rows, q.cols);
    assert!(
        k.cols == dk && v.cols == dk && v.rows == lk,
        "attention shapes differ"
    );
    let mut scores = vec![0.0f32; QUERY_BLOCK.min(lq) * lk];
    let mut start = 0;
    while start < lq {
        let rows = QUERY_BLOCK.min(lq - start);
        let block = Matrix::block(q.data, start * q.stride, rows, dk, q.stride);
        let s = &mut scores[..rows * lk];
        matmul(block, k, true, s, lk);
        let mut inv = [0.0f32; QUERY_BLOCK];
        for (row, inv) in s.chunks_exact_mut(lk).zip(inv.iter_mut()) {
            let mx = vector::max(row) * scale;
            for x in row.iter_mut() {
                *x = vector::exp(*x * scale - mx);
            }
            *inv = 1.0 / vector::sum(row);
        }
        let o = &mut out[start * out_stride..];
        matmul(Matrix::dense(s, rows, lk), v, false, o, out_stride);
        for (i, &inv) in inv[..rows].iter().enumerate() {
            vector::scale(&mut o[i * out_stride..i * out_stride + dk], inv);
        }
        start += rows;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_inference_on_the_cpu_device_runs_on_the_host() {
        assert!(on_host(&Device::flex()));
        assert!(!on_host(&Device::flex().autodiff()));
    }

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        out
    }

    fn pseudo(n: usize, seed: u32) -> Vec<f32> {
        (0..n)
            .map(|i| (((i as u32).wrapping_mul(2_654_435_761) ^ seed) % 1000) as f32 / 500.0 - 1.0)
            .collect()
    }

    #[test]
    fn matmul_matches_the_plain_loops_with_strides_and_transposes() {
        for (m, k, n) in [(1, 1, 1), (3, 5, 2), (70, 9, 33), (5, 0, 4)] {
            let a = pseudo(m * k, 1);
            let b = pseudo(k * n, 2);
            let want = naive(&a, &b, m, k, n);
            let mut out = vec![7.0f32; m * n];
            matmul(
                Matrix::dense(&a, m, k),
                Matrix::dense(&b, k, n),
                false,
                &mut out,
                n,
            );
            for (x, y) in out.iter().zip(&want) {
                assert!((x - y).abs() < 1e-5, "{m}×{k}×{n}: {x} vs {y}");
            }
            // bᵀ stored as n × k, and the output as a column block of a wider matrix.
            let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
            let mut wide = vec![7.0f32; m * (n + 3)];
            matmul(
                Matrix::dense(&a, m, k),
                Matrix::dense(&bt, n, k),
                true,
                &mut wide[1..],
                n + 3,
            );
            for i in 0..m {
                assert_eq!(
                    wide[i * (n + 3)],
                    7.0,
                    "the column before the block is kept"
                );
                for j in 0..n {
                    assert!((wide[i * (n + 3) + 1 + j] - want[i * n + j]).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "does not fit")]
    fn matmul_refuses_a_stride_that_wraps() {
        let a = Matrix {
            data: &[0.0],
            rows: 2,
            cols: 1,
            stride: isize::MAX as usize,
        };
        matmul(a, Matrix::dense(&[1.0], 1, 1), false, &mut [0.0; 2], 1);
    }

    #[test]
    #[should_panic(expected = "does not fit")]
    fn matmul_refuses_a_short_buffer() {
        let a = [1.0f32; 6];
        matmul(
            Matrix::dense(&a, 3, 3),
            Matrix::dense(&a, 3, 2),
            false,
            &mut [0.0; 6],
            2,
        );
    }

    #[test]
    fn attention_matches_the_materialised_softmax() {
        let (lq, lk, dk, stride) = (150, 37, 5, 8);
        let q = pseudo(lq * stride, 3);
        let k = pseudo(lk * stride, 4);
        let v = pseudo(lk * stride, 5);
        fn view(x: &[f32], rows: usize, dk: usize, stride: usize) -> Matrix<'_> {
            Matrix {
                data: &x[2..],
                rows,
                cols: dk,
                stride,
            }
        }
        let scale = 1.0 / (dk as f32).sqrt();
        let mut out = vec![0.0f32; lq * stride];
        attention(
            view(&q, lq, dk, stride),
            view(&k, lk, dk, stride),
            view(&v, lk, dk, stride),
            scale,
            &mut out[2..],
            stride,
        );
        for i in 0..lq {
            let s: Vec<f32> = (0..lk)
                .map(|j| {
                    (0..dk)
                        .map(|p| q[2 + i * stride + p] * k[2 + j * stride + p])
                        .sum::<f32>()
                        * scale
                })
                .collect();
            let mx = s.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f32> = s.iter().map(|x| (x - mx).exp()).collect();
            let z: f32 = e.iter().sum();
            for p in 0..dk {
                let want: f32 = (0..lk).map(|j| e[j] / z * v[2 + j * stride + p]).sum();
                let got = out[2 + i * stride + p];
                assert!((got - want).abs() < 1e-5, "({i}, {p}): {got} vs {want}");
            }
            assert_eq!(
                out[i * stride],
                0.0,
                "columns outside the head are untouched"
            );
        }
    }
}
