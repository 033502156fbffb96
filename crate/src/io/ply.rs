//! PLY meshes and clouds (ASCII, binary little and big endian), through `ply-rs-bw`.
//!
//! The crate parses the header and each row; this module checks the header counts against the
//! input size first (the crate caps its pre-allocation, but would still loop over a huge count),
//! reads rows one at a time so errors carry a line or element index, and converts the rows:
//! `x y z` (any scalar type), optional `nx ny nz`, and faces from a `vertex_indices` or
//! `vertex_index` list of any integer type, fan-triangulated.

use std::io::Cursor;

use glam::Vec3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Encoding, Header, PropertyType, ScalarType};

use super::error::{Ctx, FormatError, FormatErrorKind as K, Location};
use super::text::fan;
use crate::cloud::PointCloud;
use crate::mesh::Mesh;

mod rows;
mod write;

use rows::{Body, FaceRow, Skip, VertexRow, header_err, is_newline, min_row_bytes, to_vec3};
pub use write::{write_cloud_ply_ascii, write_ply_ascii};

/// Parses a PLY mesh (vertices, normals if present, faces; a file without faces gives none).
pub fn read_ply_mesh(bytes: &[u8], name: &str) -> Result<Mesh, FormatError> {
    let (vertices, vertex_normals, triangles) = read_ply(bytes, name, true)?;
    Ok(Mesh {
        vertices,
        triangles,
        vertex_normals,
    })
}

/// Parses the vertices of a PLY file as a point cloud (normals if present; faces ignored).
pub fn read_ply_cloud(bytes: &[u8], name: &str) -> Result<PointCloud, FormatError> {
    let (points, normals, _) = read_ply(bytes, name, false)?;
    Ok(PointCloud { points, normals })
}

type Parts = (Vec<Vec3>, Option<Vec<Vec3>>, Vec<[u32; 3]>);

fn read_ply(bytes: &[u8], name: &str, want_faces: bool) -> Result<Parts, FormatError> {
    let cx = Ctx::new(name);
    let mut reader = Reader::new(Cursor::new(bytes));
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| header_err(&cx, e, bytes))?;
    let start = usize::try_from(reader.get_ref().position()).unwrap_or(bytes.len());
    let (head, payload) = bytes.split_at(start.min(bytes.len()));
    let binary = header.encoding != Encoding::Ascii;

    let (vdef, has_normals, fdef) = check_header(&header, &cx, want_faces, payload.len())?;
    let nv = vdef.count;
    let mut body = Body {
        cx,
        binary: (binary).then_some(header.encoding == Encoding::BinaryBigEndian),
        cursor: Cursor::new(payload),
        lines: payload.split(is_newline as fn(&u8) -> bool).enumerate(),
        first_line: 1 + head.iter().filter(|&&b| b == b'\n').count(),
    };
    let last_needed = header
        .elements
        .keys()
        .rposition(|k| k == "vertex" || (fdef.is_some() && k == "face"))
        .unwrap_or(0);
    let (mut points, mut normals) = (
        Vec::with_capacity(nv),
        Vec::with_capacity(if has_normals { nv } else { 0 }),
    );
    let mut triangles = Vec::new();
    let mut poly = Vec::new();
    for (i, def) in header.elements.values().enumerate().take(last_needed + 1) {
        match def.name.as_str() {
            "vertex" => body.rows(def, |k, row: VertexRow, loc| {
                let p = to_vec3(row.p, &cx, loc, "vertex", k)?;
                points.push(p);
                if has_normals {
                    normals.push(to_vec3(row.n, &cx, loc, "normal of vertex", k)?);
                }
                Ok(())
            })?,
            "face" if fdef.is_some() => body.rows(def, |k, row: FaceRow, loc| {
                poly.clear();
                for &i in &row.idx {
                    match u32::try_from(i) {
                        Ok(v) if (v as usize) < nv => poly.push(v),
                        _ => {
                            let msg = format!(
                                "face {k} refers to vertex {i}, but the file has {nv} vertices"
                            );
                            return Err(cx.err(loc.clone(), K::IndexOutOfRange, msg));
                        }
                    }
                }
                if poly.len() < 3 {
                    return Err(cx.expected(
                        loc.clone(),
                        format!("at least 3 vertex indices in face {k}"),
                        poly.len(),
                    ));
                }
                fan(&poly, &mut triangles);
                Ok(())
            })?,
            _ if i < last_needed => body.rows(def, |_, _: Skip, _| Ok(()))?,
            _ => {}
        }
    }
    Ok((points, has_normals.then_some(normals), triangles))
}

