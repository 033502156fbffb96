//! DCP's transformer ("attentional pointer"): one pre-norm encoder block and one pre-norm
//! decoder block, multi-head attention, dropout 0, and DCP's LayerNorm (unbiased standard
//! deviation, epsilon added to the standard deviation). Each cloud's embedding is decoded
//! against the encoded other cloud; the same weights serve both directions.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Device, Tensor, TensorData};

use super::host::{self, Matrix};

/// DCP's LayerNorm: `a · (x − mean) / (std + eps) + b` over the last dimension, with the
/// unbiased standard deviation (PyTorch `x.std(-1)`), eps = 1e-6.
#[derive(Module, Debug)]
pub struct LayerNorm {
    pub a: Param<Tensor<1>>,
    pub b: Param<Tensor<1>>,
    pub epsilon: f64,
}

impl LayerNorm {
    pub fn new(features: usize, device: &Device) -> Self {
        LayerNorm {
            a: Param::from_tensor(Tensor::ones([features], device)),
            b: Param::from_tensor(Tensor::zeros([features], device)),
            epsilon: 1e-6,
        }
    }

    /// `[B, L, d]` → `[B, L, d]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let d = x.dims()[2];
        let mean = x.clone().mean_dim(2);
        let centred = x - mean;
        let unbias = 1.0 / (d.max(2) - 1) as f64;
        let std = centred
            .clone()
            .square()
            .sum_dim(2)
            .mul_scalar(unbias)
            .sqrt();
        let a = self.a.val().reshape([1, 1, d]);
        let b = self.b.val().reshape([1, 1, d]);
        centred / std.add_scalar(self.epsilon) * a + b
    }
}

/// Multi-head attention with four `d × d` projections (with bias).
#[derive(Module, Debug)]
pub struct MultiHeadAttention {
    pub query: Linear,
    pub key: Linear,
    pub value: Linear,
    pub output: Linear,
    pub heads: usize,
}

impl MultiHeadAttention {
    pub fn new(d: usize, heads: usize, device: &Device) -> Self {
        let lin = || LinearConfig::new(d, d).init(device);
        MultiHeadAttention {
            query: lin(),
            key: lin(),
            value: lin(),
            output: lin(),
            heads,
        }
    }

    /// `query` `[B, Lq, d]` attends to `memory` `[B, Lk, d]` → `[B, Lq, d]`.
    pub fn forward(&self, query: Tensor<3>, memory: Tensor<3>) -> Tensor<3> {
        let q = self.query.forward(query);
        let k = self.key.forward(memory.clone());
        let v = self.value.forward(memory);
        let attended = if host::on_host(&q.device()) {
            self.attend_on_host(q, k, v)
        } else {
            self.attend(q, k, v)
        };
        self.output.forward(attended)
    }

    /// `softmax(q kᵀ / √dk) v` per head by burn's fused kernel (flash attention on the CPU
    /// device; a differentiable decomposition under autodiff): `[B, L, d]` each.
    fn attend(&self, q: Tensor<3>, k: Tensor<3>, v: Tensor<3>) -> Tensor<3> {
        let [b, lq, d] = q.dims();
        let lk = k.dims()[1];
        let (h, dk) = (self.heads, d / self.heads);
        let split = |x: Tensor<3>, l: usize| x.reshape([b, l, h, dk]).swap_dims(1, 2);
        let attended = attention(
            split(q, lq),
            split(k, lk),
            split(v, lk),
            None,
            None,
            AttentionModuleOptions::default(),
        ); // [B, h, Lq, dk]
        attended.swap_dims(1, 2).reshape([b, lq, d])
    }

    /// The same on the host ([`host::attention`]), each head a column block of `[L, d]`.
    fn attend_on_host(&self, q: Tensor<3>, k: Tensor<3>, v: Tensor<3>) -> Tensor<3> {
        let device = q.device();
        let [b, lq, d] = q.dims();
        let lk = k.dims()[1];
        let (h, dk) = (self.heads, d / self.heads);
        let (q, k, v) = (host::values(q), host::values(k), host::values(v));
        let mut out = vec![0.0f32; b * lq * d];
        let scale = 1.0 / (dk as f32).sqrt();
        for bi in 0..b {
            for head in 0..h {
                let at = |x, l| Matrix::block(x, bi * l * d + head * dk, l, dk, d);
                let (qm, km, vm) = (at(&q, lq), at(&k, lk), at(&v, lk));
                let o = &mut out[bi * lq * d + head * dk..];
                host::attention(qm, km, vm, scale, o, d);
            }
        }
        Tensor::from_data(TensorData::new(out, [b, lq, d]), &device)
    }
}

/// `w2(relu(w1(x)))`.
#[derive(Module, Debug)]
pub struct FeedForward {
    pub w1: Linear,
    pub w2: Linear,
}

impl FeedForward {
    pub fn new(d: usize, ff: usize, device: &Device) -> Self {
        FeedForward {
            w1: LinearConfig::new(d, ff).init(device),
            w2: LinearConfig::new(ff, d).init(device),
        }
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.w2.forward(relu(self.w1.forward(x)))
    }
}

