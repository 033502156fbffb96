//! Tests of the BOP readers: error messages on synthetic JSON, values on the LM-O sample.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::json;

use super::json::{parse_scene_camera, parse_scene_gt, parse_scene_gt_info};
use super::models_info::parse_models_info;
use super::*;

const K: [f64; 9] = [
    572.4114, 0.0, 325.2611, 0.0, 573.57043, 242.04899, 0.0, 0.0, 1.0,
];
const R: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

fn cameras() -> BTreeMap<u32, SceneImage> {
    let cam =
        json!({ "3": { "cam_K": K, "depth_scale": 1.0 }, "4": { "cam_K": K, "depth_scale": 0.1 } });
    parse_scene_camera(Path::new("scene_camera.json"), &cam).unwrap()
}

fn gt_error(gt: serde_json::Value) -> String {
    let mut images = cameras();
    parse_scene_gt(
        Path::new("scene_gt.json"),
        &gt,
        &mut images,
        None,
        Path::new("scene_gt_info.json"),
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn scene_gt_errors_name_file_image_object_and_key() {
    let ok = json!({ "cam_R_m2c": R, "cam_t_m2c": [1.0, 2.0, 3.0], "obj_id": 5 });
    let short = json!({ "cam_R_m2c": &R[..8], "cam_t_m2c": [1.0, 2.0, 3.0], "obj_id": 5 });
    assert_eq!(
        gt_error(json!({ "3": [ok, ok, short] })),
        "scene_gt.json: image 3, object 2: cam_R_m2c has 8 numbers, expected 9"
    );
    let no_t = json!({ "cam_R_m2c": R, "obj_id": 5 });
    assert_eq!(
        gt_error(json!({ "3": [no_t] })),
        "scene_gt.json: image 3, object 0: missing key cam_t_m2c"
    );
    let text = json!({ "cam_R_m2c": R, "cam_t_m2c": [1.0, "x", 3.0], "obj_id": 5 });
    assert_eq!(
        gt_error(json!({ "4": [text] })),
        "scene_gt.json: image 4, object 0: cam_t_m2c[1] is a string, expected a number"
    );
    let scaled =
        json!({ "cam_R_m2c": R.map(|x| 2.0 * x), "cam_t_m2c": [1.0, 2.0, 3.0], "obj_id": 5 });
    let e = gt_error(json!({ "3": [scaled] }));
    assert!(
        e.starts_with(
            "scene_gt.json: image 3, object 0: cam_R_m2c/cam_t_m2c: rotation is not orthonormal"
        ),
        "{e}"
    );
    assert_eq!(
        gt_error(json!({ "9": [ok] })),
        "scene_gt.json: image 9: has ground truth but no camera in scene_camera.json"
    );
    assert_eq!(
        gt_error(json!({ "x": [ok] })),
        "scene_gt.json: top level: key \"x\" is not an image id"
    );
}

#[test]
fn scene_gt_keeps_rotation_and_attaches_info() {
    // LM-O image 3, object 8 (det 1.0029): accepted and kept as given.
    let r8 = [
        0.4322479,
        0.90168944,
        -0.04564078,
        0.78623622,
        -0.40077365,
        -0.47233169,
        -0.44376608,
        0.16802271,
        -0.88134225,
    ];
    let gt =
        json!({ "3": [{ "cam_R_m2c": r8, "cam_t_m2c": [102.1, -88.9, 1033.7], "obj_id": 8 }] });
    let info = json!({ "3": [{ "bbox_obj": [342, 126, 79, 116], "bbox_visib": [342, 126, 79, 116], "px_count_all": 5255,
        "px_count_valid": 5180, "px_count_visib": 5107, "visib_fract": 0.971836346336822 }] });
    let infos = parse_scene_gt_info(Path::new("i.json"), &info).unwrap();
    let mut images = cameras();
    parse_scene_gt(
        Path::new("g.json"),
        &gt,
        &mut images,
        Some(&infos),
        Path::new("i.json"),
    )
    .unwrap();
    let o = &images[&3].objects[0];
    assert_eq!(o.obj_id, 8);
    assert!((o.camera_from_model.rotation.determinant() - 1.0029).abs() < 5e-4);
    assert_eq!(o.camera_from_model.to_row_major().0[1], 0.90168944);
    let i = o.info.as_ref().unwrap();
    assert_eq!((i.bbox_obj, i.px_count_visib), ([342, 126, 79, 116], 5107));
    assert!(images[&4].objects.is_empty());
    assert_eq!(images[&4].depth_scale, 0.1);
    // Info list of another length is an error naming scene_gt_info.json.
    let two = json!({ "3": [{ "cam_R_m2c": r8, "cam_t_m2c": [0, 0, 1], "obj_id": 8 }, { "cam_R_m2c": R, "cam_t_m2c": [0, 0, 1], "obj_id": 1 }] });
    let e = parse_scene_gt(
        Path::new("g.json"),
        &two,
        &mut cameras(),
        Some(&infos),
        Path::new("i.json"),
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "i.json: image 3: has 1 objects but scene_gt.json has 2"
    );
}

#[test]
fn camera_and_models_info_errors() {
    let mut kt = K;
    kt.swap(2, 6);
    kt.swap(5, 7);
    let e = parse_scene_camera(
        Path::new("c.json"),
        &json!({ "3": { "cam_K": kt, "depth_scale": 1.0 } }),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("c.json: image 3: cam_K: K[6] = 325.2611, expected 0"),
        "{e}"
    );
    let e = parse_scene_camera(Path::new("c.json"), &json!({ "3": { "cam_K": K } })).unwrap_err();
    assert_eq!(e.to_string(), "c.json: image 3: missing key depth_scale");
    let info = json!({
        "10": { "diameter": 164.628, "min_x": -75.0, "min_y": -53.5, "min_z": -34.6, "size_x": 150.2, "size_y": 107.1, "size_z": 69.2,
                "symmetries_discrete": [[-0.999964, -0.00333777, -0.0077452, 0.232611, 0.00321462, -0.999869, 0.0158593, 0.694388,
                                         -0.00779712, 0.0158338, 0.999844, -0.0792063, 0, 0, 0, 1]] },
        "2": { "diameter": 10.0, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1, "size_z": 1,
               "symmetries_continuous": [{ "axis": [0, 0, 1], "offset": [0, 0, 0] }] }
    });
    let m = parse_models_info(Path::new("models_info.json"), &info).unwrap();
    let s = &m[&10].symmetries_discrete[0];
    assert!((s.translation - glam::Vec3::new(0.232611, 0.694388, -0.0792063)).length() < 1e-6);
    assert!(
        (s.rotation.x_axis.x + 0.999964).abs() < 1e-6
            && (s.rotation.x_axis.y - 0.00321462).abs() < 1e-7
            && (s.rotation.y_axis.x + 0.00333777).abs() < 1e-7
    );
    assert_eq!(
        m[&2].symmetries_continuous,
        vec![ContinuousSymmetry {
            axis: glam::Vec3::Z,
            offset: glam::Vec3::ZERO
        }]
    );
    let bad = json!({ "1": { "diameter": 1, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1 } });
    let e = parse_models_info(Path::new("models_info.json"), &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "models_info.json: object 1: missing key size_z"
    );
    let bad = json!({ "2": { "diameter": 1, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1, "size_z": 1,
        "symmetries_continuous": [{ "axis": [0, 1] , "offset": [0, 0, 0] }] } });
    let e = parse_models_info(Path::new("models_info.json"), &bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "models_info.json: object 2: symmetries_continuous[0].axis has 2 numbers, expected 3"
    );
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn reads_the_lmo_sample() {
    let ds = BopDataset::new(crate::io::test_support::data_dir().join("bop_lmo_sample"));
    let scene = ds.scene(2).unwrap();
    assert_eq!(scene.images.len(), 200);
    let im = scene.image(3).unwrap();
    assert_eq!(
        im.camera,
        crate::camera::Intrinsics::new(572.4114, 573.57043, 325.2611, 242.04899)
    );
    assert_eq!(im.depth_scale, 1.0);
    let ids: Vec<u32> = im.objects.iter().map(|o| o.obj_id).collect();
    assert_eq!(ids, vec![1, 5, 6, 8, 9, 10, 11, 12]);
    let o5 = &im.objects[1];
    assert!(
        (o5.camera_from_model.translation - glam::Vec3::new(134.36598, 45.772873, 964.7839))
            .length()
            < 1e-3
    );
    assert!((o5.info.as_ref().unwrap().visib_fract - 0.96189374).abs() < 1e-6);
    let info = ds.models_info().unwrap();
    assert_eq!(info.len(), 8);
    assert!((info[&8].diameter - 261.472).abs() < 1e-3 && info[&8].symmetries_discrete.is_empty());
    assert_eq!(info[&11].symmetries_discrete.len(), 1);
    let depth = scene.load_depth(3).unwrap();
    assert_eq!((depth.width, depth.height), (640, 480));
    assert!(ds.model_path(5).ends_with("models/obj_000005.ply"));
    assert!(
        scene
            .mask_visib_path(3, 2)
            .ends_with("test/000002/mask_visib/000003_000002.png")
    );
    // No mask_visib in the sample: the mask is estimated, and matches BOP's pixel count.
    let mesh = ds.load_model(5).unwrap();
    let (mask, source) = scene.visible_mask(3, 1, &depth, &mesh).unwrap();
    assert_eq!(source, MaskSource::Estimated);
    let n = mask.count() as f32;
    assert!(
        (n - 4165.0).abs() / 4165.0 < 0.02,
        "{n} visible pixels vs BOP's 4165"
    );
    // Missing things are named.
    let e = scene.load_depth(8).unwrap_err().to_string();
    assert!(e.contains("depth/000008.png"), "{e}");
    assert_eq!(
        scene.image(5).unwrap_err().to_string(),
        format!(
            "{}: has no entry for image 5",
            scene.dir.join("scene_camera.json").display()
        )
    );
    let e = ds.scene(7).unwrap_err().to_string();
    assert!(
        e.starts_with("cannot read ") && e.contains("000007/scene_camera.json"),
        "{e}"
    );
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn a_model_in_another_unit_than_the_dataset_is_refused() {
    let ds = BopDataset::new(crate::io::test_support::data_dir().join("bop_lmo_sample"));
    let mut mesh = ds.load_model(5).unwrap();
    // The can in metres: its mask rendered at the (mm) ground truth would be a few pixels,
    // and the error used to be "no depth reading under the object's visible mask".
    mesh.vertices.iter_mut().for_each(|v| *v *= 1e-3);
    let err = load_bop_target(&ds, 2, 3, 5, &mesh).unwrap_err();
    assert!(
        matches!(err, BopError::ModelUnit { obj_id: 5, ratio, .. } if (ratio - 1000.0).abs() < 20.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("BOP: mm"), "{err}");
    // The same model in mm loads.
    mesh.vertices.iter_mut().for_each(|v| *v *= 1e3);
    assert!(load_bop_target(&ds, 2, 3, 5, &mesh).unwrap().cloud.len() > 1000);
}
