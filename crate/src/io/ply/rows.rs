//! Row-level reading for [`super`]: the payload cursor, the row types handed to `ply-rs-bw`,
//! size bounds and error conversion.

use std::io::Cursor;

use glam::Vec3;
use ply_rs_bw::parser::{ParseError, Parser};
use ply_rs_bw::ply::{
    ElementDef, Property, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};

use crate::io::error::{Ctx, FormatError, FormatErrorKind as K, Location, show};

type NumberedLines<'a> = std::iter::Enumerate<std::slice::Split<'a, u8, fn(&u8) -> bool>>;

/// The payload reader: rows one at a time, with their location.
pub(super) struct Body<'a> {
    pub cx: Ctx<'a>,
    /// `None` for ASCII, `Some(big_endian)` for binary.
    pub binary: Option<bool>,
    pub cursor: Cursor<&'a [u8]>,
    pub lines: NumberedLines<'a>,
    pub first_line: usize,
}

impl Body<'_> {
    pub(super) fn rows<E: PropertyAccess>(
        &mut self,
        def: &ElementDef,
        mut each: impl FnMut(usize, E, &Location) -> Result<(), FormatError>,
    ) -> Result<(), FormatError> {
        let parser = Parser::<E>::new();
        for k in 0..def.count {
            let (row, loc) = match self.binary {
                Some(big) => {
                    let loc = Location::element(&def.name, k);
                    let at = self.cursor.position();
                    let row = if big {
                        parser.read_big_endian_element(&mut self.cursor, def)
                    } else {
                        parser.read_little_endian_element(&mut self.cursor, def)
                    };
                    (
                        row.map_err(|e| crate_err(&self.cx, e, loc.clone()).at_byte(at))?,
                        loc,
                    )
                }
                None => {
                    let (n, line) = loop {
                        let (n, raw) = self.lines.next().ok_or_else(|| {
                            let msg = format!(
                                "expected {} {k} of {}, found end of input",
                                def.name, def.count
                            );
                            self.cx
                                .err(Location::element(&def.name, k), K::UnexpectedEof, msg)
                        })?;
                        let loc = Location::Line(self.first_line + n);
                        let line = std::str::from_utf8(raw)
                            .map_err(|_| self.cx.expected(loc, "UTF-8 text", "invalid bytes"))?;
                        if !line.trim().is_empty() {
                            break (self.first_line + n, line);
                        }
                    };
                    let loc = Location::Line(n);
                    let row = parser.read_ascii_element(line, def).map_err(|e| {
                        // ply-rs's grammar has no nan/inf: name the value, not the grammar.
                        if let Some(v) = non_finite_token(line) {
                            let msg =
                                format!("expected finite values for {} {k}, found {v:?}", def.name);
                            return self.cx.err(loc.clone(), K::NonFinite, msg);
                        }
                        // ply-rs's own text is a dump of its grammar: say what the row
                        // should hold instead.
                        if e.to_string().contains("Couldn't parse element line") {
                            let msg = format!(
                                "{} {k}: expected {}; found {}",
                                def.name,
                                row_layout(def),
                                show(line.trim())
                            );
                            return self.cx.err(loc.clone(), K::Syntax, msg);
                        }
                        let mut err = crate_err(&self.cx, e, loc.clone());
                        err.message = format!("{} {k}: {}", def.name, err.message);
                        err
                    })?;
                    (row, loc)
                }
            };
            each(k, row, &loc)?;
        }
        Ok(())
    }
}

/// What an ASCII row of `def` holds, as the header declares it: "3 values, x (float), y
/// (float), z (float)"; a list property reads "vertex_indices (a uchar count, then that many
/// int)".
fn row_layout(def: &ElementDef) -> String {
    let scalar = |t: &ScalarType| format!("{t:?}").to_ascii_lowercase();
    let parts: Vec<String> = def
        .properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(t) => format!("{} ({})", p.name, scalar(t)),
            PropertyType::List(n, t) => format!(
                "{} (a {} count, then that many {})",
                p.name,
                scalar(n),
                scalar(t)
            ),
        })
        .collect();
    match parts.len() {
        1 => format!("1 value, {}", parts.join("")),
        n => format!("{n} values, {}", parts.join(", ")),
    }
}

