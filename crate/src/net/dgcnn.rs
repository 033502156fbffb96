//! DGCNN embedding (DCP's variant, as BPNet uses it): a static k-NN graph on xyz, edge
//! features `[x_j, x_i]`, four 1×1 edge convolutions (no bias) with BN + ReLU, the maximum
//! over the k neighbours after each, and a last 1×1 convolution of their concatenation.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;

use super::config::EdgeFeatures;
use super::host::{self, Matrix};
use super::invariant::{chiral_edge_features, invariant_edge_features};
use super::norm::{BatchNorm, NormConfig};
use super::vector;
use crate::knn::KdIndex;

/// The static k-NN graph of one cloud on the host (k-d tree): `k` neighbour indices per point,
/// itself included (as the reference's `topk` on distances), row-major `[N, k]`. With fewer
/// than `k` points the neighbour list is padded by repeating the farthest one.
pub fn host_knn_graph(points: &[Vec3], k: usize) -> Vec<i64> {
    let mut out = Vec::with_capacity(points.len() * k);
    let Ok(index) = KdIndex::build(points) else {
        // Non-finite input: callers validate first; fall back to self-loops.
        for i in 0..points.len() {
            out.extend(std::iter::repeat_n(i as i64, k));
        }
        return out;
    };
    for &p in points {
        let nn = index.k_nearest(p, k);
        let last = nn.last().map_or(0, |n| n.index);
        out.extend(nn.iter().map(|n| n.index as i64));
        out.extend(std::iter::repeat_n(last as i64, k - nn.len()));
    }
    out
}

/// The graphs of a batch of clouds `[B][N]` as a tensor `[B, N, k]`.
pub fn graph_tensor(clouds: &[&[Vec3]], k: usize, device: &Device) -> Tensor<3, Int> {
    graph_tensors(clouds, k, EdgeFeatures::Xyz, device).0
}

/// The graphs `[B, N, k]` of a batch of clouds and, for [`EdgeFeatures::Invariant`] and
/// [`EdgeFeatures::Chiral`], their host-computed edge features `[B, N, k, C]`.
pub fn graph_tensors(
    clouds: &[&[Vec3]],
    k: usize,
    edges: EdgeFeatures,
    device: &Device,
) -> (Tensor<3, Int>, Option<Tensor<4>>) {
    let n = clouds.first().map_or(0, |c| c.len());
    let graphs: Vec<Vec<i64>> = clouds.iter().map(|c| host_knn_graph(c, k)).collect();
    let host_features: Option<fn(&[Vec3], &[i64], usize) -> Vec<f32>> = match edges {
        EdgeFeatures::Xyz => None,
        EdgeFeatures::Invariant => Some(invariant_edge_features),
        EdgeFeatures::Chiral => Some(chiral_edge_features),
    };
    let features = host_features.map(|of| {
        let flat: Vec<f32> = clouds
            .iter()
            .zip(&graphs)
            .flat_map(|(c, g)| of(c, g, k))
            .collect();
        Tensor::from_data(
            TensorData::new(flat, [clouds.len(), n, k, edges.channels()]),
            device,
        )
    });
    let flat: Vec<i64> = graphs.into_iter().flatten().collect();
    (
        Tensor::from_data(TensorData::new(flat, [clouds.len(), n, k]), device),
        features,
    )
}

/// Indices `[B, N, k]` of each point's `k` nearest neighbours (itself included, as the
/// reference) in `points` `[B, N, 3]`, on the device (the reference's formulation; the
/// forward pass uses [`host_knn_graph`], which gives the same sets without a sort per row).
pub fn knn_graph(points: Tensor<3>, k: usize) -> Tensor<3, Int> {
    let inner = points.clone().matmul(points.clone().swap_dims(1, 2));
    let sq = points.square().sum_dim(2); // [B, N, 1]
    let neg_dist = inner.mul_scalar(2.0) - sq.clone() - sq.swap_dims(1, 2);
    neg_dist.argtopk(k, 2)
}

