//! `realreg train` killed with SIGKILL at 20 seeded moments (issue 13, item 7): after every
//! kill the checkpoint directory holds a checkpoint that loads (or none yet, before the
//! first save), its iteration never goes back, and a final uninterrupted invocation resumes
//! from the last complete checkpoint and finishes the run.
//!
//! A tiny network input (32 source / 24 target points, batch 2, two workers) on the shared
//! data's `train` meshes, a checkpoint after every iteration, so kills land inside saves.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use realreg::train::Checkpoint;

mod test_support;
use test_support::data_dir;

fn train(out: &Path, iterations: usize) -> Command {
    let mut c = test_support::train_command(out, iterations);
    c.args(["--points", "32,24", "--workers", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// Complete step lines in the run's log so far.
fn step_lines(out: &Path) -> usize {
    std::fs::read_to_string(out.join("log.jsonl"))
        .map(|l| {
            l.lines()
                .filter(|l| l.contains("\"kind\":\"step\""))
                .count()
        })
        .unwrap_or(0)
}

/// The checkpoint's iteration after loading it in full, or `None` when there is none yet.
fn loadable(dir: &Path) -> Option<usize> {
    let state = Checkpoint::read(dir).unwrap_or_else(|e| panic!("unreadable state: {e}"))?;
    let (trainer, _) = Checkpoint::resume(dir, &realreg::net::cpu())
        .unwrap_or_else(|e| panic!("checkpoint at {} fails to load: {e}", state.iteration));
    assert_eq!(trainer.iteration, state.iteration);
    Some(state.iteration)
}

#[test]
fn training_killed_at_twenty_moments_always_leaves_a_checkpoint_that_resumes() {
    assert!(
        data_dir().join("meshes/split.json").is_file(),
        "{} has no meshes/split.json",
        data_dir().display()
    );
    let out = std::env::temp_dir().join(format!("realreg-train-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let ckpt = out.join("checkpoint");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(13);
    let (mut last, mut advanced) = (0usize, 0usize);
    for kill in 0..20 {
        let steps_before = step_lines(&out);
        let mut child = train(&out, 1_000_000)
            .spawn()
            .expect("realreg train starts");
        // The first 4 kills land while the process starts or resumes; the others after it
        // has logged a step of its own, at a seeded moment within the next second (a save
        // follows every step, so most land inside or between saves).
        let start = Instant::now();
        let delay = Duration::from_millis(rng.random_range(0..1000));
        let mut since: Option<Instant> = (kill < 4).then_some(start);
        loop {
            if since.is_none() && step_lines(&out) > steps_before {
                since = Some(Instant::now());
            }
            if since.is_some_and(|t| t.elapsed() >= delay) {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "kill {kill}: no step logged within 2 minutes"
            );
            if let Some(status) = child.try_wait().unwrap() {
                let mut err = String::new();
                let _ = child.stderr.take().unwrap().read_to_string(&mut err);
                panic!("kill {kill}: train exited by itself ({status}): {err}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if let Some(it) = loadable(&ckpt) {
            assert!(
                it >= last,
                "kill {kill}: the checkpoint went back from {last} to {it}"
            );
            advanced += usize::from(it > last);
            last = it;
        }
    }
    assert!(
        advanced >= 12,
        "the invocations killed after a step saved something ({advanced} of 20)"
    );
    // An uninterrupted invocation resumes the last checkpoint and completes three more
    // iterations.
    let target = last + 3;
    let o = train(&out, target).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(loadable(&ckpt), Some(target));
    let log = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
    let resumed_at = log
        .lines()
        .filter(|l| l.contains("\"kind\":\"start\""))
        .next_back()
        .and_then(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .and_then(|v| v["iteration"].as_u64());
    assert_eq!(
        resumed_at,
        Some(last as u64),
        "resumed at the last checkpoint"
    );
    let _ = std::fs::remove_dir_all(&out);
}
