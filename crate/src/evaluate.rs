//! Evaluation runners: a method registered on whole datasets with known poses, scored with
//! [`crate::eval`]'s metrics — the tables of `realreg eval render | modelnet | bop`.
//!
//! - [`pairs`]: a method on synthetic pairs (rendered depth of held-out meshes, the ModelNet
//!   protocol), the paper's accuracy curves;
//! - `bop` (native, feature `net`): every annotated instance of a BOP directory, ADD(-S) and
//!   BOP's Average Recall, the BOP result CSV.

#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod bop;
pub mod pairs;