/// The k-NN `graph` `[B, N, k]` as row indices into the batch's `B · N` points, flattened
/// (`[B · N · k]`): the index [`neighbours`] gathers with, built once per graph.
pub fn neighbour_index(graph: Tensor<3, Int>) -> Tensor<1, Int> {
    let [b, n, k] = graph.dims();
    let offsets = Tensor::<1, Int>::arange(0..b as i64, &graph.device())
        .mul_scalar(n as i64)
        .reshape([b, 1, 1]);
    (graph + offsets).reshape([b * n * k])
}

/// Each point's `k` neighbours' features: `x` `[B, N, C]` at `index` ([`neighbour_index`])
/// → `[B, N, k, C]`.
pub fn neighbours(x: Tensor<3>, index: Tensor<1, Int>, k: usize) -> Tensor<4> {
    let [b, n, c] = x.dims();
    x.reshape([b * n, c]).select(0, index).reshape([b, n, k, c])
}

/// Edge features `[B, N, k, 6]`: `[x_j, x_i]` for the neighbours `j` of each point `i`.
pub fn edge_features(points: Tensor<3>, graph: Tensor<3, Int>) -> Tensor<4> {
    let k = graph.dims()[2];
    let neighbours = neighbours(points.clone(), neighbour_index(graph), k);
    let centres = points.unsqueeze_dim::<4>(2).repeat_dim(2, k);
    Tensor::cat(vec![neighbours, centres], 3)
}

/// DGCNN's sizes ([`BpnetConfig::dgcnn`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DgcnnConfig {
    /// Neighbours of the static k-NN graph (20).
    pub k: usize,
    /// The first layer's edge features.
    pub edge_features: EdgeFeatures,
    /// Output channels of the four edge convolutions.
    pub edge_channels: [usize; 4],
    /// Width `d` of the embedding.
    pub emb_dims: usize,
    pub norm: NormConfig,
}

impl DgcnnConfig {
    pub fn init(&self, device: &Device) -> Dgcnn {
        let mut c_in = self.edge_features.channels();
        let mut convs = Vec::new();
        let mut norms = Vec::new();
        for &c in &self.edge_channels {
            convs.push(LinearConfig::new(c_in, c).with_bias(false).init(device));
            norms.push(self.norm.init(c, device));
            c_in = c;
        }
        Dgcnn {
            convs,
            norms,
            conv5: LinearConfig::new(self.edge_channels.iter().sum(), self.emb_dims)
                .with_bias(false)
                .init(device),
            norm5: self.norm.init(self.emb_dims, device),
            k: self.k,
        }
    }
}

#[derive(Module, Debug)]
pub struct Dgcnn {
    pub convs: Vec<Linear>,
    pub norms: Vec<BatchNorm>,
    pub conv5: Linear,
    pub norm5: BatchNorm,
    pub k: usize,
}

impl Dgcnn {
    /// `points` `[B, N, 3]` and their k-NN `graph` `[B, N, k]` ([`graph_tensor`]) →
    /// per-point embeddings `[B, N, d]`. `edges`: precomputed first-layer edge features
    /// `[B, N, k, C]` ([`EdgeFeatures::Invariant`]); `None` builds the reference's `[x_j, x_i]`.
    pub fn forward(
        &self,
        points: Tensor<3>,
        graph: Tensor<3, Int>,
        edges: Option<Tensor<4>>,
    ) -> Tensor<3> {
        let x = match edges {
            Some(e) => e,
            None => edge_features(points, graph),
        };
        if host::on_host(&x.device()) {
            self.forward_on_host(x)
        } else {
            self.forward_tensors(x)
        }
    }

