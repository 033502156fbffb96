//! The NLL loss on the matching probabilities (guideline 3): no SVD in the loss, so the
//! gradient does not vanish for large rotations.

use burn::tensor::Tensor;

/// The reference loss: mean over the batch of `Σ −log(P + 1e-6)·L / Σ L`, with `P` and `L`
/// the `[B, R, C]` probabilities and labels (Sinkhorn: `(N + 1) × (M + 1)` with the bins;
/// softmax: the `N × M` block). `log_p` is `log P` (as the matchers return it).
pub fn nll_loss(log_p: Tensor<3>, labels: Tensor<3>) -> Tensor<1> {
    let [b, r, c] = log_p.dims();
    let p = log_p.exp();
    let nll = (p.add_scalar(1e-6)).log().neg() * labels.clone();
    let per_pair =
        nll.reshape([b, r * c]).sum_dim(1) / labels.reshape([b, r * c]).sum_dim(1).clamp_min(1e-6);
    per_pair.mean()
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn hand_computed_loss() {
        let device = Device::flex();
        // Two labelled entries with P = 0.5 and P = 0.25: loss = (ln 2 + ln 4) / 2.
        let p = TensorData::new(vec![0.5f32, 0.1, 0.2, 0.25], [1, 2, 2]);
        let log_p = Tensor::<3>::from_data(p, &device).log();
        let labels = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 0.0, 0.0, 1.0], [1, 2, 2]),
            &device,
        );
        let loss: f32 = nll_loss(log_p, labels).into_scalar();
        let expected = ((0.5f32 + 1e-6).ln() + (0.25f32 + 1e-6).ln()) / -2.0;
        assert!((loss - expected).abs() < 1e-5, "{loss} vs {expected}");
    }
}
