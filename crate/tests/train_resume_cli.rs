//! `realreg train` resumed without the network flags trains on with its checkpoint's
//! (`--edge-features`, `--points`, `--voxel`) and says so; a flag that contradicts the
//! checkpoint is refused, naming the checkpoint's settings, and the run's files stay as
//! they were.

use std::path::Path;

use realreg::train::Checkpoint;

mod test_support;

/// `realreg train` on a tiny input, one worker, `extra` flags added: exit code and stderr.
fn train(out: &Path, iterations: usize, extra: &[&str]) -> (i32, String) {
    let o = test_support::train_command(out, iterations)
        .args(["--workers", "1"])
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn iteration(out: &Path) -> usize {
    Checkpoint::read(&out.join("checkpoint"))
        .unwrap()
        .expect("a checkpoint")
        .iteration
}

#[test]
fn a_resume_takes_the_checkpoints_network_flags_and_refuses_contradicting_ones() {
    let out = std::env::temp_dir().join(format!("realreg-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let first = [
        "--edge-features",
        "chiral",
        "--points",
        "32,24",
        "--voxel",
        "0.2",
    ];
    let (code, err) = train(&out, 2, &first);
    assert_eq!(code, 0, "{err}");
    assert_eq!(iteration(&out), 2);

    // No network flags: the checkpoint's, named, and the run goes on.
    let (code, err) = train(&out, 4, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("with its checkpoint's --edge-features chiral --points 32,24 --voxel 0.2"),
        "{err}"
    );
    assert_eq!(iteration(&out), 4);

    // A flag against the checkpoint: refused with both settings named, nothing trained.
    let log = std::fs::read(out.join("log.jsonl")).unwrap();
    let (code, err) = train(&out, 6, &["--edge-features", "xyz"]);
    assert_ne!(code, 0);
    assert!(
        !err.contains("resuming"),
        "a refused resume announced itself: {err}"
    );
    assert!(
        err.contains("--edge-features chiral --points 32,24")
            && err.contains("--edge-features xyz"),
        "{err}"
    );
    assert_eq!(iteration(&out), 4);
    assert_eq!(std::fs::read(out.join("log.jsonl")).unwrap(), log);
    let _ = std::fs::remove_dir_all(&out);
}
