//! DGCNN embedding (DCP's variant, as BPNet uses it): a static k-NN graph on xyz, edge
//! features `[x_j, x_i]`, four 1×1 edge convolutions (no bias) with BN + ReLU, the maximum
//! over the k neighbours after each, and a last 1×1 convolution of their concatenation.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor};

use super::config::BpnetConfig;
use super::norm::BatchNorm;

/// Indices `[B, N, k]` of each point's `k` nearest neighbours (itself included, as the
/// reference) in `points` `[B, N, 3]`.
pub fn knn_graph(points: Tensor<3>, k: usize) -> Tensor<3, Int> {
    let inner = points.clone().matmul(points.clone().swap_dims(1, 2));
    let sq = points.square().sum_dim(2); // [B, N, 1]
    let neg_dist = inner.mul_scalar(2.0) - sq.clone() - sq.swap_dims(1, 2);
    neg_dist.argtopk(k, 2)
}

/// Edge features `[B, N, k, 6]`: `[x_j, x_i]` for the neighbours `j` of each point `i`.
pub fn edge_features(points: Tensor<3>, graph: Tensor<3, Int>) -> Tensor<4> {
    let [b, n, c] = points.dims();
    let k = graph.dims()[2];
    let device = points.device();
    let offsets = Tensor::<1, Int>::arange(0..b as i64, &device)
        .mul_scalar(n as i64)
        .reshape([b, 1, 1]);
    let flat = (graph + offsets).reshape([b * n * k]);
    let neighbours: Tensor<4> = points
        .clone()
        .reshape([b * n, c])
        .select(0, flat)
        .reshape([b, n, k, c]);
    let centres = points.unsqueeze_dim::<4>(2).repeat_dim(2, k);
    Tensor::cat(vec![neighbours, centres], 3)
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
    pub fn new(config: &BpnetConfig, device: &Device) -> Self {
        let bn = |c| BatchNorm::new(c, config.bn, config.bn_eps, config.bn_momentum, device);
        let mut c_in = 6;
        let mut convs = Vec::new();
        let mut norms = Vec::new();
        for &c in &config.edge_channels {
            convs.push(LinearConfig::new(c_in, c).with_bias(false).init(device));
            norms.push(bn(c));
            c_in = c;
        }
        Dgcnn {
            convs,
            norms,
            conv5: LinearConfig::new(config.concat_dims(), config.emb_dims)
                .with_bias(false)
                .init(device),
            norm5: bn(config.emb_dims),
            k: config.k,
        }
    }

    /// `points` `[B, N, 3]` → per-point embeddings `[B, N, d]`.
    pub fn forward(&self, points: Tensor<3>) -> Tensor<3> {
        let n = points.dims()[1];
        let graph = knn_graph(points.clone(), self.k.min(n));
        let mut x = edge_features(points, graph);
        let mut maxima = Vec::with_capacity(self.convs.len());
        for (conv, norm) in self.convs.iter().zip(&self.norms) {
            x = relu(norm.forward(conv.forward(x)));
            maxima.push(x.clone().max_dim(2).squeeze_dim::<3>(2));
        }
        let concat = Tensor::cat(maxima, 2);
        relu(self.norm5.forward(self.conv5.forward(concat)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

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
        let net = Dgcnn::new(&config, &device);
        let points = Tensor::<3>::random([2, 10, 3], burn::tensor::Distribution::Default, &device);
        assert_eq!(net.forward(points).dims(), [2, 10, 16]);
    }
}
