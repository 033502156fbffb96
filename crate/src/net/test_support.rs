//! The cross-platform check: a committed tiny network and its native forward output, which
//! the same code must reproduce natively and in wasm under node (to 1e-4).
//!
//! Regenerate (natively) with `REALREG_WRITE_FIXTURES=1 cargo test -p realreg net::test_support`.

use burn::tensor::Device;
use glam::Vec3;

use super::{Bpnet, BpnetConfig, NetSize, weights};

pub const WEIGHTS: &[u8] = include_bytes!("fixtures/tiny.rrw");

/// The largest `|a[i] − b[i]|` of two equally long value lists.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "value lists of different lengths");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max)
}
pub const EXPECTED: &str = include_str!("fixtures/tiny_forward.json");

pub fn tiny_config() -> BpnetConfig {
    BpnetConfig {
        size: NetSize::Custom,
        k: 8,
        edge_channels: [8, 8, 16, 16],
        emb_dims: 16,
        heads: 4,
        ff_dims: 32,
        ..BpnetConfig::small()
    }
}

/// `n` points on a smooth, non-degenerate 3D curve (no symmetry a pose could hide in);
/// `phase` shifts along it, so two phases give two different but overlapping clouds.
pub fn wavy_cloud(n: usize, phase: f32) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let f = i as f32 + phase;
            Vec3::new((f * 0.7).sin(), (f * 1.3).cos(), (f * 0.37).sin() * 0.8)
        })
        .collect()
}

/// [`tiny_config`] with PRNet's head (a small temperature network), running statistics and
/// the softmax, as `--preset prnet`.
pub fn tiny_prnet() -> BpnetConfig {
    BpnetConfig {
        prnet: Some(crate::net::prnet::PrnetConfig {
            temperature_hidden: 8,
            ..Default::default()
        }),
        bn: crate::net::BnMode::Running,
        matcher: crate::net::Matcher::Softmax,
        ..tiny_config()
    }
}

/// [`tiny_config`] with IDAM's head on its GNN (k = 8, xyz, running statistics, three
/// iterations), as `--preset idam` at tiny widths; `embedding` picks GNN, DGCNN or FPFH
/// (whose width is FPFH's 33).
pub fn tiny_idam(embedding: crate::net::idam::IdamEmbedding) -> BpnetConfig {
    let fpfh = embedding == crate::net::idam::IdamEmbedding::Fpfh;
    BpnetConfig {
        emb_dims: if fpfh {
            crate::classical::fpfh::FPFH_DIM
        } else {
            tiny_config().emb_dims
        },
        idam: Some(crate::net::idam::IdamConfig {
            embedding,
            hidden: 8,
            gnn_layers: 2,
            ..Default::default()
        }),
        bn: crate::net::BnMode::Running,
        edge_features: crate::net::EdgeFeatures::Xyz,
        matcher: crate::net::Matcher::Softmax,
        ..tiny_config()
    }
}

/// The committed tiny network ([`WEIGHTS`], [`tiny_config`]) on `device` (for the native
/// registration tests).
#[cfg(not(target_arch = "wasm32"))]
pub fn network(device: &Device) -> Bpnet {
    weights::from_bytes(WEIGHTS, Some(&tiny_config()), device)
        .expect("the committed fixture weights load")
        .0
}

pub fn inputs() -> (Vec<Vec3>, Vec<Vec3>) {
    let cloud = |n: usize, phase: f32| -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let f = i as f32 * 0.37 + phase;
                Vec3::new(f.sin(), (f * 1.7).cos(), (f * 0.3).sin() * 0.5)
            })
            .collect()
    };
    (cloud(40, 0.0), cloud(28, 1.0))
}

/// The forward output (log probabilities, flattened) of `net` on [`inputs`].
pub fn forward(net: &Bpnet, device: &Device) -> Vec<f32> {
    let (s, t) = inputs();
    net.forward(net.pair_input(&s, &t, device))
        .into_data()
        .try_to_vec()
        .expect("f32 output")
}

/// Largest absolute difference between the committed expectation and this platform's
/// forward pass with the committed weights.
pub fn max_deviation(device: &Device) -> f32 {
    let (net, _) =
        weights::from_bytes(WEIGHTS, Some(&tiny_config()), device).expect("fixture weights");
    let expected: Vec<f32> = serde_json::from_str(EXPECTED).expect("fixture json");
    let got = forward(&net, device);
    assert_eq!(got.len(), expected.len(), "output size");
    got.iter()
        .zip(&expected)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max)
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;

    #[test]
    fn native_forward_matches_the_committed_fixture() {
        let device = super::super::cpu();
        if std::env::var_os("REALREG_WRITE_FIXTURES").is_some() {
            device.seed(2024);
            let net = tiny_config().init(&device).unwrap();
            let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/net/fixtures");
            std::fs::write(
                dir.join("tiny.rrw"),
                weights::to_bytes(&net, Default::default()).unwrap(),
            )
            .unwrap();
            let out = forward(&net, &device);
            std::fs::write(
                dir.join("tiny_forward.json"),
                serde_json::to_string(&out).unwrap(),
            )
            .unwrap();
            return;
        }
        let d = max_deviation(&device);
        assert!(d < 1e-4, "native forward deviates by {d}");
    }
}

/// Polls a future that completes without waiting (the CPU device's readbacks), for tests of
/// the `_async` forms natively.
#[cfg(test)]
pub(crate) fn ready<F: std::future::Future>(f: F) -> F::Output {
    let mut f = std::pin::pin!(f);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    match f.as_mut().poll(&mut cx) {
        std::task::Poll::Ready(v) => v,
        std::task::Poll::Pending => panic!("a CPU readback did not complete at once"),
    }
}
