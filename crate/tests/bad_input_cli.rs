//! The command line on bad input: each refusal exits non-zero with a message naming the flag,
//! the file or the value that is wrong, before any long work; and `register --bop` takes the
//! dataset's own mesh when `--model` is left out.

#[allow(dead_code)] // train_command is for the train tests
mod test_support;

use std::process::{Command, Output};

use test_support::data_dir;

fn realreg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_realreg"))
        .args(args)
        .output()
        .unwrap()
}

fn register(args: &[&str]) -> Output {
    realreg(&[&["register"][..], args].concat())
}

/// Runs `realreg args`, expects a failure whose stderr matches every one of `needles`.
#[track_caller]
fn refused(args: &[&str], needles: &[&str]) {
    let out = realreg(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} does not say {n:?}");
    }
}

/// The ground-truth pose of object 5 (the can) in scene 2, image 3 of the LM-O sample, as a
/// start-pose file.
fn gt_init(dir: &std::path::Path) -> std::path::PathBuf {
    let gt: serde_json::Value = serde_json::from_slice(
        &std::fs::read(data_dir().join("bop_lmo_sample/test/000002/scene_gt.json")).unwrap(),
    )
    .unwrap();
    let pose = gt["3"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["obj_id"] == 5)
        .unwrap();
    let path = dir.join("init.json");
    let init = serde_json::json!({"cam_R_m2c": pose["cam_R_m2c"], "cam_t_m2c": pose["cam_t_m2c"]});
    std::fs::write(&path, init.to_string()).unwrap();
    path
}

#[test]
fn a_bop_target_without_model_uses_the_datasets_mesh() {
    let dir = std::env::temp_dir().join(format!("realreg-register-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = data_dir().join("bop_lmo_sample");
    let root = root.to_str().unwrap();
    let init = gt_init(&dir);
    let bop = ["--bop", root, "--scene", "2", "--im", "3"];
    let icp = [
        "--method",
        "icp",
        "--init",
        init.to_str().unwrap(),
        "--json",
    ];

    let out = register(&[&bop[..], &["--obj", "5"], &icp[..]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["model_points"].as_u64().unwrap() > 1000, "{report}");
    assert_eq!(report["gt"]["correct"], true, "{report}");

    // The same registration with the model named gives the same pose.
    let model = data_dir().join("bop_lmo_sample/models/obj_000005.ply");
    let named = register(
        &[
            &["--model", model.to_str().unwrap()][..],
            &bop,
            &["--obj", "5"],
            &icp,
        ]
        .concat(),
    );
    let named: serde_json::Value = serde_json::from_slice(&named.stdout).unwrap();
    assert_eq!(named["cam_t_m2c"], report["cam_t_m2c"]);

    // Object 2 is not in the sample: the error names the mesh it looked for.
    let out = register(&[&bop[..], &["--obj", "2"], &icp[..]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("obj_000002.ply"),
        "{err}"
    );

    // Without a dataset the model is required.
    let out = register(&["--target", "x.ply", "--method", "icp"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--model"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_refuses_what_would_give_an_empty_or_meaningless_table() {
    let dir = std::env::temp_dir().join(format!("realreg-eval-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = data_dir().join("bop_lmo_sample");
    let bop = ["eval", "bop", "--root", root.to_str().unwrap()];
    // No instance of object 2: an error, not an empty table with AR 0.
    refused(
        &[&bop[..], &["--method", "icp", "--obj", "2"]].concat(),
        &["no instance to evaluate"],
    );
    // A broken weights file is found before the evaluation, once.
    let broken = dir.join("broken.rrw");
    let weights = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/bpnet-small.rrw"),
    )
    .unwrap();
    std::fs::write(&broken, &weights[..weights.len() / 2]).unwrap();
    let w = broken.to_str().unwrap();
    refused(
        &[
            &bop[..],
            &["--method", "bpnet", "--obj", "5", "--weights", w],
        ]
        .concat(),
        &["truncated"],
    );
    // An output folder that does not exist is found before the evaluation.
    refused(
        &[
            &bop[..],
            &[
                "--method",
                "icp",
                "--obj",
                "5",
                "--json",
                "/nonexistent/x.json",
            ],
        ]
        .concat(),
        &["/nonexistent", "does not exist"],
    );
    let data = data_dir();
    refused(
        &[
            "eval",
            "render",
            "--count",
            "0",
            "--method",
            "icp",
            "--data",
            data.to_str().unwrap(),
        ],
        &["--count must be at least 1"],
    );
    // A training setting out of range is refused before the output folder is made.
    let out = dir.join("run");
    refused(
        &[
            "train",
            "--out",
            out.to_str().unwrap(),
            "--batch",
            "0",
            "--data",
            data.to_str().unwrap(),
        ],
        &["batch is 0"],
    );
    assert!(!out.exists(), "a refused train made {}", out.display());
    // The default data folder is relative to the current one: a wrong one is named as such.
    refused(
        &[
            "eval",
            "render",
            "--count",
            "1",
            "--method",
            "icp",
            "--data",
            "/nonexistent/data",
        ],
        &["--data /nonexistent/data: no such folder"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn flags_the_method_would_ignore_are_refused() {
    let dir = std::env::temp_dir().join(format!("realreg-ignored-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = data_dir().join("bop_lmo_sample");
    let init = gt_init(&dir);
    let init = init.to_str().unwrap();
    let bop = [
        "register",
        "--bop",
        root.to_str().unwrap(),
        "--scene",
        "2",
        "--im",
        "3",
        "--obj",
        "5",
    ];
    // A start pose only ICP's two forms read (ppf + --refine icp reported it as if used).
    for method in ["icp-multistart", "ppf", "bpnet"] {
        refused(
            &[&bop[..], &["--method", method, "--init", init]].concat(),
            &["--init is the start pose of icp and icp-plane", method],
        );
    }
    refused(
        &[&bop[..], &["--method", "icp", "--ransac", "open3d"]].concat(),
        &["--ransac (the form of RANSAC) applies to method ransac, not icp"],
    );
    refused(
        &[&bop[..], &["--method", "ppf", "--verify", "view"]].concat(),
        &["--verify applies to the learned methods"],
    );
    refused(
        &[
            &bop[..],
            &["--method", "icp", "--init", init, "--repeat", "0"],
        ]
        .concat(),
        &["--repeat 0"],
    );
    let eval = [
        "eval",
        "bop",
        "--root",
        root.to_str().unwrap(),
        "--obj",
        "5",
    ];
    refused(
        &[&eval[..], &["--method", "ppf", "--ransac", "lo"]].concat(),
        &["--ransac (the form of RANSAC) applies to method ransac, not ppf"],
    );
    // What applies still runs.
    let out = realreg(&[&bop[..], &["--method", "icp", "--init", init, "--json"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
