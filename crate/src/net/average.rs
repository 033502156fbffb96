//! Weight averaging (stochastic weight averaging, Izmailov et al. 2018): the element-wise
//! mean of several snapshots of one network, e.g. the checkpoints of a training run at a
//! constant learning rate, whose validation figures swing from one checkpoint to the next.
//!
//! With current-statistics batch norm (guideline 2) the mean of the parameters is the whole
//! network: no running statistics have to be recomputed on training data afterwards, as
//! SWA needs with running statistics. Running statistics, where a network has them, are
//! averaged like the parameters.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Tensor, TensorData};

use super::Bpnet;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AverageError {
    #[error("no networks to average")]
    Empty,
    #[error("network {index} cannot be averaged with the first: {what}")]
    Mismatch { index: usize, what: String },
    #[error("reading a parameter back: {0}")]
    Readback(String),
}

/// Every float tensor of a module (parameters and running statistics, in module order):
/// its values and shape.
struct Collect(Vec<(Vec<f32>, Vec<usize>)>, Option<String>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let dims = t.dims().to_vec();
        match t.into_data().try_into_vec::<f32>() {
            Ok(v) => self.0.push((v, dims)),
            Err(e) => {
                self.1.get_or_insert_with(|| format!("{e:?}"));
            }
        }
    }
}

/// Every float tensor of `net` (parameters and running statistics, in module order): its
/// values and shape.
pub(crate) fn tensors(net: &Bpnet) -> Result<Vec<(Vec<f32>, Vec<usize>)>, AverageError> {
    let mut c = Collect(Vec::new(), None);
    net.visit(&mut c);
    match c.1 {
        Some(e) => Err(AverageError::Readback(e)),
        None => Ok(c.0),
    }
}

/// Puts the given values into the float tensors, in module order (the shapes are checked by
/// [`average`] beforehand).
struct Fill(std::vec::IntoIter<Vec<f32>>);

impl ModuleMapper for Fill {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, _) = param.consume();
        let values = self.0.next().expect("one value list per float tensor");
        let data = TensorData::new(values, tensor.dims().to_vec());
        Param::initialized(id, Tensor::from_data(data, &tensor.device()))
    }
}

/// The element-wise mean of `nets` (accumulated in f64), as a network with the first one's
/// configuration and device. Every network must have the same configuration (the input it
/// was trained on included) and so the same tensors.
pub fn average(nets: &[Bpnet]) -> Result<Bpnet, AverageError> {
    let first = nets.first().ok_or(AverageError::Empty)?;
    let reference = tensors(first)?;
    let mut sum: Vec<Vec<f64>> = reference
        .iter()
        .map(|(v, _)| v.iter().map(|&x| x as f64).collect())
        .collect();
    for (index, net) in nets.iter().enumerate().skip(1) {
        if net.config() != first.config() {
            return Err(AverageError::Mismatch {
                index,
                what: "its configuration differs".into(),
            });
        }
        let other = tensors(net)?;
        if other.len() != reference.len() || other.iter().zip(&reference).any(|(a, b)| a.1 != b.1) {
            return Err(AverageError::Mismatch {
                index,
                what: "its tensors have other shapes".into(),
            });
        }
        for (acc, (values, _)) in sum.iter_mut().zip(other) {
            for (a, x) in acc.iter_mut().zip(values) {
                *a += x as f64;
            }
        }
    }
    let n = nets.len() as f64;
    let means: Vec<Vec<f32>> = sum
        .into_iter()
        .map(|acc| acc.into_iter().map(|a| (a / n) as f32).collect())
        .collect();
    Ok(first.clone().map(&mut Fill(means.into_iter())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::cpu;
    use crate::net::test_support::{max_abs_diff, tiny_config};

    fn flat(net: &Bpnet) -> Vec<f32> {
        tensors(net)
            .unwrap()
            .into_iter()
            .flat_map(|t| t.0)
            .collect()
    }

    #[test]
    fn the_mean_of_two_networks_is_their_midpoint_and_of_one_itself() {
        let device = cpu();
        let a = tiny_config().init(&device).unwrap();
        let b = tiny_config().init(&device).unwrap();
        let (fa, fb) = (flat(&a), flat(&b));
        assert!(max_abs_diff(&fa, &fb) > 1e-3, "two inits should differ");
        assert_eq!(flat(&average(std::slice::from_ref(&a)).unwrap()), fa);
        let mid: Vec<f32> = fa.iter().zip(&fb).map(|(x, y)| 0.5 * (x + y)).collect();
        let m = average(&[a.clone(), b.clone()]).unwrap();
        assert!(max_abs_diff(&flat(&m), &mid) < 1e-6);
        // The mean is a working network with the same configuration.
        assert_eq!(m.config(), a.config());
        assert_eq!(m.num_params(), a.num_params());
        // The order of the snapshots does not matter.
        assert!(max_abs_diff(&flat(&average(&[b, a]).unwrap()), &mid) < 1e-6);
    }

    #[test]
    fn networks_of_other_sizes_or_none_are_refused() {
        let device = cpu();
        let a = tiny_config().init(&device).unwrap();
        let wider = crate::net::BpnetConfig {
            emb_dims: 24,
            ..tiny_config()
        }
        .init(&device)
        .unwrap();
        assert_eq!(average(&[]).unwrap_err(), AverageError::Empty);
        let err = average(&[a.clone(), a, wider]).unwrap_err();
        assert!(
            matches!(err, AverageError::Mismatch { index: 2, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("network 2"), "{err}");
    }
}
