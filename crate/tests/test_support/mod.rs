//! Helpers shared by the CLI integration tests (`mod test_support;` in each).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The shared data directory: `$REALREG_DATA`, else `../shared/data` beside the checkout.
pub fn data_dir() -> PathBuf {
    std::env::var_os("REALREG_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))
}

/// `realreg train` for `iterations` iterations into `out` on the shared data's meshes, at
/// batch 2 with a checkpoint and a log line every iteration and one validation pair that
/// never runs during the run; a test adds the network and worker flags it needs.
pub fn train_command(out: &Path, iterations: usize) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_realreg"));
    c.args(["train", "--batch", "2"])
        .args(["--checkpoint-every", "1", "--log-every", "1"])
        .args(["--val-pairs", "1", "--validate-every", "1000000"])
        .arg("--iterations")
        .arg(iterations.to_string())
        .arg("--out")
        .arg(out)
        .arg("--data")
        .arg(data_dir());
    c
}
