//! `realreg bench ppf`: PPF's model-table build and its matching timed separately, per
//! object of one BOP image (the table is built once per mesh and cached).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use realreg::classical::ppf::{PpfModel, PpfModelOptions, PpfOptions, ppf_register};
use realreg::eval::{add, add_s, is_correct_add};
use realreg::io::bop::BopDataset;
use realreg::register::bop::load_bop_target;
use realreg::register::cli::MODEL_SAMPLES;
use realreg::register::{Method, RegisterOptions, prepare};
use realreg::render::sample_surface;

#[derive(Args)]
pub struct BenchPpfArgs {
    /// BOP dataset root.
    #[arg(long, default_value = "../shared/data/bop_lmo_sample")]
    root: PathBuf,
    #[arg(long, default_value_t = 2)]
    scene: u32,
    #[arg(long, default_value_t = 3)]
    im: u32,
    /// Matching runs per object (the mean is printed).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
}

pub fn bench_ppf(a: &BenchPpfArgs) -> Result<bool, String> {
    let ds = BopDataset::new(&a.root);
    let scene = ds.scene(a.scene).map_err(|e| e.to_string())?;
    let image = scene.image(a.im).map_err(|e| e.to_string())?;
    println!(
        "{:>4} {:>8} {:>8} {:>9} {:>10} {:>10} {:>9} {:>3}",
        "obj", "model", "scene", "pairs", "table ms", "match ms", "ADD(-S)", "ok"
    );
    let (mut table_total, mut match_total, mut ok) = (0.0, 0.0, 0);
    for o in &image.objects {
        let mesh = ds.load_model(o.obj_id).map_err(|e| e.to_string())?;
        let t = load_bop_target(&ds, a.scene, a.im, o.obj_id, &mesh).map_err(|e| e.to_string())?;
        let model = sample_surface(&mesh, MODEL_SAMPLES, 0);
        let opts = RegisterOptions {
            method: Method::Ppf,
            ..Default::default()
        };
        let p = prepare(&model, &t.cloud, &opts).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let table =
            PpfModel::build(&p.model, &PpfModelOptions::default()).map_err(|e| e.to_string())?;
        let table_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let mut out = None;
        for _ in 0..a.repeat.max(1) {
            out = Some(
                ppf_register(&table, &p.target, &PpfOptions::default())
                    .map_err(|e| e.to_string())?,
            );
        }
        let match_ms = t1.elapsed().as_secs_f64() * 1e3 / a.repeat.max(1) as f64;
        let pose = out.map(|o| o.result.target_from_source).unwrap_or_default();
        let d = t.diameter.unwrap_or(table.diameter);
        let err = if t.symmetric {
            add_s(&model.points, &pose, &t.camera_from_model).map_err(|e| e.to_string())?
        } else {
            add(&model.points, &pose, &t.camera_from_model)
        };
        let good = is_correct_add(err, d, 0.1);
        ok += good as usize;
        table_total += table_ms;
        match_total += match_ms;
        println!(
            "{:>4} {:>8} {:>8} {:>9} {:>10.1} {:>10.1} {:>9.1} {:>3}",
            o.obj_id,
            table.sampled.len(),
            p.target.len(),
            table.pairs(),
            table_ms,
            match_ms,
            err,
            if good { "✓" } else { "✗" }
        );
    }
    let n = image.objects.len().max(1) as f64;
    println!(
        "mean: table {:.1} ms, match {:.1} ms; {ok}/{} within ADD(-S)-0.1d",
        table_total / n,
        match_total / n,
        image.objects.len()
    );
    Ok(true)
}
