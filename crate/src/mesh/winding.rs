//! Outward face orientation of meshes whose winding is inconsistent (ModelNet's CAD exports
//! mix clockwise and counter-clockwise faces: `airplane_0003.off` has 23,477 faces one way
//! and 21,103 the other). A face's normal comes from its winding, and surface samples take
//! it as theirs, so FPFH (FGR, RANSAC, TEASER++) and PPF saw half the model inside out.
//!
//! 1. Vertices are welded by position (exports repeat a vertex per face), and two faces
//!    sharing an edge of exactly two faces are neighbours.
//! 2. Each connected part is made consistent by a breadth-first walk: neighbours that run
//!    through their shared edge in the same direction disagree, and the neighbour flips.
//! 3. Each part is then turned outward: its signed volume (about its own centroid) is made
//!    positive. For a closed part this is exact; an open one gets the side most of it faces,
//!    and a flat one (no volume to speak of: [`MIN_VOLUME_RATIO`]) keeps its winding.
//!
//! A mesh that is consistent and outward already (every LM-O model) gets no flip.

use std::collections::{HashMap, VecDeque};

use glam::Vec3;

use super::Mesh;

/// Per triangle, whether its winding must be reversed for a consistent, outward surface
/// (see the module docs). Triangles with an index out of range or two welded corners in
/// common are left as they are.
pub fn outward_flips(mesh: &Mesh) -> Vec<bool> {
    let faces = welded_faces(mesh);
    let neighbours = face_neighbours(&faces);
    let mut flip = vec![false; faces.len()];
    let mut part = vec![usize::MAX; faces.len()];
    let mut parts = 0;
    for seed in 0..faces.len() {
        if part[seed] != usize::MAX || faces[seed].is_none() {
            continue;
        }
        part[seed] = parts;
        let mut queue = VecDeque::from([seed]);
        while let Some(f) = queue.pop_front() {
            for &(g, same_direction) in neighbours[f].iter().filter(|n| n.0 != NONE) {
                let g = g as usize;
                if part[g] == usize::MAX {
                    part[g] = parts;
                    flip[g] = flip[f] ^ same_direction;
                    queue.push_back(g);
                }
            }
        }
        parts += 1;
    }
    let inward = inward_parts(mesh, &faces, &flip, &part, parts);
    flip.iter()
        .zip(&part)
        .map(|(&f, &p)| f ^ (p != usize::MAX && inward[p]))
        .collect()
}

/// The faces' corners as welded vertex ids (one id per distinct position); `None` for a
/// face with an index out of range or a repeated corner (no edge structure).
fn welded_faces(mesh: &Mesh) -> Vec<Option<[u32; 3]>> {
    let mut id_of: HashMap<[u32; 3], u32> = HashMap::with_capacity(mesh.vertices.len());
    let welded: Vec<u32> = mesh
        .vertices
        .iter()
        .map(|v| {
            // + 0.0 folds −0.0 into 0.0, so the two weld.
            let key = (*v + Vec3::ZERO).to_array().map(f32::to_bits);
            let next = id_of.len() as u32;
            *id_of.entry(key).or_insert(next)
        })
        .collect();
    mesh.triangles
        .iter()
        .map(|t| {
            let c = t.map(|i| welded.get(i as usize).copied());
            let [a, b, c] = [c[0]?, c[1]?, c[2]?];
            (a != b && b != c && a != c).then_some([a, b, c])
        })
        .collect()
}

/// No neighbour in a slot of [`face_neighbours`].
const NONE: u32 = u32::MAX;

/// For each face, its (at most three) neighbours across an edge that exactly two faces
/// share, and whether the two run through that edge in the same direction (then their
/// windings disagree); empty slots hold [`NONE`]. 16 bytes per edge and 24 per face, so a
/// 4M-face mesh needs ~290 MB at the peak.
fn face_neighbours(faces: &[Option<[u32; 3]>]) -> Vec<[(u32, bool); 3]> {
    // (edge as low << 32 | high, face, whether the face runs low → high).
    let mut edges: Vec<(u64, u32, bool)> = Vec::with_capacity(faces.len() * 3);
    for (f, corners) in faces.iter().enumerate() {
        let Some(c) = corners else { continue };
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
            edges.push((key, f as u32, a < b));
        }
    }
    edges.sort_unstable_by_key(|e| (e.0, e.1));
    let mut neighbours = vec![[(NONE, false); 3]; faces.len()];
    let mut link = |f: u32, g: u32, same: bool| {
        if let Some(slot) = neighbours[f as usize].iter_mut().find(|s| s.0 == NONE) {
            *slot = (g, same);
        }
    };
    for group in edges.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, f, df), (_, g, dg)] = group {
            link(*f, *g, df == dg);
            link(*g, *f, df == dg);
        }
    }
    neighbours
}

/// A part is turned outward only when its signed volume is at least this share of the sum of
/// its faces' unsigned contributions: a flat part (a panel, a lone triangle, whose volume
/// about its own centroid is 0 but for rounding) keeps the winding it came with. A closed
/// part's share is of order 1 (a cube's is 1), a thin airplane's well above this.
pub const MIN_VOLUME_RATIO: f64 = 1e-3;

