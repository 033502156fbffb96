//! Procedural shape families (boxes, cylinders, cones, tori, superquadrics, extrusions,
//! solids of revolution, unions), so that training never runs out of mesh variety.
//!
//! Each family has a parameter struct with [`Default`], a `random(rng)` constructor and a
//! `mesh(&self, resolution)` method that returns a closed, consistently outward-wound
//! (counter-clockwise seen from outside) triangle mesh without degenerate triangles or
//! non-finite coordinates; a [`ShapeFamily::Union`] mesh is a concatenation of such closed
//! pieces. Parameters out of range are clamped, never a panic. `resolution` is the number of
//! segments around a full turn (clamped to [`MIN_RESOLUTION`]..=[`MAX_RESOLUTION`]); at
//! [`DEFAULT_RESOLUTION`] the meshes have about 400–5,000 triangles.
//!
//! [`generate`] draws a family's parameters, applies a random non-uniform scale and
//! centres the result: the usual entry point. Everything is deterministic for a given RNG
//! state (use `rand_pcg::Pcg64Mcg::seed_from_u64`), with no threads and no files, so it
//! works the same in WebAssembly (bit-for-bit up to the platform's `sin`/`cos`/`powf`).
//!
//! ```
//! use rand::SeedableRng;
//! use realreg::synth::shapes::{ShapeFamily, generate};
//! let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
//! for family in ShapeFamily::ALL {
//!     let mesh = generate(family, &mut rng);
//!     assert!(mesh.validate().is_ok() && !mesh.triangles.is_empty());
//! }
//! ```

mod builder;
pub mod cone;
pub mod cuboid;
pub mod cylinder;
pub mod extrusion;
pub mod revolution;
pub mod superquadric;
pub mod torus;
pub mod union;

#[cfg(test)]
mod tests;

use glam::Vec3;
use rand::Rng;

pub use cone::ConeParams;
pub use cuboid::CuboidParams;
pub use cylinder::CylinderParams;
pub use extrusion::{ExtrusionParams, Profile};
pub use revolution::{RevolutionEnds, RevolutionParams};
pub use superquadric::SuperquadricParams;
pub use torus::TorusParams;
pub use union::{Part, PlacedPart, UnionParams};

use crate::mesh::Mesh;

/// Segments around a full turn used by [`generate`].
pub const DEFAULT_RESOLUTION: usize = 48;
/// The smallest resolution; smaller values are raised to it.
pub const MIN_RESOLUTION: usize = 8;
/// The largest resolution; larger values are lowered to it.
pub const MAX_RESOLUTION: usize = 512;

/// The smallest per-axis scale [`generate`] applies, as a fraction of the largest.
pub const MIN_AXIS_SCALE: f32 = 0.4;

/// A procedural shape family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ShapeFamily {
    /// Boxes ([`CuboidParams`]).
    Cuboid,
    /// Capped cylinders ([`CylinderParams`]).
    Cylinder,
    /// Capped cones and frusta ([`ConeParams`]).
    Cone,
    /// Ring tori ([`TorusParams`]).
    Torus,
    /// Superellipsoids ([`SuperquadricParams`]).
    Superquadric,
    /// Extruded star-shaped profiles ([`ExtrusionParams`]).
    Extrusion,
    /// Solids of revolution of random profiles ([`RevolutionParams`]).
    Revolution,
    /// Unions of 2–4 of the others ([`UnionParams`]).
    Union,
}

/// A family name that is not one of [`ShapeFamily::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown shape family {given:?}; expected one of: {}", ShapeFamily::NAMES.join(", "))]
pub struct UnknownFamily {
    /// The name that was given.
    pub given: String,
}

impl ShapeFamily {
    /// Every family.
    pub const ALL: [ShapeFamily; 8] = [
        ShapeFamily::Cuboid,
        ShapeFamily::Cylinder,
        ShapeFamily::Cone,
        ShapeFamily::Torus,
        ShapeFamily::Superquadric,
        ShapeFamily::Extrusion,
        ShapeFamily::Revolution,
        ShapeFamily::Union,
    ];

