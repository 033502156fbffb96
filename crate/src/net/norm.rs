//! Batch norm with the statistics of the current batch (guideline 2).
//!
//! burn's `BatchNorm` normalises with running averages at inference; the paper shows that on
//! real data, whose statistics differ from the synthetic training set's, the running averages
//! are what breaks learned registration. [`BatchNorm`] here normalises with the mean and
//! (biased) variance of the batch it is given — in training and inference alike — unless
//! [`BnMode::Running`] asks for the usual behaviour, kept for the ablation.
//!
//! Tensors are channels-last: `[.., C]`; statistics are taken over every dimension but the
//! last (for DGCNN's edge features `[B, N, k, C]` that is PyTorch's `BatchNorm2d` over
//! `(B, N, k)`).

use burn::module::{Module, Param, RunningState};
use burn::tensor::{Device, Tensor};

use super::config::BnMode;
use super::host;

/// A batch norm's switch and constants ([`super::BpnetConfig::norm`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormConfig {
    /// Current (guideline 2) or running statistics.
    pub mode: BnMode,
    /// Added to the variance (1e-5, PyTorch's).
    pub epsilon: f64,
    /// Running-statistics momentum (0.1) for [`BnMode::Running`].
    pub momentum: f64,
}

impl NormConfig {
    /// A batch norm over `channels` features, γ = 1, β = 0.
    pub fn init(&self, channels: usize, device: &Device) -> BatchNorm {
        BatchNorm::new(channels, self.mode, self.epsilon, self.momentum, device)
    }
}

/// Batch norm over the last dimension, with a switch between current and running statistics.
#[derive(Module, Debug)]
pub struct BatchNorm {
    pub gamma: Param<Tensor<1>>,
    pub beta: Param<Tensor<1>>,
    pub running_mean: RunningState<Tensor<1>>,
    pub running_var: RunningState<Tensor<1>>,
    /// `true` for [`BnMode::Running`].
    pub use_running: bool,
    pub epsilon: f64,
    pub momentum: f64,
}

impl BatchNorm {
    /// `channels` features, γ = 1, β = 0.
    pub fn new(
        channels: usize,
        mode: BnMode,
        epsilon: f64,
        momentum: f64,
        device: &Device,
    ) -> Self {
        BatchNorm {
            gamma: Param::from_tensor(Tensor::ones([channels], device)),
            beta: Param::from_tensor(Tensor::zeros([channels], device)),
            running_mean: RunningState::new(Tensor::zeros([channels], device)),
            running_var: RunningState::new(Tensor::ones([channels], device)),
            use_running: mode == BnMode::Running,
            epsilon,
            momentum,
        }
    }

    pub fn mode(&self) -> BnMode {
        if self.use_running {
            BnMode::Running
        } else {
            BnMode::Current
        }
    }

    /// `x`: `[.., C]` → same shape.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let shape = x.dims();
        let c = shape[D - 1];
        let rows: usize = shape[..D - 1].iter().product();
        let flat: Tensor<2> = x.reshape([rows, c]);
        let training = flat.device().is_autodiff();
        let (centred, var) = if self.use_running && !training {
            let device = flat.device();
            let mean: Tensor<2> = self
                .running_mean
                .value_sync()
                .to_device(&device)
                .unsqueeze_dim(0);
            let var = self
                .running_var
                .value_sync()
                .to_device(&device)
                .unsqueeze_dim(0);
            (flat - mean, var)
        } else {
            let mean = flat.clone().mean_dim(0);
            let centred = flat - mean.clone();
            let var = centred.clone().square().mean_dim(0);
            if self.use_running {
                self.update_running(&mean, &var, rows);
            }
            (centred, var)
        };
        // γ / √(var + ε) per channel first: two passes over the `rows × C` values (a multiply
        // and an add) instead of four (the centring again, a divide, a multiply, an add).
        let scale = self.gamma.val().unsqueeze_dim(0) / (var + self.epsilon).sqrt();
        let out = centred * scale + self.beta.val().unsqueeze_dim(0);
        out.reshape(shape)
    }

    /// [`BatchNorm::forward`] at inference on the host ([`super::host`]): `values` `rows × C`
    /// row-major, normalised in place — by the running averages ([`BnMode::Running`]) or by
    /// the values' own mean and biased variance (two passes, summed in f32 blocks of
    /// [`STAT_BLOCK`] rows carried in f64).
    pub fn forward_on_host(&self, values: &mut [f32]) {
        let c = self.gamma.val().dims()[0];
        if c == 0 {
            return;
        }
        let (mean, var) = if self.use_running {
            (
                host::values(self.running_mean.value_sync()),
                host::values(self.running_var.value_sync()),
            )
        } else {
            let mean = column_means(values, c, None);
            let var = column_means(values, c, Some(&mean));
            (mean, var)
        };
        let gamma = host::values(self.gamma.val());
        let beta = host::values(self.beta.val());
        let scale: Vec<f32> = gamma
            .iter()
            .zip(&var)
            .map(|(g, v)| g / (v + self.epsilon as f32).sqrt())
            .collect();
        for row in values.chunks_exact_mut(c) {
            for (((x, m), s), b) in row.iter_mut().zip(&mean).zip(&scale).zip(&beta) {
                *x = (*x - m) * s + b;
            }
        }
    }

    /// PyTorch's update: the running variance takes the unbiased batch variance.
    fn update_running(&self, mean: &Tensor<2>, var: &Tensor<2>, rows: usize) {
        let device = mean.device();
        let unbias = if rows > 1 {
            rows as f64 / (rows as f64 - 1.0)
        } else {
            1.0
        };
        let m = self.momentum;
        let mean = mean.clone().detach().squeeze_dim::<1>(0);
        let var = var.clone().detach().squeeze_dim::<1>(0).mul_scalar(unbias);
        let old_mean = self.running_mean.value_sync().to_device(&device);
        let old_var = self.running_var.value_sync().to_device(&device);
        self.running_mean
            .update((old_mean.mul_scalar(1.0 - m) + mean.mul_scalar(m)).detach());
        self.running_var
            .update((old_var.mul_scalar(1.0 - m) + var.mul_scalar(m)).detach());
    }
}

