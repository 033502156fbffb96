//! Classical registration: ICP (point-to-point, point-to-plane), FPFH features and
//! correspondences, RANSAC, FGR, TEASER++, point-pair-feature voting. Every method returns
//! [`crate::registration::RegistrationResult`]; coarse → fine is [`crate::register::refine`].

// Benchmarks: only the CLI (`realreg bench …`) and the wasm `bench` exports compile them.
#[cfg(any(feature = "bench", feature = "cli"))]
pub mod bench;
pub mod correspondence;
pub mod fgr;
pub mod fpfh;
pub mod icp;
pub mod ppf;
pub mod ransac;
pub mod teaser;
