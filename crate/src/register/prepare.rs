//! Preparation of a model / observation pair for [`super::register`]: one voxel size for
//! both clouds, normals where the method needs them, the stage distances.

use glam::Vec3;

use super::{Method, RegisterError, RegisterOptions};
use crate::cloud::PointCloud;
use crate::cloud::model_diameter;
use crate::prep::{
    PrepareConfig, PreparedPair, estimate_normals, orient_consistently, prepare_pair,
    voxel_downsample,
};

/// Voxel size as a fraction of the model diameter when none is given.
pub const VOXEL_FRACTION_OF_DIAMETER: f32 = 0.03;

/// The coarsest voxel accepted, as a fraction of the model's diameter: at a quarter of it a
/// model keeps a few dozen points at most, below what any method registers reliably.
pub const MAX_VOXEL_FRACTION_OF_DIAMETER: f32 = 0.25;
/// ICP (and refinement) correspondence distance in voxels when none is given.
pub const ICP_DISTANCE_VOXELS: f32 = 3.0;
/// Neighbours of the PCA normals.
pub const NORMAL_NEIGHBOURS: usize = 30;
/// A target whose bounding-box diagonal is more than this many times larger or smaller than
/// the model's diameter is refused as a unit mismatch (mm vs m is 1000×; a partial view of
/// the object, or a whole room around it, stays well within 100× either way).
pub const UNIT_MISMATCH_RATIO: f32 = 100.0;

/// The clouds a method runs on.
#[derive(Clone, Debug, PartialEq)]
pub struct Prepared {
    /// Voxel-downsampled model (model frame), with normals when the method needs them.
    pub model: PointCloud,
    /// Voxel-downsampled target (camera frame), with normals when the method needs them.
    pub target: PointCloud,
    pub voxel_size: f32,
    /// The ICP / refinement correspondence distance.
    pub icp_distance: f32,
    /// For a learned method: the network's input (guidelines 1 and 5: normalised, voxelised
    /// with one voxel, subsampled to the network's sizes) and the map of its poses back to
    /// the original units ([`prepare_for`]).
    pub net: Option<PreparedPair>,
    /// The further draws of the network input ([`PrepareConfig::draws`] − 1 of them, seeds
    /// [`PrepareConfig::draw_seed`]`(1..)`).
    pub net_draws: Vec<PreparedPair>,
}

/// Downsamples both clouds with one voxel size and adds the normals `opts.method` needs
/// (see the [`super`] docs for the defaults and orientations).
pub fn prepare(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
) -> Result<Prepared, RegisterError> {
    prepare_for(model, target, opts, None)
}

/// [`prepare`], and for a learned method (`opts.method` is `bpnet` or `dcp`) with the
/// network's input configuration `net`, also the network's pair ([`prepare_pair`]) in
/// [`Prepared::net`]: one preparation for every stage after it.
pub fn prepare_for(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
    net: Option<&PrepareConfig>,
) -> Result<Prepared, RegisterError> {
    let mut p = prepare_method_clouds(model, target, opts)?;
    if let (true, Some(cfg)) = (opts.method.is_learned(), net) {
        let draw = |d: usize| {
            let cfg = PrepareConfig {
                seed: cfg.draw_seed(d),
                ..*cfg
            };
            prepare_pair(model, target, &cfg).map_err(|e| net_prep_error(opts.method, e))
        };
        p.net = Some(draw(0)?);
        p.net_draws = (1..cfg.draws.max(1)).map(draw).collect::<Result<_, _>>()?;
    }
    Ok(p)
}

#[cfg(feature = "net")]
fn net_prep_error(method: Method, e: crate::prep::PrepError) -> RegisterError {
    RegisterError::Net {
        method,
        source: e.into(),
    }
}

#[cfg(not(feature = "net"))]
fn net_prep_error(_: Method, e: crate::prep::PrepError) -> RegisterError {
    RegisterError::Prep {
        what: "network input",
        source: e,
    }
}

