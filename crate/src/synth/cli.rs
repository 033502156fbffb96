//! The library side of `realreg synth`: make pairs on one thread, time them, and write the
//! first pair's depth map (8-bit PNG) and clouds (ASCII PLY) for inspection.

use std::path::{Path, PathBuf};

use super::SynthError;
use super::bench::{BenchReport, run_source};
use super::corpus::Corpus;
use super::modelnet::Split;
use super::modelnet_pair::{ModelNetConfig, ModelNetGenerator};
use super::pair::{PairConfig, PairGenerator};
use super::pair_source::PairSource;
use super::training_pair::TrainingPair;
use super::viz::depth_to_png8;
use crate::io::ply::write_cloud_ply_ascii;

/// Which protocol `realreg synth` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    /// Rendered depth of corpus meshes ([`PairGenerator`]).
    Render,
    /// ModelNet40 partial-to-partial, unseen-category training split ([`ModelNetGenerator`]).
    ModelNet,
}

impl std::str::FromStr for Protocol {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self, SynthError> {
        match s {
            "render" => Ok(Self::Render),
            "modelnet" => Ok(Self::ModelNet),
            other => Err(SynthError::Config {
                field: "protocol",
                reason: format!("{other:?} is not render or modelnet"),
            }),
        }
    }
}

/// Arguments of `realreg synth`.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthArgs {
    pub protocol: Protocol,
    /// Mesh corpus spec (render protocol). `procedural` is the built-in shape families.
    pub corpus: String,
    /// Pairs to make (at least 1).
    pub count: usize,
    pub seed: u64,
    /// Where to write the first pair's depth map; its clouds go beside it as
    /// `<stem>.src.ply` / `<stem>.tgt.ply`. The ModelNet protocol writes only the clouds.
    pub png: Option<PathBuf>,
    /// The shared data directory (`split:` corpus terms read `<data_dir>/meshes/split.json`).
    pub data_dir: PathBuf,
    /// The ModelNet point sets (ModelNet protocol); default
    /// `<data_dir>/modelnet40_normal_resampled_subset`.
    pub modelnet_dir: Option<PathBuf>,
}

/// What `realreg synth` did.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthSummary {
    pub report: BenchReport,
    /// Files written.
    pub written: Vec<PathBuf>,
}

impl SynthSummary {
    /// `{"pairs": N, "seconds": …, "pairs_per_s": …, "mean_src": …, "mean_tgt": …,
    /// "mean_matches": …}` ([`BenchReport::to_json`]).
    pub fn to_json(&self) -> String {
        self.report.to_json()
    }

    /// A human-readable summary.
    pub fn to_text(&self) -> String {
        let r = &self.report;
        let mut s = format!(
            "{} pairs in {:.3} s: {:.1} pairs/s; mean {:.0} source / {:.0} target points before the fixed-size draw, {:.0} matches",
            r.pairs, r.seconds, r.pairs_per_s, r.mean_src, r.mean_tgt, r.mean_matches
        );
        for w in &self.written {
            s.push_str(&format!("\nwrote {}", w.display()));
        }
        s
    }
}

/// Keeps the first pair a source hands out.
struct KeepFirst<'a> {
    inner: &'a mut dyn PairSource,
    first: Option<TrainingPair>,
}

impl PairSource for KeepFirst<'_> {
    fn next_pair(&mut self) -> Result<TrainingPair, SynthError> {
        let p = self.inner.next_pair()?;
        if self.first.is_none() {
            self.first = Some(p.clone());
        }
        Ok(p)
    }
}

