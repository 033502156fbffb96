//! The forward-pass benchmark shared by `realreg bench net` and the wasm export `benchNet`.

use burn::module::Module;
use glam::Vec3;
use serde::Serialize;

use super::{BpnetConfig, NetError, cpu};

/// Points on a unit sphere (a Fibonacci lattice): timing does not depend on the values.
pub fn sphere(n: usize, phase: f32) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let f = i as f32 * 0.618_034 + phase;
            let z = 2.0 * ((i as f32 + 0.5) / n as f32) - 1.0;
            let r = (1.0 - z * z).sqrt();
            let a = f * std::f32::consts::TAU;
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForwardBench {
    pub size: String,
    /// The inference path: k-NN graphs, the network to the score map, its readback, then
    /// Sinkhorn (or the softmax) and the probabilities on the host
    /// ([`Bpnet::log_probabilities`]).
    pub forward_ms: f64,
    pub forward_ms_min: f64,
    /// The same pass with the tensor Sinkhorn on the device and the probabilities read back
    /// ([`Bpnet::forward`], what training differentiates), timed alternately with it.
    pub tensor_matcher_ms: f64,
    pub gflops_per_pair: f64,
    pub gflops_per_s: f64,
    pub params: usize,
    pub points: [usize; 2],
    pub repeat: usize,
}

/// Median time of `repeat` forward passes (after one warm-up) of a freshly initialised
/// network on `n` source / `m` target points, including the readback. `clock` returns ms.
pub fn bench_forward(
    config: &BpnetConfig,
    n: usize,
    m: usize,
    repeat: usize,
    clock: &mut dyn FnMut() -> f64,
) -> Result<ForwardBench, NetError> {
    let device = cpu();
    device.seed(0);
    let net = config.init(&device)?;
    let (s, t) = (sphere(n, 0.0), sphere(m, 0.3));
    let (mut times, mut tensor_times) = (Vec::new(), Vec::new());
    for i in 0..=repeat.max(1) {
        // Timed from the host clouds: the k-NN graphs are part of the forward pass.
        let t0 = clock();
        if config.prnet.is_some() || config.idam.is_some() {
            // PRNet, IDAM: their iterations and the pose (one readback); no separate tensor
            // matcher.
            net.predict(&s, &t, &device)?;
            let t1 = clock();
            if i > 0 {
                times.push(t1 - t0);
                tensor_times.push(t1 - t0);
            }
            continue;
        }
        let scores: Vec<f32> = net
            .scores(net.pair_input(&s, &t, &device))
            .into_data()
            .try_to_vec()
            .map_err(|e| NetError::Readback(format!("{e:?}")))?;
        let mut p = net.log_probabilities(&scores, n, m);
        super::vector::exp_in_place(&mut p);
        let t1 = clock();
        let _ = net
            .forward(net.pair_input(&s, &t, &device))
            .exp()
            .into_data();
        if i > 0 {
            times.push(t1 - t0);
            tensor_times.push(clock() - t1);
        }
    }
    times.sort_by(f64::total_cmp);
    tensor_times.sort_by(f64::total_cmp);
    let forward_ms = times[times.len() / 2];
    let flops = config.flops(n, m);
    Ok(ForwardBench {
        size: config.size.name().to_owned(),
        forward_ms,
        forward_ms_min: times[0],
        tensor_matcher_ms: tensor_times[tensor_times.len() / 2],
        gflops_per_pair: flops / 1e9,
        gflops_per_s: flops / 1e9 / (forward_ms / 1e3),
        params: net.num_params(),
        points: [n, m],
        repeat: times.len(),
    })
}
