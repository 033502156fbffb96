//! Writes a randomly initialised BPNet (small preset) as a weights file, for the npm
//! package's tests while no trained `crate/weights/bpnet-small.rrw` exists:
//! `cargo run -p realreg --example write_weights -- OUT.rrw [SEED]`. The header's notes say
//! `"random_init": true`, so tests (and people) can tell it from trained weights.

use realreg::net::{BpnetConfig, cpu, weights};

fn main() -> std::process::ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(out) = args.next() else {
        eprintln!("usage: write_weights OUT.rrw [SEED]");
        return std::process::ExitCode::from(2);
    };
    let seed: u64 = match args.next().map(|s| s.parse()) {
        None => 0,
        Some(Ok(s)) => s,
        Some(Err(e)) => {
            eprintln!("error: SEED: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let device = cpu();
    device.seed(seed);
    let result = BpnetConfig::small()
        .init(&device)
        .map_err(|e| e.to_string())
        .and_then(|net| {
            let mut notes = serde_json::Map::new();
            notes.insert("random_init".into(), true.into());
            notes.insert("seed".into(), seed.into());
            weights::to_bytes(&net, notes).map_err(|e| e.to_string())
        })
        .and_then(|bytes| {
            weights::save(std::path::Path::new(&out), &bytes).map_err(|e| e.to_string())?;
            Ok(bytes.len())
        });
    match result {
        Ok(len) => {
            println!("wrote {out} ({len} bytes, random small BPNet, seed {seed})");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