fn prepare_method_clouds(
    model: &PointCloud,
    target: &PointCloud,
    opts: &RegisterOptions,
) -> Result<Prepared, RegisterError> {
    for (cloud, what) in [(model, "model"), (target, "target")] {
        if cloud.is_empty() {
            return Err(RegisterError::Empty { what, when: "" });
        }
    }
    if let Some(value) = opts.iterations
        && !(1..=opts.method.max_iterations()).contains(&value)
    {
        return Err(RegisterError::IterationsOutOfRange {
            method: opts.method,
            value,
            max: opts.method.max_iterations(),
        });
    }
    for (cloud, what) in [(model, "model"), (target, "target")] {
        check_coordinates(cloud, what)?;
    }
    let diameter = approximate_diameter(model)?;
    check_units(diameter, target)?;
    let voxel_size = match opts.voxel_size {
        Some(v) => v,
        None => VOXEL_FRACTION_OF_DIAMETER * diameter,
    };
    positive("voxel_size", voxel_size)?;
    if voxel_size > MAX_VOXEL_FRACTION_OF_DIAMETER * diameter {
        return Err(RegisterError::VoxelTooCoarse {
            voxel: voxel_size,
            diameter,
            max_fraction: MAX_VOXEL_FRACTION_OF_DIAMETER,
        });
    }
    if let Some(d) = opts.max_correspondence_distance {
        positive("max_correspondence_distance", d)?;
    }
    let icp_distance = opts
        .max_correspondence_distance
        .unwrap_or(ICP_DISTANCE_VOXELS * voxel_size);
    let prep = |what| move |source| RegisterError::Prep { what, source };
    let mut m = voxel_downsample(model, voxel_size).map_err(prep("model voxels"))?;
    let mut t = voxel_downsample(target, voxel_size).map_err(prep("target voxels"))?;
    for (cloud, what) in [(&m, "model"), (&t, "target")] {
        if cloud.len() < MIN_PREPARED_POINTS {
            return Err(RegisterError::TooFewPoints {
                what,
                points: cloud.len(),
                given: if what == "model" {
                    model.len()
                } else {
                    target.len()
                },
                voxel: voxel_size,
                min: MIN_PREPARED_POINTS,
            });
        }
    }
    let (model_normals, target_normals) = match opts.method {
        Method::IcpPlane => (false, true),
        Method::IcpMultistart => (true, false),
        Method::Fgr | Method::Ransac | Method::Teaser | Method::Ppf => (true, true),
        _ => (false, false),
    };
    let estimate_target = target_normals && t.normals.is_none();
    if estimate_target {
        t = target_normals_for(&t, opts.viewpoint).map_err(prep("target normals"))?;
    }
    // With no viewpoint the target's normals are PCA lines oriented along the surface; the
    // model's are made the same way, so thin parts (a wing, both sides in one voxel, whose
    // averaged face normals are either side's) are described alike in both clouds.
    let like_target = estimate_target && opts.viewpoint.eye().is_none();
    if model_normals && (m.normals.is_none() || like_target) {
        m = oriented_normals(&m, None).map_err(prep("model normals"))?;
    }
    Ok(Prepared {
        model: m,
        target: t,
        voxel_size,
        icp_distance,
        net: None,
        net_draws: Vec::new(),
    })
}

/// PCA normals of an observation without its own: toward the camera where the viewpoint is
/// known (a depth capture: the origin); else toward the frame's origin if the cloud looks
/// like a view from there (a camera-frame capture saved as a file), consistent along the
/// surface and outward per part otherwise ([`orient_consistently`]; toward the origin
/// regardless flipped half of a full scan).
fn target_normals_for(
    target: &PointCloud,
    viewpoint: crate::camera::Viewpoint,
) -> Result<PointCloud, crate::prep::PrepError> {
    match viewpoint.eye() {
        Some(eye) => estimate_normals(target, NORMAL_NEIGHBOURS, eye),
        None => oriented_normals(target, Some(Vec3::ZERO)),
    }
}