    /// The single closed primitives (every family but [`ShapeFamily::Union`]).
    pub const PRIMITIVES: [ShapeFamily; 7] = [
        ShapeFamily::Cuboid,
        ShapeFamily::Cylinder,
        ShapeFamily::Cone,
        ShapeFamily::Torus,
        ShapeFamily::Superquadric,
        ShapeFamily::Extrusion,
        ShapeFamily::Revolution,
    ];

    /// The lower-case names, in the order of [`ShapeFamily::ALL`].
    pub const NAMES: [&'static str; 8] = [
        "cuboid",
        "cylinder",
        "cone",
        "torus",
        "superquadric",
        "extrusion",
        "revolution",
        "union",
    ];

    /// The lower-case name (`"cuboid"`, `"torus"`, …), as accepted by [`str::parse`].
    pub fn name(self) -> &'static str {
        match self {
            ShapeFamily::Cuboid => "cuboid",
            ShapeFamily::Cylinder => "cylinder",
            ShapeFamily::Cone => "cone",
            ShapeFamily::Torus => "torus",
            ShapeFamily::Superquadric => "superquadric",
            ShapeFamily::Extrusion => "extrusion",
            ShapeFamily::Revolution => "revolution",
            ShapeFamily::Union => "union",
        }
    }

    /// A family drawn uniformly from [`ShapeFamily::ALL`].
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let i = rng.random_range(0..Self::ALL.len());
        Self::ALL.get(i).copied().unwrap_or(ShapeFamily::Cuboid)
    }
}

impl std::fmt::Display for ShapeFamily {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ShapeFamily {
    type Err = UnknownFamily;
    /// Parses a name of [`ShapeFamily::NAMES`] (case-insensitive; `"box"`, `"sphere"`-like
    /// aliases are not accepted).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|f| f.name() == lower)
            .ok_or_else(|| UnknownFamily {
                given: s.to_owned(),
            })
    }
}

/// The parameters of any family.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeParams {
    /// A box.
    Cuboid(CuboidParams),
    /// A capped cylinder.
    Cylinder(CylinderParams),
    /// A capped cone or frustum.
    Cone(ConeParams),
    /// A ring torus.
    Torus(TorusParams),
    /// A superellipsoid.
    Superquadric(SuperquadricParams),
    /// An extruded profile.
    Extrusion(ExtrusionParams),
    /// A solid of revolution.
    Revolution(RevolutionParams),
    /// A union of primitives.
    Union(UnionParams),
}

impl ShapeParams {
    /// Random parameters of `family` (its `random` constructor).
    pub fn random<R: Rng + ?Sized>(family: ShapeFamily, rng: &mut R) -> Self {
        match family {
            ShapeFamily::Cuboid => Self::Cuboid(CuboidParams::random(rng)),
            ShapeFamily::Cylinder => Self::Cylinder(CylinderParams::random(rng)),
            ShapeFamily::Cone => Self::Cone(ConeParams::random(rng)),
            ShapeFamily::Torus => Self::Torus(TorusParams::random(rng)),
            ShapeFamily::Superquadric => Self::Superquadric(SuperquadricParams::random(rng)),
            ShapeFamily::Extrusion => Self::Extrusion(ExtrusionParams::random(rng)),
            ShapeFamily::Revolution => Self::Revolution(RevolutionParams::random(rng)),
            ShapeFamily::Union => Self::Union(UnionParams::random(rng)),
        }
    }

    /// The default parameters of `family`.
    pub fn default_for(family: ShapeFamily) -> Self {
        match family {
            ShapeFamily::Cuboid => Self::Cuboid(CuboidParams::default()),
            ShapeFamily::Cylinder => Self::Cylinder(CylinderParams::default()),
            ShapeFamily::Cone => Self::Cone(ConeParams::default()),
            ShapeFamily::Torus => Self::Torus(TorusParams::default()),
            ShapeFamily::Superquadric => Self::Superquadric(SuperquadricParams::default()),
            ShapeFamily::Extrusion => Self::Extrusion(ExtrusionParams::default()),
            ShapeFamily::Revolution => Self::Revolution(RevolutionParams::default()),
            ShapeFamily::Union => Self::Union(UnionParams::default()),
        }
    }

