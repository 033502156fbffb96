//! Tests of back-projection, masks and erosion.

use super::*;

fn image(width: usize, height: usize, f: impl Fn(usize, usize) -> u16) -> DepthImage {
    let data = (0..width * height)
        .map(|i| f(i % width, i / width))
        .collect();
    DepthImage {
        width,
        height,
        data,
    }
}

fn mask_from(rows: &[&str]) -> Mask {
    let data = rows
        .iter()
        .flat_map(|r| r.chars().map(|c| c == '#'))
        .collect();
    Mask {
        width: rows[0].len(),
        height: rows.len(),
        data,
    }
}

#[test]
fn back_projects_known_pixels_and_skips_zero() {
    let k = Intrinsics::new(100.0, 200.0, 2.0, 1.0);
    // 4×3 image, depth 1000 everywhere except a hole at (3, 2).
    let d = image(4, 3, |u, v| if (u, v) == (3, 2) { 0 } else { 1000 });
    let opts = BackprojectOptions {
        depth_scale: 0.001,
        ..Default::default()
    };
    let b = depth_to_points_with_pixels(&d, &k, &opts).unwrap();
    assert_eq!(b.cloud.len(), 11);
    assert_eq!(b.pixels.len(), 11);
    assert!(!b.pixels.contains(&(3, 2)));
    // Pixel (0, 0): x = (0 − 2)/100 · 1 m, y = (0 − 1)/200 · 1 m.
    assert!((b.cloud.points[0] - Vec3::new(-0.02, -0.005, 1.0)).length() < 1e-6);
    let i = b.pixels.iter().position(|&p| p == (3, 1)).unwrap();
    assert!((b.cloud.points[i] - Vec3::new(0.01, 0.0, 1.0)).length() < 1e-6);
}

#[test]
fn mask_median_rejection_and_errors() {
    let k = Intrinsics::new(100.0, 100.0, 1.0, 1.0);
    // Row 0: 500, 510, 9000 (outlier); row 1 masked out.
    let d = image(3, 2, |u, v| [[500, 510, 9000], [7, 7, 7]][v][u]);
    let m = mask_from(&["###", "..."]);
    let mut opts = BackprojectOptions {
        mask: Some(&m),
        ..Default::default()
    };
    assert_eq!(depth_to_points(&d, &k, &opts).unwrap().len(), 3);
    opts.max_distance_from_median = Some(50.0);
    let b = depth_to_points_with_pixels(&d, &k, &opts).unwrap();
    assert_eq!(b.pixels, vec![(0, 0), (1, 0)]);
    assert_eq!(
        b.cloud.points.iter().map(|p| p.z).collect::<Vec<_>>(),
        vec![500.0, 510.0]
    );

    let small = Mask::filled(2, 2, true);
    let err = depth_to_points(
        &d,
        &k,
        &BackprojectOptions {
            mask: Some(&small),
            ..Default::default()
        },
    );
    assert_eq!(
        err,
        Err(DepthError::MaskSize {
            mask_width: 2,
            mask_height: 2,
            width: 3,
            height: 2
        })
    );
    assert!(err.unwrap_err().to_string().contains("2×2"));
    let bad = DepthImage {
        width: 3,
        height: 2,
        data: vec![1; 5],
    };
    assert_eq!(
        depth_to_points(&bad, &k, &BackprojectOptions::default()),
        Err(DepthError::DataLength {
            width: 3,
            height: 2,
            len: 5
        })
    );
    let zero = BackprojectOptions {
        depth_scale: 0.0,
        ..Default::default()
    };
    assert_eq!(
        depth_to_points(&d, &k, &zero),
        Err(DepthError::BadScale(0.0))
    );
}

#[test]
fn erosion_by_square() {
    let m = mask_from(&[
        "#######.", //
        "#######.", "#######.", "####.##.", "#######.",
    ]);
    let e = erode(&m, 1);
    let want = mask_from(&[
        "######..", // border pixels stay: outside counts as set
        "######..", "###.....", "###.....", "###.....",
    ]);
    assert_eq!(e, want);
    assert_eq!(erode(&m, 0), m);
    // Radius 2: columns 5–7 go, and columns 2–6 of rows 1–4 (the hole's 5×5).
    assert_eq!(erode(&m, 2).count(), 5 + 4 * 2);
    // Erosion inside back-projection: 1 px leaves only pixels not next to the hole.
    let d = image(8, 5, |_, _| 100);
    let k = Intrinsics::new(1.0, 1.0, 0.0, 0.0);
    let opts = BackprojectOptions {
        mask: Some(&m),
        erode_mask_px: 1,
        ..Default::default()
    };
    assert_eq!(depth_to_points(&d, &k, &opts).unwrap().len(), want.count());
}

#[test]
fn median_rank() {
    assert_eq!(median(vec![]), None);
    assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
    assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(3.0));
}

#[test]
fn sizes_whose_pixel_count_overflows_are_refused_not_wrapped() {
    // 2^32 × 2^32 pixels wraps to 0 in usize arithmetic on 32-bit (and 64-bit) targets.
    let side = 1usize << (usize::BITS / 2);
    let huge = DepthImage {
        width: side,
        height: side,
        data: vec![],
    };
    assert!(matches!(
        huge.check_len(),
        Err(DepthError::DataLength { len: 0, .. })
    ));
    assert!(
        huge.check_len()
            .unwrap_err()
            .to_string()
            .contains(&side.to_string())
    );
    // A mask of the same size with no data: erosion returns it unset, with its length, and
    // neither allocates the nominal size nor wraps the radius.
    let m = Mask {
        width: side,
        height: side,
        data: vec![true; 3],
    };
    let e = erode(&m, u32::MAX);
    assert_eq!(e.data, vec![false; 3]);
    // The largest radius on a real mask erodes everything but keeps the border rule.
    let ok = Mask::filled(4, 3, true);
    assert_eq!(erode(&ok, u32::MAX), ok);
}

#[test]
fn a_principal_point_outside_the_image_is_warned_of() {
    // LM-O's intrinsics (cx 325.3, cy 242.0) against a 64×48 image: the camera belongs to
    // a 640×480 image, and back-projecting with it would place every point wrongly — or the
    // image is a crop, so it is a warning, and the points are still made.
    let k = Intrinsics::new(572.4, 573.6, 325.3, 242.0);
    let w = principal_point_warning(&k, 64, 48).unwrap();
    assert!(w.contains("(325.3, 242)") && w.contains("64×48"), "{w}");
    assert_eq!(principal_point_warning(&k, 640, 480), None);
    // On the image's border it is inside.
    assert_eq!(
        principal_point_warning(&Intrinsics::new(1.0, 1.0, 64.0, 0.0), 64, 48),
        None
    );
    let d = image(64, 48, |_, _| 1000);
    assert_eq!(
        depth_to_points(&d, &k, &BackprojectOptions::default())
            .unwrap()
            .len(),
        64 * 48
    );
}
