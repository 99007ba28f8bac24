//! Reading point clouds: text clouds (`.xyz`, `.txt`: `x y z` per line, extra columns
//! ignored) and PLY (Turk 1994, "The PLY polygon file format"), ASCII and binary of
//! either byte order.
//!
//! Both readers keep the coordinates in `f64` (surveyed scans carry georeferenced
//! coordinates of six or seven digits before the point, which `f32` would round to
//! centimetres) and check the point budget as they go, so a cloud over it is refused
//! before it is held.

use crate::error::ScanError;

/// The raw coordinates of a cloud, as the file gives them (no placement).
pub type RawPoints = Vec<[f64; 3]>;

/// Reads a cloud from its bytes: PLY when they start with the `ply` magic line, a text
/// cloud otherwise. At most `max_points` points are accepted.
pub fn read_cloud(bytes: &[u8], max_points: usize) -> Result<RawPoints, ScanError> {
    let points = if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
        read_ply(bytes, max_points)?
    } else {
        read_xyz(bytes, max_points)?
    };
    if points.is_empty() {
        return Err(ScanError::Empty);
    }
    Ok(points)
}

/// Reads a text cloud: one point per line, its first three numbers `x y z`, separated
/// by spaces, tabs, commas or semicolons; further columns (intensity, colour, normals)
/// are ignored. Blank lines and lines starting with `#` or `//` are skipped, and so is a
/// first line that is not numbers (a column header such as `X Y Z`).
pub fn read_xyz(bytes: &[u8], max_points: usize) -> Result<RawPoints, ScanError> {
    let mut points = Vec::new();
    let mut first_content = true;
    for (index, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = index + 1;
        let text = std::str::from_utf8(raw).map_err(|_| ScanError::Line {
            line: line_no,
            message: "not text (is this a binary file?)".into(),
        })?;
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') || text.starts_with("//") {
            continue;
        }
        let mut fields =
            text.split(|c: char| c.is_whitespace() || c == ',' || c == ';').filter(|f| !f.is_empty());
        let mut xyz = [0.0f64; 3];
        let mut parsed = 0;
        for slot in &mut xyz {
            match fields.next().map(str::parse::<f64>) {
                Some(Ok(v)) => {
                    *slot = v;
                    parsed += 1;
                }
                _ => break,
            }
        }
        let header = std::mem::replace(&mut first_content, false);
        if parsed < 3 {
            if header {
                // A column header.
                continue;
            }
            return Err(ScanError::Line {
                line: line_no,
                message: format!("expected three numbers x y z, found `{}`", clip(text)),
            });
        }
        if !xyz.iter().all(|v| v.is_finite()) {
            return Err(ScanError::NonFinite { point: points.len() });
        }
        if points.len() >= max_points {
            return Err(ScanError::TooManyPoints { count: points.len() + 1, limit: max_points });
        }
        points.push(xyz);
    }
    Ok(points)
}