    /// The family these parameters belong to.
    pub fn family(&self) -> ShapeFamily {
        match self {
            Self::Cuboid(_) => ShapeFamily::Cuboid,
            Self::Cylinder(_) => ShapeFamily::Cylinder,
            Self::Cone(_) => ShapeFamily::Cone,
            Self::Torus(_) => ShapeFamily::Torus,
            Self::Superquadric(_) => ShapeFamily::Superquadric,
            Self::Extrusion(_) => ShapeFamily::Extrusion,
            Self::Revolution(_) => ShapeFamily::Revolution,
            Self::Union(_) => ShapeFamily::Union,
        }
    }

    /// The family's mesh at `resolution` (in the family's own frame, not normalised).
    pub fn mesh(&self, resolution: usize) -> Mesh {
        match self {
            Self::Cuboid(p) => p.mesh(resolution),
            Self::Cylinder(p) => p.mesh(resolution),
            Self::Cone(p) => p.mesh(resolution),
            Self::Torus(p) => p.mesh(resolution),
            Self::Superquadric(p) => p.mesh(resolution),
            Self::Extrusion(p) => p.mesh(resolution),
            Self::Revolution(p) => p.mesh(resolution),
            Self::Union(p) => p.mesh(resolution),
        }
    }

    /// A point strictly inside the solid, in the family's own frame: the origin for every
    /// family except the torus, where it is a point on the tube's centre line (a union puts
    /// its first part's interior point at the origin).
    pub fn interior_point(&self) -> Vec3 {
        match self {
            Self::Torus(t) => Vec3::new(t.sanitised().0, 0.0, 0.0),
            _ => Vec3::ZERO,
        }
    }
}

/// Random parameters of `family` meshed at [`DEFAULT_RESOLUTION`], scaled per axis by
/// factors in `[MIN_AXIS_SCALE, 1]` of the largest (a random axis gets 1), centred on the
/// origin and sized so that the longest side of its bounding box is 1 (the mesh fits in
/// `[-0.5, 0.5]³`).
pub fn generate<R: Rng + ?Sized>(family: ShapeFamily, rng: &mut R) -> Mesh {
    generate_at(family, DEFAULT_RESOLUTION, rng)
}

/// [`generate`] at a given resolution.
pub fn generate_at<R: Rng + ?Sized>(family: ShapeFamily, resolution: usize, rng: &mut R) -> Mesh {
    let params = ShapeParams::random(family, rng);
    let mut scale = [
        1.0,
        rng.random_range(MIN_AXIS_SCALE..=1.0),
        rng.random_range(MIN_AXIS_SCALE..=1.0),
    ];
    let full = rng.random_range(0..3);
    scale.swap(0, full);
    normalised(&params.mesh(resolution), Vec3::from_array(scale))
}

/// `mesh` scaled per axis by `scale`, then centred (bounding box) and sized to a longest
/// side of 1. Scale factors are taken by absolute value (at least 1e-6; non-finite ones
/// become 1), so the winding stays outward.
pub fn normalised(mesh: &Mesh, scale: Vec3) -> Mesh {
    let fix = |s: f32| {
        if s.is_finite() {
            s.abs().max(1e-6)
        } else {
            1.0
        }
    };
    let scale = Vec3::new(fix(scale.x), fix(scale.y), fix(scale.z));
    let scaled: Vec<Vec3> = mesh.vertices.iter().map(|&p| p * scale).collect();
    let probe = Mesh {
        vertices: scaled,
        triangles: Vec::new(),
        vertex_normals: None,
    };
    let (centre, size) = fit_unit_box(&probe);
    Mesh {
        vertices: probe
            .vertices
            .iter()
            .map(|&p| (p - centre) / size)
            .collect(),
        triangles: mesh.triangles.clone(),
        vertex_normals: None,
    }
}

/// The centre of `mesh`'s bounding box and its longest side (at least 1e-12; 1 without
/// vertices).
pub(crate) fn fit_unit_box(mesh: &Mesh) -> (Vec3, f32) {
    match mesh.bounds() {
        Some((lo, hi)) => (0.5 * (lo + hi), (hi - lo).max_element().max(1e-12)),
        None => (Vec3::ZERO, 1.0),
    }
}