/// PCA normals toward `eye` for a cloud seen from it, else oriented consistently along the
/// surface and outward ([`orient_consistently`]).
fn oriented_normals(
    cloud: &PointCloud,
    eye: Option<Vec3>,
) -> Result<PointCloud, crate::prep::PrepError> {
    orient_consistently(
        &estimate_normals(cloud, NORMAL_NEIGHBOURS, Vec3::ZERO)?,
        crate::prep::orient::ORIENT_NEIGHBOURS,
        eye,
    )
}

/// The fewest points either cloud may have after the voxel grid: three determine a pose.
pub const MIN_PREPARED_POINTS: usize = 3;

/// The largest coordinate magnitude accepted (1e9: 1,000 km in mm).
pub const MAX_COORDINATE: f32 = 1e9;

/// [`RegisterError::CoordinateTooLarge`] for a coordinate beyond [`MAX_COORDINATE`] (NaN and
/// ∞ are the voxel grid's to name).
fn check_coordinates(cloud: &PointCloud, what: &'static str) -> Result<(), RegisterError> {
    let far = cloud
        .points
        .iter()
        .flat_map(|p| p.to_array())
        .find(|c| c.is_finite() && c.abs() > MAX_COORDINATE);
    match far {
        Some(value) => Err(RegisterError::CoordinateTooLarge {
            what,
            value,
            max: MAX_COORDINATE,
        }),
        None => Ok(()),
    }
}

/// [`RegisterError::UnitMismatch`] when the target's extent and the model's diameter are more
/// than [`UNIT_MISMATCH_RATIO`] apart (a target of one repeated point has no extent and passes).
/// The extent is the diagonal of the box holding the central 98 % of the target along each
/// axis ([`robust_extent`]), so a few stray points do not make a cloud "in another unit".
fn check_units(model_diameter: f32, target: &PointCloud) -> Result<(), RegisterError> {
    let extent = robust_extent(&target.points);
    if !(extent.is_finite() && extent > 0.0) {
        return Ok(());
    }
    let ratio = (extent / model_diameter).max(model_diameter / extent);
    if ratio > UNIT_MISMATCH_RATIO {
        return Err(RegisterError::UnitMismatch {
            model_diameter,
            target_extent: extent,
            ratio,
        });
    }
    Ok(())
}

/// Share of the points cut from each end of each axis by [`robust_extent`].
pub const EXTENT_TRIM: f32 = 0.01;

/// The diagonal of the box from the [`EXTENT_TRIM`] to the 1 − [`EXTENT_TRIM`] quantile of
/// the points along each axis (the bounding box below 100 points); 0 for no points.
pub fn robust_extent(points: &[Vec3]) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    let cut = (points.len() as f32 * EXTENT_TRIM) as usize;
    let (lo, hi) = (cut, points.len() - 1 - cut);
    let mut axis = vec![0.0f32; points.len()];
    let side = |axis: &mut Vec<f32>, a: usize| {
        axis.iter_mut()
            .zip(points)
            .for_each(|(v, p)| *v = p.to_array()[a]);
        let low = *axis.select_nth_unstable_by(lo, f32::total_cmp).1;
        let high = *axis.select_nth_unstable_by(hi, f32::total_cmp).1;
        high - low
    };
    let box_sides = Vec3::new(side(&mut axis, 0), side(&mut axis, 1), side(&mut axis, 2));
    box_sides.length()
}

fn positive(name: &'static str, value: f32) -> Result<(), RegisterError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(RegisterError::BadOption { name, value })
    }
}

/// The model's diameter, on a 1/100-of-the-bounding-box voxel grid above 5,000 points
/// (within ~2% of the exact value, and fast for dense surface samples).
fn approximate_diameter(model: &PointCloud) -> Result<f32, RegisterError> {
    let coarse;
    let points = if model.len() > 5_000 {
        let (lo, hi) = model.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        let cell = (hi - lo).length() / 100.0;
        positive("model extent", cell)?;
        coarse =
            voxel_downsample(&PointCloud::new(model.points.clone()), cell).map_err(|source| {
                RegisterError::Prep {
                    what: "model diameter",
                    source,
                }
            })?;
        &coarse.points
    } else {
        &model.points
    };
    let d = model_diameter(points);
    positive("model diameter", d)?;
    Ok(d)
}