/// Per part, whether its signed volume, with the walk's flips, is clearly negative (it faces
/// in; see [`MIN_VOLUME_RATIO`]).
fn inward_parts(
    mesh: &Mesh,
    faces: &[Option<[u32; 3]>],
    flip: &[bool],
    part: &[usize],
    parts: usize,
) -> Vec<bool> {
    let corners = |f: usize| mesh.triangles[f].map(|i| mesh.vertices[i as usize].as_dvec3());
    let valid = || (0..faces.len()).filter(|&f| faces[f].is_some());
    let mut sum = vec![glam::DVec3::ZERO; parts];
    let mut count = vec![0usize; parts];
    for f in valid() {
        for c in corners(f) {
            sum[part[f]] += c;
            count[part[f]] += 1;
        }
    }
    let (mut volume, mut magnitude) = (vec![0.0f64; parts], vec![0.0f64; parts]);
    for f in valid() {
        let p = part[f];
        let centre = sum[p] / count[p].max(1) as f64;
        let [a, b, c] = corners(f).map(|v| v - centre);
        let v = a.dot(b.cross(c)) / 6.0;
        volume[p] += if flip[f] { -v } else { v };
        magnitude[p] += v.abs();
    }
    volume
        .iter()
        .zip(&magnitude)
        .map(|(&v, &m)| v < -MIN_VOLUME_RATIO * m)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flipped(mesh: &Mesh, which: impl Fn(usize) -> bool) -> Mesh {
        let triangles = mesh
            .triangles
            .iter()
            .enumerate()
            .map(|(i, t)| if which(i) { [t[0], t[2], t[1]] } else { *t })
            .collect();
        Mesh::new(mesh.vertices.clone(), triangles).unwrap()
    }

    /// The outward normal of every face after `flips`, by its winding.
    fn outward_after(mesh: &Mesh, flips: &[bool]) -> bool {
        let centre = mesh.vertices.iter().copied().sum::<Vec3>() / mesh.vertices.len() as f32;
        (0..mesh.triangles.len()).all(|t| {
            let [a, b, c] = mesh.triangle(t);
            let n = (b - a).cross(c - a) * if flips[t] { -1.0 } else { 1.0 };
            n.dot((a + b + c) / 3.0 - centre) > 0.0
        })
    }

    #[test]
    fn a_consistent_outward_mesh_gets_no_flip() {
        let cube = Mesh::cuboid(Vec3::new(1.0, 2.0, 3.0));
        assert!(outward_after(&cube, &vec![false; cube.triangles.len()]));
        assert!(outward_flips(&cube).iter().all(|f| !f));
    }

    #[test]
    fn mixed_and_inside_out_windings_come_out_outward() {
        let cube = Mesh::cuboid(Vec3::new(1.0, 2.0, 3.0));
        let mixed = flipped(&cube, |t| t % 3 == 0);
        assert!(outward_after(&mixed, &outward_flips(&mixed)));
        let inside_out = flipped(&cube, |_| true);
        let flips = outward_flips(&inside_out);
        assert!(flips.iter().all(|&f| f));
        assert!(outward_after(&inside_out, &flips));
    }

    #[test]
    fn unwelded_faces_are_welded_by_position() {
        // Every face with its own three vertices (an STL-like soup), every other one reversed.
        let cube = Mesh::cuboid(Vec3::ONE);
        let vertices: Vec<Vec3> = (0..cube.triangles.len())
            .flat_map(|t| cube.triangle(t))
            .collect();
        let triangles = (0..cube.triangles.len() as u32)
            .map(|t| {
                let b = 3 * t;
                if t % 2 == 0 {
                    [b, b + 1, b + 2]
                } else {
                    [b, b + 2, b + 1]
                }
            })
            .collect();
        let soup = Mesh::new(vertices, triangles).unwrap();
        assert!(outward_after(&soup, &outward_flips(&soup)));
    }

    #[test]
    fn flat_parts_keep_their_winding() {
        // Unwelded square panels (two triangles each), some wound one way, some the other:
        // each is flat, so none has an inside; none is flipped (rounding used to decide).
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for k in 0..20u32 {
            let o = Vec3::new(k as f32 * 3.1, 0.7 * k as f32, -1.3);
            let b = vertices.len() as u32;
            vertices.extend([o, o + Vec3::X, o + Vec3::X + Vec3::Y, o + Vec3::Y]);
            if k % 2 == 0 {
                triangles.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
            } else {
                triangles.extend([[b, b + 2, b + 1], [b, b + 3, b + 2]]);
            }
        }
        let panels = Mesh::new(vertices, triangles).unwrap();
        assert!(outward_flips(&panels).iter().all(|f| !f));
    }

    #[test]
    fn broken_faces_are_left_alone() {
        let mut cube = Mesh::cuboid(Vec3::ONE);
        cube.triangles.push([0, 0, 1]);
        cube.triangles.push([0, 1, 999]);
        let flips = outward_flips(&cube);
        assert_eq!(flips.len(), cube.triangles.len());
        assert!(flips.iter().all(|f| !f));
    }
}
