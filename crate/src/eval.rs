//! Pose-error metrics of the paper and of BOP. (The runners that register whole datasets
//! and report these live above [`crate::register`], in `crate::evaluate`.)
//!
//! - [`metrics`]: rotation and translation errors, the ModelNet translation MSE, the paper's
//!   "mAP" accuracy curves and their thresholds;
//! - [`add`]: ADD, ADD-S (ADI), model diameter, correctness at `0.1 · diameter`, and
//!   [`evaluate_pose`] bundling them;
//! - [`bop_errors`]: the BOP challenge's VSD, MSSD, MSPD and Average Recall;

pub mod add;
pub mod bop_errors;
pub mod metrics;

pub use add::{PoseErrors, add, add_s, evaluate_pose, is_correct_add, model_diameter};
pub use metrics::{
    map_at_thresholds, rotation_error_deg, translation_error, translation_mse, translation_rmse,
};

/// Why a metric cannot be computed on its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    #[error("{what} is empty")]
    Empty { what: &'static str },
    #[error(transparent)]
    Knn(#[from] crate::knn::KnnError),
}