/// `x + attn(norm(x)); x + ff(norm(x))`, then the encoder's final norm.
#[derive(Module, Debug)]
pub struct Encoder {
    pub attn_norm: LayerNorm,
    pub attn: MultiHeadAttention,
    pub ff_norm: LayerNorm,
    pub ff: FeedForward,
    pub norm: LayerNorm,
}

impl Encoder {
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let n = self.attn_norm.forward(x.clone());
        let x = x + self.attn.forward(n.clone(), n);
        let x = x.clone() + self.ff.forward(self.ff_norm.forward(x));
        self.norm.forward(x)
    }
}

/// Self-attention, attention to the memory, feed-forward (each pre-norm with a residual),
/// then the decoder's final norm.
#[derive(Module, Debug)]
pub struct Decoder {
    pub self_norm: LayerNorm,
    pub self_attn: MultiHeadAttention,
    pub cross_norm: LayerNorm,
    pub cross_attn: MultiHeadAttention,
    pub ff_norm: LayerNorm,
    pub ff: FeedForward,
    pub norm: LayerNorm,
}

impl Decoder {
    pub fn forward(&self, x: Tensor<3>, memory: Tensor<3>) -> Tensor<3> {
        let n = self.self_norm.forward(x.clone());
        let x = x + self.self_attn.forward(n.clone(), n);
        let x = x.clone() + self.cross_attn.forward(self.cross_norm.forward(x), memory);
        let x = x.clone() + self.ff.forward(self.ff_norm.forward(x));
        self.norm.forward(x)
    }
}

/// The transformer's sizes ([`super::BpnetConfig::transformer`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransformerConfig {
    /// Embedding width `d`.
    pub d: usize,
    /// Attention heads (divides `d`).
    pub heads: usize,
    /// Hidden width of the feed-forward.
    pub ff: usize,
}

impl TransformerConfig {
    pub fn init(&self, device: &Device) -> Transformer {
        let (d, h, ff) = (self.d, self.heads, self.ff);
        let ln = || LayerNorm::new(d, device);
        let mha = || MultiHeadAttention::new(d, h, device);
        Transformer {
            encoder: Encoder {
                attn_norm: ln(),
                attn: mha(),
                ff_norm: ln(),
                ff: FeedForward::new(d, ff, device),
                norm: ln(),
            },
            decoder: Decoder {
                self_norm: ln(),
                self_attn: mha(),
                cross_norm: ln(),
                cross_attn: mha(),
                ff_norm: ln(),
                ff: FeedForward::new(d, ff, device),
                norm: ln(),
            },
        }
    }
}

#[derive(Module, Debug)]
pub struct Transformer {
    pub encoder: Encoder,
    pub decoder: Decoder,
}

impl Transformer {
    /// `(source [B, N, d], target [B, M, d])` → the residuals `(Δsource, Δtarget)`: each
    /// cloud decoded against the other, encoded.
    pub fn forward(&self, source: Tensor<3>, target: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let delta_target = self
            .decoder
            .forward(target.clone(), self.encoder.forward(source.clone()));
        let delta_source = self.decoder.forward(source, self.encoder.forward(target));
        (delta_source, delta_target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_norm_uses_the_unbiased_std_plus_eps() {
        let device = Device::flex();
        let ln = LayerNorm::new(4, &device);
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 2.0, 3.0, 4.0], [1, 1, 4]),
            &device,
        );
        let out: Vec<f32> = ln.forward(x).into_data().try_to_vec().unwrap();
        // mean 2.5, unbiased std sqrt(5/3) = 1.290994.
        let std = (5.0f32 / 3.0).sqrt() + 1e-6;
        for (o, v) in out.iter().zip([1.0f32, 2.0, 3.0, 4.0]) {
            assert!((o - (v - 2.5) / std).abs() < 1e-5);
        }
    }

    #[test]
    fn attention_is_invariant_to_the_order_of_the_memory() {
        let device = Device::flex();
        device.seed(3);
        let mha = MultiHeadAttention::new(8, 4, &device);
        let q = Tensor::<3>::random([1, 3, 8], burn::tensor::Distribution::Default, &device);
        let m = Tensor::<3>::random([1, 5, 8], burn::tensor::Distribution::Default, &device);
        let reversed = m.clone().flip([1]);
        let a: Vec<f32> = mha.forward(q.clone(), m).into_data().try_to_vec().unwrap();
        let b: Vec<f32> = mha.forward(q, reversed).into_data().try_to_vec().unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5);
        }
    }

    #[test]
    fn host_attention_equals_burns_fused_kernel() {
        let device = Device::flex();
        device.seed(5);
        for heads in [1, 4] {
            let mha = MultiHeadAttention::new(16, heads, &device);
            let random =
                |l| Tensor::<3>::random([2, l, 16], burn::tensor::Distribution::Default, &device);
            let (q, m) = (random(70), random(45));
            let host: Vec<f32> = mha
                .forward(q.clone(), m.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            let (qp, kp, vp) = (
                mha.query.forward(q),
                mha.key.forward(m.clone()),
                mha.value.forward(m),
            );
            let fused: Vec<f32> = mha
                .output
                .forward(mha.attend(qp, kp, vp))
                .into_data()
                .try_to_vec()
                .unwrap();
            let worst = crate::net::test_support::max_abs_diff(&host, &fused);
            assert!(worst < 1e-5, "{heads} heads: max |Δ| {worst}");
        }
    }
}
