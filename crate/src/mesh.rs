//! Triangle meshes.

use glam::Vec3;

use crate::cloud::{self, PointCloud};
use crate::transform::RigidTransform;

pub mod winding;

/// An indexed triangle mesh. Triangles index into `vertices`; `vertex_normals`, when
/// present, has one entry per vertex.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub vertex_normals: Option<Vec<Vec3>>,
}

/// A mesh that breaks the indexing invariant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error(
        "triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices"
    )]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertex_count: usize,
    },
    #[error("mesh has {normals} vertex normals for {vertices} vertices")]
    NormalCount { normals: usize, vertices: usize },
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
}

impl Mesh {
    /// Builds a mesh and checks its invariants.
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        let mesh = Self {
            vertices,
            triangles,
            vertex_normals: None,
        };
        mesh.validate()?;
        Ok(mesh)
    }

    /// Checks that every index is in range, normals match vertices and coordinates are finite.
    pub fn validate(&self) -> Result<(), MeshError> {
        let n = self.vertices.len();
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange {
                    triangle: t,
                    index,
                    vertex_count: n,
                });
            }
        }
        if let Some(normals) = &self.vertex_normals {
            if normals.len() != n {
                return Err(MeshError::NormalCount {
                    normals: normals.len(),
                    vertices: n,
                });
            }
        }
        if let Some(index) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(MeshError::NonFinite { index });
        }
        Ok(())
    }

    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }

    /// Area of triangle `t`.
    pub fn triangle_area(&self, t: usize) -> f32 {
        let [a, b, c] = self.triangle(t);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total surface area.
    pub fn surface_area(&self) -> f32 {
        (0..self.triangles.len())
            .map(|t| self.triangle_area(t))
            .sum()
    }

    /// Axis-aligned bounds of the vertices; `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        cloud::bounds(&self.vertices)
    }

    /// The vertices as a point cloud (with the vertex normals, if any).
    pub fn vertex_cloud(&self) -> PointCloud {
        PointCloud {
            points: self.vertices.clone(),
            normals: self.vertex_normals.clone(),
        }
    }

    /// This mesh moved by `b_from_a`.
    pub fn transformed(&self, b_from_a: &RigidTransform) -> Mesh {
        Mesh {
            vertices: self
                .vertices
                .iter()
                .map(|&p| b_from_a.apply_point(p))
                .collect(),
            triangles: self.triangles.clone(),
            vertex_normals: self
                .vertex_normals
                .as_ref()
                .map(|n| n.iter().map(|&v| b_from_a.apply_vector(v)).collect()),
        }
    }

    /// An axis-aligned box centred at the origin with the given full side lengths,
    /// 12 outward-facing (counter-clockwise seen from outside) triangles.
    pub fn cuboid(size: Vec3) -> Mesh {
        let h = size * 0.5;
        let vertices = (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                )
            })
            .collect();
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3], // -z
            [4, 5, 6],
            [5, 7, 6], // +z
            [0, 1, 4],
            [1, 5, 4], // -y
            [2, 6, 3],
            [3, 6, 7], // +y
            [0, 4, 2],
            [2, 4, 6], // -x
            [1, 3, 5],
            [3, 7, 5], // +x
        ];
        Mesh {
            vertices,
            triangles,
            vertex_normals: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_area_and_outward_winding() {
        let m = Mesh::cuboid(Vec3::new(1.0, 2.0, 3.0));
        m.validate().unwrap();
        assert!((m.surface_area() - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-5);
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.triangle(t);
            let n = (b - a).cross(c - a);
            let centre = (a + b + c) / 3.0;
            assert!(n.dot(centre) > 0.0, "triangle {t} faces inward");
        }
    }

    #[test]
    fn invalid_index_is_reported() {
        let err = Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 3]]).unwrap_err();
        assert_eq!(
            err,
            MeshError::IndexOutOfRange {
                triangle: 0,
                index: 3,
                vertex_count: 3
            }
        );
    }
}