/// Runs `realreg synth`; `clock` returns seconds.
pub fn run(args: &SynthArgs, clock: &mut dyn FnMut() -> f64) -> Result<SynthSummary, SynthError> {
    super::check(args.count > 0, "count", "must be at least 1")?;
    if let Some(png) = &args.png {
        // It is written over: a name without `.png` is more likely a mistyped input file.
        let is_png = png
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        super::check(
            is_png,
            "png",
            format!("{} does not end in .png", png.display()),
        )?;
    }
    if let Some(dir) = args.png.as_deref().and_then(Path::parent) {
        let missing = !dir.as_os_str().is_empty() && !dir.is_dir();
        super::check(
            !missing,
            "png",
            format!("directory {} does not exist", dir.display()),
        )?;
    }
    let mut source: Box<dyn PairSource> = match args.protocol {
        Protocol::Render => {
            let corpus = Corpus::from_spec(&args.corpus, &args.data_dir)?;
            let cfg = PairConfig {
                seed: args.seed,
                keep_depth: args.png.is_some(),
                ..Default::default()
            };
            Box::new(PairGenerator::new(corpus, cfg)?)
        }
        Protocol::ModelNet => {
            let cfg = ModelNetConfig {
                seed: args.seed,
                ..Default::default()
            };
            let default_dir = args.data_dir.join("modelnet40_normal_resampled_subset");
            Box::new(ModelNetGenerator::open_unseen(
                args.modelnet_dir.as_deref().unwrap_or(&default_dir),
                Split::Train,
                cfg,
            )?)
        }
    };
    let mut keep = KeepFirst {
        inner: source.as_mut(),
        first: None,
    };
    let report = run_source(&mut keep, args.count, clock)?;
    let mut written = Vec::new();
    if let (Some(png), Some(first)) = (&args.png, &keep.first) {
        if let Some(depth) = &first.depth {
            write(png, &depth_to_png8(depth)?)?;
            written.push(png.clone());
        }
        for (suffix, cloud) in [("src", &first.source), ("tgt", &first.target)] {
            let path = png.with_extension(format!("{suffix}.ply"));
            write(&path, write_cloud_ply_ascii(cloud).as_bytes())?;
            written.push(path);
        }
    }
    Ok(SynthSummary { report, written })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    std::fs::write(path, bytes).map_err(|e| SynthError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use super::*;

    #[test]
    fn writes_a_depth_png_and_the_first_clouds() {
        let dir = std::env::temp_dir().join(format!("realreg-synth-cli-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let png = dir.join("first.png");
        let args = SynthArgs {
            protocol: "render".parse().unwrap(),
            corpus: "procedural:torus".into(),
            count: 2,
            seed: 1,
            png: Some(png.clone()),
            data_dir: dir.clone(),
            modelnet_dir: None,
        };
        let mut t = 0.0;
        let s = run(&args, &mut || {
            t += 1.0;
            t
        })
        .unwrap();
        assert_eq!(s.report.pairs, 2);
        assert_eq!(
            s.written,
            vec![
                png.clone(),
                dir.join("first.src.ply"),
                dir.join("first.tgt.ply")
            ]
        );
        let decoder = png::Decoder::new(std::io::Cursor::new(std::fs::read(&png).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (320, 320));
        let lit = buf.iter().filter(|&&b| b > 0).count();
        assert!(lit > 1000 && lit < 320 * 320 / 2, "{lit} object pixels");
        let src = crate::io::load_cloud_file(&dir.join("first.src.ply")).unwrap();
        assert_eq!(src.len(), 1024);
        let json: serde_json::Value = serde_json::from_str(&s.to_json()).unwrap();
        assert_eq!(json["pairs"], 2);
        assert!(json["pairs_per_s"].as_f64().unwrap() > 0.0);
        std::fs::remove_dir_all(&dir).unwrap();
        let bad = SynthArgs {
            corpus: "nonsense".into(),
            png: None,
            ..args
        };
        assert!(matches!(run(&bad, &mut || 0.0), Err(SynthError::Corpus(_))));
        // --png is written over: a name that is not a .png is refused, the file untouched.
        let mesh = std::env::temp_dir().join(format!("realreg-synth-{}.ply", std::process::id()));
        std::fs::write(&mesh, b"ply").unwrap();
        let wrong = SynthArgs {
            png: Some(mesh.clone()),
            ..bad
        };
        let err = run(&wrong, &mut || 0.0).unwrap_err().to_string();
        assert!(err.contains("does not end in .png"), "{err}");
        assert_eq!(std::fs::read(&mesh).unwrap(), b"ply");
        let _ = std::fs::remove_file(&mesh);
        assert!("depth".parse::<Protocol>().is_err());
    }
}
