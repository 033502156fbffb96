//! `realreg register` on a BOP frame: the model defaults to the dataset's own mesh, and the
//! refusals (no model and no dataset, an object the dataset has no mesh for) name what is
//! wrong.

#[allow(dead_code)] // train_command is for the train tests
mod test_support;

use std::process::{Command, Output};

use test_support::data_dir;

fn register(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_realreg"))
        .arg("register")
        .args(args)
        .output()
        .unwrap()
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