/// Checks the header: `x y z` vertices, optional `nx ny nz`, an integer face index list, and
/// element counts that `payload_len` bytes can hold. Returns the vertex element, whether it has
/// normals, and the face element (when faces are wanted).
fn check_header<'h>(
    header: &'h Header,
    cx: &Ctx,
    want_faces: bool,
    payload_len: usize,
) -> Result<(&'h ElementDef, bool, Option<&'h ElementDef>), FormatError> {
    let binary = header.encoding != Encoding::Ascii;
    let vdef = header
        .elements
        .get("vertex")
        .ok_or_else(|| cx.expected(Location::Header, "a 'vertex' element", "none"))?;
    for p in ["x", "y", "z"] {
        if !matches!(
            vdef.properties.get(p).map(|d| &d.data_type),
            Some(PropertyType::Scalar(_))
        ) {
            return Err(cx.expected(
                Location::Header,
                format!("a scalar vertex property '{p}'"),
                "none",
            ));
        }
    }
    let has_normals = ["nx", "ny", "nz"].iter().all(|p| {
        matches!(
            vdef.properties.get(*p).map(|d| &d.data_type),
            Some(PropertyType::Scalar(_))
        )
    });
    let fdef = header.elements.get("face").filter(|_| want_faces);
    if let Some(f) = fdef {
        let list = ["vertex_indices", "vertex_index"]
            .iter()
            .find_map(|p| f.properties.get(*p));
        match list.map(|d| &d.data_type) {
            Some(PropertyType::List(_, ScalarType::Float | ScalarType::Double)) => {
                return Err(cx.expected(
                    Location::Header,
                    "an integer list of face vertex indices",
                    "a float list",
                ));
            }
            Some(PropertyType::List(..)) => {}
            _ => {
                return Err(cx.expected(
                    Location::Header,
                    "a face list property 'vertex_indices'",
                    "none",
                ));
            }
        }
    }

    // Every row needs at least a few bytes: reject counts the input cannot hold before reading.
    let mut needed: u64 = 0;
    for def in header.elements.values() {
        let row = min_row_bytes(def, binary);
        needed = (def.count as u64)
            .checked_mul(row)
            .and_then(|b| b.checked_add(needed))
            .unwrap_or(u64::MAX);
        if needed > payload_len as u64 {
            return Err(cx.err(
                Location::Header,
                K::CountTooLarge,
                format!(
                    "element '{}' declares {} entries of at least {row} bytes each, but only {} bytes follow the header",
                    def.name,
                    def.count,
                    payload_len
                ),
            ));
        }
    }
    if u32::try_from(vdef.count).is_err() {
        return Err(cx.err(
            Location::Header,
            K::CountTooLarge,
            format!("{} vertices exceed u32 indices", vdef.count),
        ));
    }

    Ok((vdef, has_normals, fdef))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::FormatErrorKind;

    const HEAD: &str = "ply\nformat ascii 1.0\ncomment c\nelement vertex 4\nproperty float x\nproperty float y\nproperty double z\n";

    fn err(bytes: &[u8]) -> FormatError {
        read_ply_mesh(bytes, "t.ply").expect_err("input must be rejected")
    }

    fn ascii(body: &str) -> Vec<u8> {
        format!("{HEAD}element face 1\nproperty list uchar int vertex_indices\nend_header\n{body}")
            .into_bytes()
    }

    const SQUARE: &str = "0 0 0\n1 0 0\n1 1 0\n0 1 0.5\n";

    #[test]
    fn reads_ascii_with_normals_colour_and_quads() {
        let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                    property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n\
                    element face 1\nproperty list uchar uint vertex_index\nproperty int flags\nend_header\n\
                    0 0 0 0 0 1 255\n1 0 0 0 0 1 0 \n0 1 0 0 1 0 7\n3 0 1 2 9\n";
        let m = read_ply_mesh(text.as_bytes(), "t").unwrap();
        assert_eq!(m.vertices, vec![Vec3::ZERO, Vec3::X, Vec3::Y]);
        assert_eq!(m.vertex_normals, Some(vec![Vec3::Z, Vec3::Z, Vec3::Y]));
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        let m = read_ply_mesh(&ascii(&format!("{SQUARE}4 0 1 2 3\n")), "t").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.vertices[3], Vec3::new(0.0, 1.0, 0.5));
        let c = read_ply_cloud(&ascii(&format!("{SQUARE}4 0 1 2 9\n")), "t").unwrap();
        assert_eq!((c.len(), c.normals), (4, None), "cloud ignores faces");
    }

    fn binary(big: bool) -> Vec<u8> {
        let enc = if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = format!(
            "ply\nformat {enc} 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n\
             element face 1\nproperty list uchar ushort vertex_indices\nend_header\n"
        )
        .into_bytes();
        for v in [0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0] {
            b.extend(if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }
        b.push(3);
        for i in [0u16, 1, 2] {
            b.extend(if big {
                i.to_be_bytes()
            } else {
                i.to_le_bytes()
            });
        }
        b
    }

    #[test]
    fn reads_binary_both_endians() {
        for big in [false, true] {
            let m = read_ply_mesh(&binary(big), "t").unwrap();
            assert_eq!(
                m.vertices,
                vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, 2.0, 0.0)]
            );
            assert_eq!(m.triangles, vec![[0, 1, 2]]);
        }
        let mut b = binary(false);
        b.pop();
        let e = err(&b);
        assert_eq!(
            (e.kind, e.location),
            (FormatErrorKind::UnexpectedEof, Location::element("face", 0))
        );
        let b = binary(false);
        let body = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let e = err(&b[..body + 20]);
        assert_eq!(e.kind, FormatErrorKind::CountTooLarge, "{e}");
    }

    #[test]
    fn rejects_huge_counts_before_reading() {
        let text = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n\
                    property float z\nend_header\n\0\0\0\0";
        let e = err(text.as_bytes());
        assert_eq!(
            (e.kind, e.location.clone()),
            (FormatErrorKind::CountTooLarge, Location::Header)
        );
        assert!(
            e.message.contains("4000000000") && e.message.contains("'vertex'"),
            "{e}"
        );
        let text = format!(
            "{HEAD}element face 9\nproperty list uchar int vertex_indices\nend_header\n{SQUARE}3 0 1 2\n"
        );
        let e = err(text.as_bytes());
        assert_eq!(
            e.kind,
            FormatErrorKind::CountTooLarge,
            "9 faces in 8 bytes: {e}"
        );
    }

    #[test]
    fn rejects_broken_inputs_with_locations() {
        assert_eq!(err(b"").kind, FormatErrorKind::UnexpectedEof);
        assert_eq!(
            err(b"ply\nformat ascii 1.0\nelement vertex 1\n").kind,
            FormatErrorKind::UnexpectedEof
        );
        let e = err(b"ply\nformat ascii 1.0\nelemnt vertex 1\nend_header\n");
        assert_eq!(
            (e.kind, e.location.clone()),
            (FormatErrorKind::Syntax, Location::Line(3))
        );
        assert!(e.message.contains("found \"elemnt vertex 1\""), "{e}");
        let e = err(&ascii("0 0 0\n1 0 0\n1 x 0\n0 1 0\n3 0 1 2\n"));
        assert_eq!(
            (e.kind, e.location.clone()),
            (FormatErrorKind::Syntax, Location::Line(13)),
            "{e}"
        );
        let e = err(&ascii(&format!("{SQUARE}3 0 1 4\n")));
        assert_eq!(
            (e.kind, e.location.clone()),
            (FormatErrorKind::IndexOutOfRange, Location::Line(15))
        );
        assert!(e.message.contains("face 0 refers to vertex 4"), "{e}");
        assert_eq!(
            err(&ascii(&format!("{SQUARE}3 0 1 -1\n"))).kind,
            FormatErrorKind::IndexOutOfRange
        );
        assert_eq!(
            err(&ascii(&format!("{SQUARE}2 0 1\n"))).kind,
            FormatErrorKind::Syntax
        );
        assert_eq!(
            err(&ascii("0 0 0\n1 0 0\n1 0 0\n0 1 1e300\n3 0 1 2\n")).kind,
            FormatErrorKind::NonFinite
        );
        // nan / inf in ASCII (sensor exports write them): named as such, with the line,
        // as in binary files, not as ply-rs's grammar error ("expected one of …").
        for bad in ["nan", "inf", "-inf", "NaN"] {
            let e = err(&ascii(&format!(
                "0 0 0\n1 0 0\n1 {bad} 0\n0 1 1\n3 0 1 2\n"
            )));
            assert_eq!(
                (e.kind, e.location.clone()),
                (FormatErrorKind::NonFinite, Location::Line(13)),
                "{bad}: {e}"
            );
            assert!(e.message.contains(&format!("found \"{bad}\"")), "{e}");
        }
        // A row that is not numbers: what the header says the row holds, and the row, rather
        // than ply-rs's grammar dump.
        let e = err(&ascii("0 0 0\n1 0 zz\n1 1 0\n0 1 1\n3 0 1 2\n"));
        assert_eq!(
            (e.kind, e.location.clone()),
            (FormatErrorKind::Syntax, Location::Line(12))
        );
        assert!(
            e.message.contains(
                "vertex 1: expected 3 values, x (float), y (float), z (double); found \"1 0 zz\""
            ),
            "{e}"
        );
        assert!(!e.message.contains("expected one of"), "{e}");
        let e = err(&ascii(&format!("{SQUARE}3 0 one 2\n")));
        assert!(
            e.message.contains(
                "face 0: expected 1 value, vertex_indices (a uchar count, then that many int)"
            ),
            "{e}"
        );
        let e = err(&ascii("0 0 0\n1 0 0\n"));
        assert!(
            matches!(
                e.kind,
                FormatErrorKind::CountTooLarge | FormatErrorKind::UnexpectedEof
            ),
            "{e}"
        );
        let mut bad = ascii(&format!("{SQUARE}3 0 1 2\n"));
        bad[70] = 0xff;
        assert_eq!(err(&bad).kind, FormatErrorKind::Syntax);
        let e = err(
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
        );
        assert!(e.message.contains("'z'"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n\
                      element face 0\nproperty list uchar float vertex_indices\nend_header\n");
        assert!(e.message.contains("float list"), "{e}");
    }

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn real_bop_ycb_and_open3d_files() {
        use crate::io::test_support::{data_dir, data_file};
        let m = read_ply_mesh(
            &std::fs::read(data_file("bop_lmo_sample/models/obj_000005.ply")).unwrap(),
            "obj5",
        )
        .unwrap();
        assert_eq!((m.vertices.len(), m.triangles.len()), (22831, 45666));
        m.validate().unwrap();
        let normals = m
            .vertex_normals
            .as_ref()
            .expect("obj_000005 has vertex normals");
        assert!(normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-3));
        // models_info.json: min_x -50.3958, size_x 100.792, size_y 181.796, size_z 193.734.
        let (lo, hi) = m.bounds().unwrap();
        let size = hi - lo;
        assert!(
            (lo.x + 50.3958).abs() < 0.01 && (size.x - 100.792).abs() < 0.01,
            "{lo} {size}"
        );
        assert!(
            (size.y - 181.796).abs() < 0.01 && (size.z - 193.734).abs() < 0.01,
            "{size}"
        );
        let e = read_ply_mesh(
            &std::fs::read(data_file("bop_lmo_sample/models_eval/obj_000005.ply")).unwrap(),
            "e",
        )
        .unwrap();
        assert_eq!((e.vertices.len(), e.triangles.len()), (9342, 18688));
        let (elo, ehi) = e.bounds().unwrap();
        assert!((elo - lo).abs().max_element() < 2.0 && (ehi - hi).abs().max_element() < 2.0);
        let mut files: Vec<_> = std::fs::read_dir(data_dir().join("meshes/ycb_google16k"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.push(data_file("open3d_testdata/bathtub_0154.ply"));
        files.retain(|p| p.extension().is_some_and(|x| x == "ply"));
        assert!(files.len() > 10);
        for p in &files {
            let m = read_ply_mesh(&std::fs::read(p).unwrap(), &p.display().to_string()).unwrap();
            assert!(!m.triangles.is_empty(), "{}", p.display());
            m.validate().unwrap();
        }
        let c = read_ply_cloud(
            &std::fs::read(data_file("bop_lmo_sample/models/obj_000005.ply")).unwrap(),
            "c",
        )
        .unwrap();
        assert_eq!(c.points, m.vertices);
    }
}