/// Rows summed in f32 before the running total takes them in f64.
const STAT_BLOCK: usize = 64;

/// Per-column means of `values` (`rows × c`, row-major), or with `centre` the means of the
/// squared deviations from it (the biased variance).
fn column_means(values: &[f32], c: usize, centre: Option<&[f32]>) -> Vec<f32> {
    let rows = values.len() / c;
    let mut total = vec![0.0f64; c];
    let mut block = vec![0.0f32; c];
    for chunk in values.chunks(STAT_BLOCK * c) {
        block.fill(0.0);
        for row in chunk.chunks_exact(c) {
            match centre {
                None => block.iter_mut().zip(row).for_each(|(b, x)| *b += x),
                Some(m) => block
                    .iter_mut()
                    .zip(row)
                    .zip(m)
                    .for_each(|((b, x), m)| *b += (x - m) * (x - m)),
            }
        }
        total
            .iter_mut()
            .zip(&block)
            .for_each(|(t, b)| *t += *b as f64);
    }
    total
        .iter()
        .map(|t| (t / rows.max(1) as f64) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn values(t: Tensor<3>) -> Vec<f32> {
        t.into_data().try_to_vec().unwrap()
    }

    fn sample(device: &Device) -> Tensor<3> {
        let data: Vec<f32> = (0..24).map(|i| ((i * 7) % 11) as f32 * 0.3 - 1.0).collect();
        Tensor::from_data(TensorData::new(data, [1, 8, 3]), device)
    }

    #[test]
    fn one_sample_alone_or_batched_with_copies_gives_the_same_output() {
        let device = Device::flex();
        let bn = BatchNorm::new(3, BnMode::Current, 1e-5, 0.1, &device);
        let alone = values(bn.forward(sample(&device)));
        let batched = bn.forward(Tensor::cat(vec![sample(&device); 4], 0));
        let batched = values(batched);
        for copy in batched.chunks(alone.len()) {
            for (a, b) in alone.iter().zip(copy) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn current_statistics_give_zero_mean_unit_variance_at_inference() {
        let device = Device::flex();
        let bn = BatchNorm::new(3, BnMode::Current, 1e-5, 0.1, &device);
        let out = values(bn.forward(sample(&device)));
        for c in 0..3 {
            let col: Vec<f32> = out.iter().skip(c).step_by(3).copied().collect();
            let mean = col.iter().sum::<f32>() / col.len() as f32;
            let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / col.len() as f32;
            assert!(
                mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-3,
                "{mean} {var}"
            );
        }
    }

    #[test]
    fn running_mode_uses_the_running_averages_at_inference() {
        let device = Device::flex();
        let bn = BatchNorm::new(3, BnMode::Running, 1e-5, 0.1, &device);
        // Fresh running statistics are mean 0, variance 1: inference is the identity.
        let x = sample(&device);
        let out = values(bn.forward(x.clone()));
        let input = values(x);
        for (a, b) in out.iter().zip(&input) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        // A training pass moves them towards the batch statistics.
        let ad = Device::flex().autodiff();
        let bn = BatchNorm::new(3, BnMode::Running, 1e-5, 0.5, &ad);
        let _ = bn.forward(sample(&ad).add_scalar(10.0));
        let mean: Vec<f32> = bn
            .running_mean
            .value_sync()
            .into_data()
            .try_to_vec()
            .unwrap();
        assert!(mean.iter().all(|m| *m > 4.0), "{mean:?}");
    }

    #[test]
    fn the_host_version_equals_the_tensor_version_in_both_modes() {
        let device = Device::flex();
        // Large offsets and many rows: the statistics' summation has to hold.
        let rows = 5000;
        let data: Vec<f32> = (0..rows * 3)
            .map(|i| ((i * 7919) % 1009) as f32 * 0.01 + 50.0 * (i % 3) as f32)
            .collect();
        for mode in [BnMode::Current, BnMode::Running] {
            let mut bn = BatchNorm::new(3, mode, 1e-5, 0.1, &device);
            bn.gamma = Param::from_tensor(Tensor::from_data([0.5f32, -2.0, 1.5], &device));
            bn.beta = Param::from_tensor(Tensor::from_data([0.1f32, 0.0, -3.0], &device));
            bn.running_mean = RunningState::new(Tensor::from_data([1.0f32, 50.0, 90.0], &device));
            bn.running_var = RunningState::new(Tensor::from_data([4.0f32, 9.0, 2.0], &device));
            let x = Tensor::<2>::from_data(TensorData::new(data.clone(), [rows, 3]), &device);
            let want: Vec<f32> = bn.forward(x).into_data().try_to_vec().unwrap();
            let mut got = data.clone();
            bn.forward_on_host(&mut got);
            let worst = crate::net::test_support::max_abs_diff(&got, &want);
            assert!(worst < 1e-4, "{mode:?}: max |Δ| {worst}");
        }
    }
}