/// The first token of an ASCII row that reads as a non-finite number (`nan`, `inf`, …).
fn non_finite_token(line: &str) -> Option<&str> {
    line.split_ascii_whitespace()
        .find(|t| t.parse::<f64>().is_ok_and(|v| !v.is_finite()))
}

pub(super) fn is_newline(b: &u8) -> bool {
    *b == b'\n'
}

trait AtByte {
    fn at_byte(self, at: u64) -> Self;
}

impl AtByte for FormatError {
    fn at_byte(mut self, at: u64) -> Self {
        self.message = format!("{} (row starts at payload byte {at})", self.message);
        self
    }
}

/// A header error; an unparsable line is reported as "expected a header line, found …".
pub(super) fn header_err(cx: &Ctx, e: ParseError, bytes: &[u8]) -> FormatError {
    let line = e
        .line()
        .filter(|_| e.to_string().contains("Couldn't parse line"));
    let text = line.and_then(|l| bytes.split(|&b| b == b'\n').nth(l.wrapping_sub(1)));
    match (line, text) {
        (Some(l), Some(t)) => cx.expected(
            Location::Line(l),
            "a PLY header line (format, comment, obj_info, element, property or end_header)",
            show(String::from_utf8_lossy(t).trim()),
        ),
        _ => crate_err(cx, e, Location::Header),
    }
}

pub(super) fn crate_err(cx: &Ctx, e: ParseError, fallback: Location) -> FormatError {
    let kind = if e.kind() == std::io::ErrorKind::UnexpectedEof {
        K::UnexpectedEof
    } else {
        K::Syntax
    };
    let location = e
        .line()
        .filter(|_| fallback == Location::Header)
        .map_or(fallback, Location::Line);
    let text = e.to_string();
    let text = e
        .line()
        .and_then(|l| text.strip_prefix(&format!("Line {l}: ")))
        .unwrap_or(&text);
    let mut message: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if let Some((cut, _)) = message.char_indices().nth(300) {
        message.truncate(cut);
        message.push('…');
    }
    cx.err(location, kind, message)
}

pub(super) fn scalar_bytes(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// A lower bound on the bytes one row of `def` takes (at least 1).
pub(super) fn min_row_bytes(def: &ElementDef, binary: bool) -> u64 {
    let n: u64 = def
        .properties
        .values()
        .map(|p| match (&p.data_type, binary) {
            (PropertyType::Scalar(t) | PropertyType::List(t, _), true) => scalar_bytes(t),
            (_, false) => 2, // one digit and a separator
        })
        .sum();
    n.max(1)
}

pub(super) fn to_vec3(
    v: [f64; 3],
    cx: &Ctx,
    loc: &Location,
    what: &str,
    k: usize,
) -> Result<Vec3, FormatError> {
    let p = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
    if p.is_finite() {
        Ok(p)
    } else {
        Err(cx.err(
            loc.clone(),
            K::NonFinite,
            format!("expected finite coordinates for {what} {k}, found {v:?}"),
        ))
    }
}

pub(super) fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v.into(),
        Property::UChar(v) => v.into(),
        Property::Short(v) => v.into(),
        Property::UShort(v) => v.into(),
        Property::Int(v) => v.into(),
        Property::UInt(v) => v.into(),
        Property::Float(v) => v.into(),
        Property::Double(v) => v,
        _ => return None,
    })
}

/// A row whose values are all dropped.
pub(super) struct Skip;
impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

#[derive(Default)]
pub(super) struct VertexRow {
    pub p: [f64; 3],
    pub n: [f64; 3],
}

impl PropertyAccess for VertexRow {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        let [x, y, z] = &mut self.p;
        let [nx, ny, nz] = &mut self.n;
        let slot = match name {
            "x" => x,
            "y" => y,
            "z" => z,
            "nx" => nx,
            "ny" => ny,
            "nz" => nz,
            _ => return PropertyAccessResult::Ignored,
        };
        scalar(&p).map_or(PropertyAccessResult::Ignored, |v| {
            *slot = v;
            PropertyAccessResult::Set
        })
    }
}

#[derive(Default)]
pub(super) struct FaceRow {
    pub idx: Vec<i64>,
}

impl PropertyAccess for FaceRow {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        self.idx = match p {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::Ignored, // float lists are rejected in the header check
        };
        PropertyAccessResult::Set
    }
}