/// At most 40 characters of `text`, for a message.
fn clip(text: &str) -> String {
    let mut s: String = text.chars().take(40).collect();
    if text.chars().count() > 40 {
        s.push('…');
    }
    s
}

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// The value of the `size()` bytes in `b`.
    fn read(self, b: &[u8], big: bool) -> f64 {
        let mut a = [0u8; 8];
        let n = self.size();
        a[..n].copy_from_slice(&b[..n]);
        if big {
            a[..n].reverse();
        }
        match self {
            Self::I8 => f64::from(a[0] as i8),
            Self::U8 => f64::from(a[0]),
            Self::I16 => f64::from(i16::from_le_bytes([a[0], a[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([a[0], a[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::F64 => f64::from_le_bytes(a),
        }
    }
}

/// A PLY property: a scalar, or a list with its count type and item type.
#[derive(Clone, Debug)]
struct Property {
    name: String,
    count: Option<Scalar>,
    item: Scalar,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// Reads a PLY cloud: the `x`, `y` and `z` properties of its `vertex` element, whatever
/// their scalar types and wherever they sit among the vertex's other properties; the
/// elements before the vertices (rare) are skipped, those after (faces) ignored.
pub fn read_ply(bytes: &[u8], max_points: usize) -> Result<RawPoints, ScanError> {
    let header_err = |m: &str| ScanError::PlyHeader(m.to_owned());
    // The header is text up to `end_header`.
    let end = find(bytes, b"end_header").ok_or_else(|| header_err("no `end_header` line"))?;
    let mut body = end + b"end_header".len();
    // The line break after end_header.
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) == Some(&b'\n') {
        body += 1;
    }
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| header_err("the header is not text"))?;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in header.lines().skip(1) {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] => {}
            ["comment" | "obj_info", ..] => {}
            ["format", kind, _version] => {
                encoding = Some(match *kind {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    other => return Err(header_err(&format!("unknown format `{other}`"))),
                });
            }
            ["element", name, count] => {
                let count =
                    count.parse().map_err(|_| header_err(&format!("element {name}: bad count `{count}`")))?;
                elements.push(Element { name: (*name).to_owned(), count, properties: Vec::new() });
            }
            ["property", "list", count, item, name] => {
                let e = elements.last_mut().ok_or_else(|| header_err("a property before any element"))?;
                let count =
                    Scalar::parse(count).ok_or_else(|| header_err(&format!("unknown type `{count}`")))?;
                let item =
                    Scalar::parse(item).ok_or_else(|| header_err(&format!("unknown type `{item}`")))?;
                e.properties.push(Property { name: (*name).to_owned(), count: Some(count), item });
            }
            ["property", ty, name] => {
                let e = elements.last_mut().ok_or_else(|| header_err("a property before any element"))?;
                let item = Scalar::parse(ty).ok_or_else(|| header_err(&format!("unknown type `{ty}`")))?;
                e.properties.push(Property { name: (*name).to_owned(), count: None, item });
            }
            _ => return Err(header_err(&format!("cannot read the line `{}`", clip(line)))),
        }
    }
    let encoding = encoding.ok_or_else(|| header_err("no `format` line"))?;
    let vi =
        elements.iter().position(|e| e.name == "vertex").ok_or_else(|| header_err("no `vertex` element"))?;
    let vertex = &elements[vi];
    let axis = |n: &str| {
        vertex
            .properties
            .iter()
            .position(|p| p.name == n && p.count.is_none())
            .ok_or_else(|| header_err(&format!("the vertex element has no scalar property `{n}`")))
    };
    let xyz = [axis("x")?, axis("y")?, axis("z")?];
    if vertex.count > max_points {
        return Err(ScanError::TooManyPoints { count: vertex.count, limit: max_points });
    }
    let data = &bytes[body..];
    let mut points = Vec::with_capacity(vertex.count);
    match encoding {
        Encoding::Ascii => {
            let text = String::from_utf8_lossy(data);
            let mut tokens = text.split_whitespace();
            let mut next = |what: &str| -> Result<f64, ScanError> {
                let t =
                    tokens.next().ok_or_else(|| ScanError::Truncated(format!("it ends in the {what}")))?;
                t.parse::<f64>()
                    .map_err(|_| ScanError::PlyHeader(format!("`{}` in the {what} is not a number", clip(t))))
            };
            for e in &elements[..vi] {
                for _ in 0..e.count {
                    for p in &e.properties {
                        let n = match p.count {
                            Some(_) => next(&e.name)?,
                            None => 0.0,
                        };
                        let items = if p.count.is_some() { list_len(n)? } else { 1 };
                        for _ in 0..items {
                            next(&e.name)?;
                        }
                    }
                }
            }
            let mut values = vec![0.0f64; vertex.properties.len()];
            for _ in 0..vertex.count {
                for (k, p) in vertex.properties.iter().enumerate() {
                    if p.count.is_some() {
                        let n = list_len(next("vertices")?)?;
                        for _ in 0..n {
                            next("vertices")?;
                        }
                    } else {
                        values[k] = next("vertices")?;
                    }
                }
                push_point(&mut points, [values[xyz[0]], values[xyz[1]], values[xyz[2]]])?;
            }
        }
        Encoding::Little | Encoding::Big => {
            let big = encoding == Encoding::Big;
            let mut at = 0usize;
            let take = |at: &mut usize, s: Scalar, what: &str| -> Result<f64, ScanError> {
                let b = data
                    .get(*at..*at + s.size())
                    .ok_or_else(|| ScanError::Truncated(format!("it ends in the {what}")))?;
                *at += s.size();
                Ok(s.read(b, big))
            };
            for e in &elements[..vi] {
                for _ in 0..e.count {
                    for p in &e.properties {
                        match p.count {
                            Some(c) => {
                                let n = list_len(take(&mut at, c, &e.name)?)?;
                                at = at.saturating_add(n.saturating_mul(p.item.size()));
                            }
                            None => at += p.item.size(),
                        }
                        if at > data.len() {
                            return Err(ScanError::Truncated(format!("it ends in the {}", e.name)));
                        }
                    }
                }
            }
            // A vertex without lists has a fixed stride: check the whole body at once.
            let fixed = vertex.properties.iter().all(|p| p.count.is_none());
            if fixed {
                let stride: usize = vertex.properties.iter().map(|p| p.item.size()).sum();
                let need = stride.saturating_mul(vertex.count);
                if data.len().saturating_sub(at) < need {
                    return Err(ScanError::Truncated(format!(
                        "the header announces {} vertices of {stride} bytes, the body holds {}",
                        vertex.count,
                        data.len().saturating_sub(at) / stride.max(1)
                    )));
                }
            }
            let mut values = vec![0.0f64; vertex.properties.len()];
            for _ in 0..vertex.count {
                for (k, p) in vertex.properties.iter().enumerate() {
                    match p.count {
                        Some(c) => {
                            let n = list_len(take(&mut at, c, "vertices")?)?;
                            at = at.saturating_add(n.saturating_mul(p.item.size()));
                        }
                        None => values[k] = take(&mut at, p.item, "vertices")?,
                    }
                }
                push_point(&mut points, [values[xyz[0]], values[xyz[1]], values[xyz[2]]])?;
            }
        }
    }
    Ok(points)
}

/// A list's length read as a number: a whole, non-negative count.
fn list_len(n: f64) -> Result<usize, ScanError> {
    if n.is_finite() && n >= 0.0 && n.fract() == 0.0 && n < 1e9 {
        Ok(n as usize)
    } else {
        Err(ScanError::PlyHeader(format!("a list length of {n}")))
    }
}

fn push_point(points: &mut RawPoints, p: [f64; 3]) -> Result<(), ScanError> {
    if !p.iter().all(|v| v.is_finite()) {
        return Err(ScanError::NonFinite { point: points.len() });
    }
    points.push(p);
    Ok(())
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    // The header is short: search only its first 64 KiB.
    let hay = &hay[..hay.len().min(1 << 16)];
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Writes `points` as a binary little-endian PLY of `float` coordinates (for tests,
/// benchmarks and the synthetic scans).
pub fn write_ply_binary(points: &[[f32; 3]]) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment treesketch\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        points.len()
    )
    .into_bytes();
    out.reserve(points.len() * 12);
    for p in points {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn text_clouds_with_headers_comments_and_extra_columns() {
        let text = b"X Y Z intensity\n# a comment\n1 2 3 40\n\n4.5,5,6,1,2,3\n-7;8e-1;9\r\n";
        let p = read_cloud(text, 10).unwrap();
        assert_eq!(p, vec![[1.0, 2.0, 3.0], [4.5, 5.0, 6.0], [-7.0, 0.8, 9.0]]);
    }

    #[test]
    fn text_cloud_errors_name_the_line() {
        assert_eq!(read_cloud(b"", 10), Err(ScanError::Empty));
        assert_eq!(read_cloud(b"# only a comment\n\n", 10), Err(ScanError::Empty));
        let e = read_cloud(b"1 2 3\n4 5\n", 10).unwrap_err();
        assert_eq!(
            e,
            ScanError::Line { line: 2, message: "expected three numbers x y z, found `4 5`".into() }
        );
        assert_eq!(read_cloud(b"1 2 3\nnan 1 2\n", 10), Err(ScanError::NonFinite { point: 1 }));
        assert_eq!(read_cloud(b"1 2 3\n1 inf 2\n", 10), Err(ScanError::NonFinite { point: 1 }));
        assert_eq!(read_cloud(b"1 2 1e999\n", 10), Err(ScanError::NonFinite { point: 0 }));
        let junk = [0xffu8, 0xfe, 0x00, 0x12, b'\n', 0x80, 0x81];
        assert!(matches!(read_cloud(&junk, 10), Err(ScanError::Line { line: 1, .. })));
        assert_eq!(
            read_cloud(b"1 2 3\n4 5 6\n7 8 9\n", 2),
            Err(ScanError::TooManyPoints { count: 3, limit: 2 })
        );
    }

    fn ascii_ply(body: &str, vertices: usize) -> Vec<u8> {
        format!(
            "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex {vertices}\nproperty uchar red\nproperty double z\nproperty float y\nproperty float x\nproperty list uchar int extra\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{body}"
        )
        .into_bytes()
    }

    #[test]
    fn ascii_ply_reads_the_named_properties() {
        let ply = ascii_ply("255 3 2 1 2 7 7\n0 6 5 4 0\n3 0 1 2\n", 2);
        assert_eq!(read_cloud(&ply, 10).unwrap(), vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        let e = read_cloud(&ascii_ply("255 3 2 1 0\n", 2), 10).unwrap_err();
        assert!(matches!(e, ScanError::Truncated(_)), "{e}");
        assert_eq!(
            read_cloud(&ascii_ply("", 2000), 1000),
            Err(ScanError::TooManyPoints { count: 2000, limit: 1000 })
        );
    }

    #[test]
    fn binary_ply_of_both_byte_orders() {
        let pts = [[1.0f32, -2.0, 3.5], [4.0, 5.25, -6.0]];
        let le = write_ply_binary(&pts);
        let read = read_cloud(&le, 10).unwrap();
        assert_eq!(read, vec![[1.0, -2.0, 3.5], [4.0, 5.25, -6.0]]);
        // Big-endian doubles after a skipped element with a list, with an extra property.
        let mut be = b"ply\nformat binary_big_endian 1.0\nelement camera 1\nproperty list uchar short k\nelement vertex 2\nproperty double x\nproperty short w\nproperty double y\nproperty double z\nend_header\n".to_vec();
        be.extend_from_slice(&[2, 0, 1, 0, 2]);
        for p in pts {
            be.extend_from_slice(&f64::from(p[0]).to_be_bytes());
            be.extend_from_slice(&7i16.to_be_bytes());
            be.extend_from_slice(&f64::from(p[1]).to_be_bytes());
            be.extend_from_slice(&f64::from(p[2]).to_be_bytes());
        }
        assert_eq!(read_cloud(&be, 10).unwrap(), read);
        // Truncated: the last byte missing.
        let e = read_cloud(&le[..le.len() - 1], 10).unwrap_err();
        assert!(matches!(e, ScanError::Truncated(_)), "{e}");
        assert!(e.to_string().contains("announces 2 vertices"), "{e}");
    }

    #[test]
    fn ply_header_errors() {
        let e = |s: &str| read_cloud(s.as_bytes(), 10).unwrap_err().to_string();
        assert_eq!(e("ply\nformat ascii 1.0\nelement vertex 1\n"), "PLY header: no `end_header` line");
        assert!(e("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n")
            .contains("no scalar property `z`"));
        assert!(e("ply\nformat bogus 1.0\nend_header\n").contains("unknown format"));
        assert!(e("ply\nelement vertex 1\nproperty float x\nend_header\n").contains("no `format` line"));
        assert!(
            e("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n")
                .contains("unknown type")
        );
        assert!(e("ply\nformat ascii 1.0\nelement vertex x\nend_header\n").contains("bad count"));
        let nan = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 nan 2\n";
        assert_eq!(read_cloud(nan.as_bytes(), 10), Err(ScanError::NonFinite { point: 0 }));
    }
}
