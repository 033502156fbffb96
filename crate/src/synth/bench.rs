//! Throughput of the pair generators, on one thread. The clock is an argument (seconds as
//! `f64`): `std::time::Instant` natively, `js_sys::Date::now() / 1000` in wasm.

use serde::Serialize;

use super::SynthError;
use super::corpus::Corpus;
use super::pair::{PairConfig, PairGenerator};
use super::pair_source::PairSource;

/// What [`run`] measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BenchReport {
    /// Pairs made.
    pub pairs: usize,
    /// Wall-clock seconds for all of them (generator set-up excluded).
    pub seconds: f64,
    pub pairs_per_s: f64,
    /// Mean source / target points available before the fixed-size draw
    /// ([`super::TrainingPair::source_voxels`], [`super::TrainingPair::target_voxels`]).
    pub mean_src: f64,
    pub mean_tgt: f64,
    /// Mean ground-truth matches per pair.
    pub mean_matches: f64,
}

impl BenchReport {
    /// One-line JSON, e.g. `{"pairs":100,"seconds":0.4,"pairs_per_s":250.0,…}`.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// The rendered-depth protocol on the procedural corpus: `count` pairs with `config`, the
/// generator seeded with `seed` (overriding `config.seed`).
pub fn run(
    config: &PairConfig,
    count: usize,
    seed: u64,
    clock: &mut dyn FnMut() -> f64,
) -> Result<BenchReport, SynthError> {
    let config = PairConfig { seed, ..*config };
    let mut generator = PairGenerator::new(Corpus::procedural(), config)?;
    run_source(&mut generator, count, clock)
}

/// `count` pairs of any generator.
pub fn run_source(
    source: &mut dyn PairSource,
    count: usize,
    clock: &mut dyn FnMut() -> f64,
) -> Result<BenchReport, SynthError> {
    let start = clock();
    let (mut src, mut tgt, mut matches) = (0usize, 0usize, 0usize);
    for _ in 0..count {
        let p = source.next_pair()?;
        src += p.source_voxels;
        tgt += p.target_voxels;
        matches += p.assignment.matches();
    }
    let seconds = (clock() - start).max(0.0);
    let per = |x: usize| {
        if count == 0 {
            0.0
        } else {
            x as f64 / count as f64
        }
    };
    Ok(BenchReport {
        pairs: count,
        seconds,
        pairs_per_s: if seconds > 0.0 {
            count as f64 / seconds
        } else {
            0.0
        },
        mean_src: per(src),
        mean_tgt: per(tgt),
        mean_matches: per(matches),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_pairs_and_uses_the_clock() {
        let mut t = 0.0;
        let mut clock = || {
            t += 0.5;
            t
        };
        let cfg = PairConfig {
            surface_samples: 1024,
            num_source: 256,
            num_target: 128,
            min_target_points: 128,
            ..Default::default()
        };
        let r = run(&cfg, 2, 5, &mut clock).unwrap();
        assert_eq!(r.pairs, 2);
        assert_eq!(r.seconds, 0.5);
        assert_eq!(r.pairs_per_s, 4.0);
        assert!(
            r.mean_src > 256.0 && r.mean_tgt > 128.0 && r.mean_matches > 10.0,
            "{r:?}"
        );
        assert!(r.to_json().starts_with("{\"pairs\":2,"));
    }
}