    /// The layers on the edge features `[B, N, k, C]` as tensor operations (training, WebGPU).
    fn forward_tensors(&self, mut x: Tensor<4>) -> Tensor<3> {
        let mut maxima = Vec::with_capacity(self.convs.len());
        for (conv, norm) in self.convs.iter().zip(&self.norms) {
            x = relu(norm.forward(conv.forward(x)));
            maxima.push(x.clone().max_dim(2).squeeze_dim::<3>(2));
        }
        let concat = Tensor::cat(maxima, 2);
        relu(self.norm5.forward(self.conv5.forward(concat)))
    }

    /// The same on the host ([`host`]): per edge convolution one matrix product into a
    /// reused buffer, the batch norm in place, then ReLU and the maximum over the `k`
    /// neighbours in one pass.
    fn forward_on_host(&self, x: Tensor<4>) -> Tensor<3> {
        let device = x.device();
        let [b, n, k, c0] = x.dims();
        let (points, rows) = (b * n, b * n * k);
        let widths: Vec<usize> = self.convs.iter().map(|c| c.weight.dims()[1]).collect();
        let widest = widths.iter().copied().fold(c0, usize::max);
        let total: usize = widths.iter().sum();
        let mut input = host::values(x);
        input.resize(rows * widest, 0.0);
        let mut output = vec![0.0f32; rows * widest];
        let mut concat = vec![0.0f32; points * total];
        let (mut c_in, mut offset) = (c0, 0);
        for ((conv, norm), &c_out) in self.convs.iter().zip(&self.norms).zip(&widths) {
            let w = host::values(conv.weight.val()); // [c_in, c_out]
            let y = &mut output[..rows * c_out];
            let x = Matrix::dense(&input[..rows * c_in], rows, c_in);
            host::matmul(x, Matrix::dense(&w, c_in, c_out), false, y, c_out);
            norm.forward_on_host(y);
            for (edges, out) in y
                .chunks_exact_mut(k * c_out)
                .zip(concat.chunks_exact_mut(total))
            {
                let best = &mut out[offset..offset + c_out];
                best.fill(0.0); // ReLU's floor: max_k relu(a) = max(0, max_k a)
                for edge in edges.chunks_exact_mut(c_out) {
                    for (v, m) in edge.iter_mut().zip(best.iter_mut()) {
                        // Comparisons, not `f32::max`: that is a libm call in wasm.
                        *v = vector::relu(*v);
                        *m = if *v > *m { *v } else { *m };
                    }
                }
            }
            std::mem::swap(&mut input, &mut output);
            (c_in, offset) = (c_out, offset + c_out);
        }
        let w5 = host::values(self.conv5.weight.val());
        let d = w5.len() / total.max(1);
        let mut z = vec![0.0f32; points * d];
        host::matmul(
            Matrix::dense(&concat, points, total),
            Matrix::dense(&w5, total, d),
            false,
            &mut z,
            d,
        );
        self.norm5.forward_on_host(&mut z);
        z.iter_mut().for_each(|v| *v = vector::relu(*v));
        Tensor::from_data(TensorData::new(z, [b, n, d]), &device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::BpnetConfig;

    #[test]
    fn the_graph_holds_the_nearest_neighbours_and_edges_pair_them_with_the_centre() {
        let device = Device::flex();
        // Points on a line at 0, 1, 3, 7: neighbours of 1 are 1 itself, then 0, then 3.
        let xs = [0.0f32, 1.0, 3.0, 7.0];
        let data: Vec<f32> = xs.iter().flat_map(|&x| [x, 0.0, 0.0]).collect();
        let points = Tensor::<3>::from_data(TensorData::new(data, [1, 4, 3]), &device);
        let graph = knn_graph(points.clone(), 3);
        let idx: Vec<i64> = graph
            .clone()
            .into_data()
            .convert::<i64>()
            .try_to_vec()
            .unwrap();
        assert_eq!(&idx[3..6], &[1, 0, 2]);
        assert_eq!(&idx[9..12], &[3, 2, 1]);
        let edges: Vec<f32> = edge_features(points, graph)
            .into_data()
            .try_to_vec()
            .unwrap();
        // Point 3's second neighbour is point 2 (x = 3), centre x = 7.
        let e = &edges[(3 * 3 + 1) * 6..(3 * 3 + 2) * 6];
        assert_eq!(e, &[3.0, 0.0, 0.0, 7.0, 0.0, 0.0]);
    }

    #[test]
    fn embeddings_have_the_configured_width() {
        let device = Device::flex();
        let config = BpnetConfig {
            k: 4,
            edge_channels: [8, 8, 8, 8],
            emb_dims: 16,
            ..BpnetConfig::small()
        };
        let net = config.dgcnn().init(&device);
        let points = Tensor::<3>::random([2, 10, 3], burn::tensor::Distribution::Default, &device);
        let graph = knn_graph(points.clone(), 4);
        assert_eq!(net.forward(points, graph, None).dims(), [2, 10, 16]);
    }

    #[test]
    fn the_host_layers_equal_the_tensor_layers() {
        let device = Device::flex();
        device.seed(11);
        for mode in [crate::net::BnMode::Current, crate::net::BnMode::Running] {
            let config = BpnetConfig {
                k: 5,
                edge_channels: [8, 8, 16, 8],
                emb_dims: 24,
                ..BpnetConfig::small()
            };
            let mut dgcnn = config.dgcnn();
            dgcnn.norm.mode = mode;
            let net = dgcnn.init(&device);
            let points =
                Tensor::<3>::random([2, 30, 3], burn::tensor::Distribution::Default, &device);
            let graph = knn_graph(points.clone(), 5);
            let x = edge_features(points, graph);
            let host: Vec<f32> = net
                .forward_on_host(x.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            let tensors: Vec<f32> = net.forward_tensors(x).into_data().try_to_vec().unwrap();
            let worst = crate::net::test_support::max_abs_diff(&host, &tensors);
            assert!(worst < 1e-4, "{mode:?}: max |Δ| {worst}");
            assert!(host.iter().any(|v| *v > 0.0));
        }
    }

    #[test]
    fn training_differentiates_through_the_layers() {
        // On an autodiff device the tensor layers run (not the host kernels), so every
        // convolution gets a gradient.
        let device = Device::flex().autodiff();
        let config = BpnetConfig {
            k: 4,
            edge_channels: [4, 4, 4, 4],
            emb_dims: 8,
            ..BpnetConfig::small()
        };
        let net = config.dgcnn().init(&device);
        let points = Tensor::<3>::random([1, 12, 3], burn::tensor::Distribution::Default, &device);
        let graph = knn_graph(points.clone(), 4);
        let grads = net.forward(points, graph, None).square().sum().backward();
        for conv in &net.convs {
            let g = conv
                .weight
                .val()
                .grad(&grads)
                .expect("a gradient for every convolution");
            let g: Vec<f32> = g.into_data().try_to_vec().unwrap();
            assert!(g.iter().any(|v| *v != 0.0));
        }
    }

    #[test]
    fn the_host_graph_has_the_same_neighbour_sets_as_the_reference_topk() {
        let device = Device::flex();
        let pts: Vec<Vec3> = (0..50)
            .map(|i| {
                let f = i as f32 * 0.77;
                Vec3::new(f.sin() * 2.0, (f * 1.3).cos(), (f * 0.21).sin())
            })
            .collect();
        let k = 6;
        let host = host_knn_graph(&pts, k);
        let flat: Vec<f32> = pts.iter().flat_map(|p| p.to_array()).collect();
        let t = Tensor::<3>::from_data(TensorData::new(flat, [1, 50, 3]), &device);
        let dev: Vec<i64> = knn_graph(t, k)
            .into_data()
            .convert::<i64>()
            .try_to_vec()
            .unwrap();
        for (h, d) in host.chunks(k).zip(dev.chunks(k)) {
            let (mut h, mut d) = (h.to_vec(), d.to_vec());
            h.sort();
            d.sort();
            assert_eq!(h, d);
        }
    }
}
