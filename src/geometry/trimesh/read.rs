//! Reading surface files: STL (ASCII and binary) with `stl_io`, legacy VTK
//! POLYDATA with `vtkio`, OBJ with `tobj`. The format is chosen by the
//! extension; an `.stl` is binary when its length matches the triangle
//! count in its header (some exporters start a binary header with `solid`),
//! ASCII otherwise.
//!
//! Hostile sizes are refused before anything is allocated for them: files
//! over [`MAX_FILE_BYTES`], binary STL headers whose count does not match
//! the file's length, and more than [`MAX_TRIANGLES`] triangles.

use std::path::Path;

use super::{Format, RawSurface, SurfaceError, TriMesh};

/// Largest surface file arthro reads (bytes).
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Most triangles arthro accepts in one surface.
pub const MAX_TRIANGLES: u64 = 10_000_000;

/// Read and parse the surface file at `path`; `file` is how messages name
/// it (the path as the user wrote it).
pub fn read_surface(path: &Path, file: &str) -> Result<RawSurface, SurfaceError> {
    let io = |e: std::io::Error| SurfaceError::Io {
        file: file.to_string(),
        message: e.to_string(),
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(SurfaceError::TooLarge {
            file: file.to_string(),
            bytes: meta.len(),
            limit: MAX_FILE_BYTES,
        });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    parse_surface(file, &bytes)
}

/// The format a file's extension names.
pub fn format_of(file: &str) -> Result<FileKind, SurfaceError> {
    let ext = Path::new(file)
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "stl" => Ok(FileKind::Stl),
        "vtk" => Ok(FileKind::Vtk),
        "obj" => Ok(FileKind::Obj),
        _ => Err(SurfaceError::UnknownFormat {
            file: file.to_string(),
            extension: if ext.is_empty() {
                "(none)".to_string()
            } else {
                format!(".{ext}")
            },
        }),
    }
}

/// The family of a surface file, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `.stl`, ASCII or binary.
    Stl,
    /// `.vtk`, legacy.
    Vtk,
    /// `.obj`.
    Obj,
}

/// Parse the bytes of a surface file named `file` (its extension picks
/// the format). Never panics; every failure is a [`SurfaceError`].
pub fn parse_surface(file: &str, bytes: &[u8]) -> Result<RawSurface, SurfaceError> {
    parse_surface_limited(file, bytes, MAX_TRIANGLES)
}

/// [`parse_surface`] accepting at most `limit` triangles.
pub fn parse_surface_limited(
    file: &str,
    bytes: &[u8],
    limit: u64,
) -> Result<RawSurface, SurfaceError> {
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(SurfaceError::TooLarge {
            file: file.to_string(),
            bytes: bytes.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    let s = match format_of(file)? {
        FileKind::Stl => parse_stl(file, bytes, limit)?,
        FileKind::Vtk => parse_vtk(file, bytes, limit)?,
        FileKind::Obj => parse_obj(file, bytes, limit)?,
    };
    if s.mesh.triangles.is_empty() {
        return Err(SurfaceError::Empty {
            file: file.to_string(),
        });
    }
    if let Some(v) = s
        .mesh
        .vertices
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(SurfaceError::NonFinite {
            file: file.to_string(),
            vertex: v + 1,
        });
    }
    Ok(s)
}

fn too_many(file: &str, count: u64, limit: u64) -> SurfaceError {
    SurfaceError::TooManyTriangles {
        file: file.to_string(),
        count,
        limit,
    }
}

/// 1-based numbers of the lines whose first word is `word`.
fn lines_starting_with(bytes: &[u8], word: &[u8]) -> Vec<usize> {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .filter(|(_, l)| {
            let t = l.trim_ascii_start();
            t.starts_with(word) && t.get(word.len()).is_none_or(|c| c.is_ascii_whitespace())
        })
        .map(|(i, _)| i + 1)
        .collect()
}

fn parse_stl(file: &str, bytes: &[u8], limit: u64) -> Result<RawSurface, SurfaceError> {
    let ascii = bytes.trim_ascii_start().starts_with(b"solid");
    let claimed = bytes
        .get(80..84)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64);
    let binary = claimed.is_some_and(|n| 84 + 50 * n == bytes.len() as u64);
    let stl_err = |format, at: String, e: std::io::Error| SurfaceError::Parse {
        file: file.to_string(),
        format,
        at,
        message: e.to_string(),
    };
    if binary {
        let n = claimed.unwrap_or(0);
        if n > limit {
            return Err(too_many(file, n, limit));
        }
        // the header is free text: one that starts with `solid` would make
        // stl_io take the file for ASCII, so it is blanked
        let mut patched;
        let data = if ascii {
            patched = bytes.to_vec();
            patched[..80].fill(0);
            &patched[..]
        } else {
            bytes
        };
        let mut cursor = std::io::Cursor::new(data);
        let tris = stl_io::create_stl_reader(&mut cursor)
            .map_err(|e| stl_err(Format::StlBinary, String::new(), e))?;
        let mut soup = Vec::with_capacity(n as usize);
        for t in tris {
            soup.push(
                t.map_err(|e| {
                    stl_err(
                        Format::StlBinary,
                        format!(" in triangle {}", soup.len() + 1),
                        e,
                    )
                })?
                .vertices,
            );
        }
        return Ok(RawSurface {
            file: file.to_string(),
            format: Format::StlBinary,
            mesh: index_soup(&soup),
            lines: None,
        });
    }
    if !ascii {
        return Err(match claimed {
            Some(n) => SurfaceError::StlLength {
                file: file.to_string(),
                claimed: n,
                expected: 84 + 50 * n,
                actual: bytes.len() as u64,
            },
            None => SurfaceError::Parse {
                file: file.to_string(),
                format: Format::StlBinary,
                at: String::new(),
                message: format!(
                    "{} bytes is shorter than a binary STL header (84) and the file does not start with `solid`",
                    bytes.len()
                ),
            },
        });
    }
    // stl_io wants `solid ` with a name; a bare `solid` line gets one
    let start = bytes.len() - bytes.trim_ascii_start().len();
    let mut patched;
    let data = if bytes[start..].starts_with(b"solid ") {
        &bytes[start..]
    } else {
        patched = b"solid ".to_vec();
        patched.extend_from_slice(&bytes[start + 5..]);
        &patched[..]
    };
    let skipped_lines = bytes[..start].iter().filter(|&&b| b == b'\n').count();
    let facet_lines: Vec<usize> = lines_starting_with(data, b"facet")
        .into_iter()
        .map(|l| l + skipped_lines)
        .collect();
    if facet_lines.len() as u64 > limit {
        return Err(too_many(file, facet_lines.len() as u64, limit));
    }
    let mut cursor = std::io::Cursor::new(data);
    let tris = stl_io::create_stl_reader(&mut cursor).map_err(|e| {
        stl_err(
            Format::StlAscii,
            format!(" at line {}", 1 + skipped_lines),
            e,
        )
    })?;
    let mut soup = Vec::new();
    for t in tris {
        match t {
            Ok(t) => soup.push(t.vertices),
            Err(e) => {
                // the error is inside the facet after the last one read
                let at = match facet_lines.get(soup.len()) {
                    Some(l) => format!(" in the facet starting at line {l}"),
                    None => format!(" after facet {}", soup.len()),
                };
                return Err(stl_err(Format::StlAscii, at, e));
            }
        }
    }
    let lines = (0..soup.len())
        .map(|t| facet_lines.get(t).copied().unwrap_or(0))
        .collect();
    Ok(RawSurface {
        file: file.to_string(),
        format: Format::StlAscii,
        mesh: index_soup(&soup),
        lines: Some(lines),
    })
}

/// Index a triangle soup, sharing corners with bit-identical coordinates
/// (an STL writes every shared corner once per triangle).
fn index_soup(soup: &[[stl_io::Vertex; 3]]) -> TriMesh {
    let mut index = std::collections::HashMap::new();
    let mut mesh = TriMesh::default();
    for tri in soup {
        let mut t = [0u32; 3];
        for (k, v) in tri.iter().enumerate() {
            let key = v.0.map(f32::to_bits);
            let next = mesh.vertices.len() as u32;
            t[k] = *index.entry(key).or_insert_with(|| {
                mesh.vertices.push(v.0.map(f64::from));
                next
            });
        }
        mesh.triangles.push(t);
    }
    mesh
}

fn vtk_err(file: &str, line: Option<usize>, message: impl Into<String>) -> SurfaceError {
    SurfaceError::Parse {
        file: file.to_string(),
        format: Format::VtkLegacy,
        at: line.map(|l| format!(" at line {l}")).unwrap_or_default(),
        message: message.into(),
    }
}

fn parse_vtk(file: &str, bytes: &[u8], limit: u64) -> Result<RawSurface, SurfaceError> {
    use vtkio::model::{DataSet, Piece, VertexNumbers};
    // the header, checked here for messages with a line (vtkio's parse
    // errors carry none)
    let mut header = bytes.split(|&b| b == b'\n').map(|l| l.trim_ascii());
    let first = header.next().unwrap_or_default();
    if !first.to_ascii_lowercase().starts_with(b"# vtk datafile") {
        return Err(vtk_err(
            file,
            Some(1),
            "expected `# vtk DataFile Version 2.0` on the first line (arthro reads legacy VTK; XML .vtp is not read)",
        ));
    }
    let _title = header.next();
    let mode = header.next().unwrap_or_default().to_ascii_uppercase();
    if mode != b"ASCII" && mode != b"BINARY" {
        return Err(vtk_err(file, Some(3), "expected `ASCII` or `BINARY`"));
    }
    let dataset = header
        .find(|l| !l.is_empty())
        .unwrap_or_default()
        .to_ascii_uppercase();
    if dataset != b"DATASET POLYDATA" {
        let found = String::from_utf8_lossy(&dataset).into_owned();
        return Err(vtk_err(
            file,
            Some(4),
            format!("expected `DATASET POLYDATA`, found `{found}` (a surface is POLYDATA)"),
        ));
    }
    let vtk = vtkio::Vtk::parse_legacy_be(bytes).map_err(|e| {
        vtk_err(
            file,
            None,
            format!("{e} (check the counts after POINTS and POLYGONS against the data)"),
        )
    })?;
    let DataSet::PolyData { pieces, .. } = vtk.data else {
        return Err(vtk_err(file, None, "the data set is not POLYDATA"));
    };
    let mut mesh = TriMesh::default();
    for piece in pieces {
        let Piece::Inline(p) = piece else {
            return Err(vtk_err(file, None, "pieces in other files are not read"));
        };
        let base = mesh.vertices.len() as u64;
        let coords: Vec<f64> = p
            .points
            .cast_into::<f64>()
            .ok_or_else(|| vtk_err(file, None, "POINTS are not numbers arthro reads"))?;
        if !coords.len().is_multiple_of(3) {
            return Err(vtk_err(file, None, "POINTS is not a list of triples"));
        }
        mesh.vertices
            .extend(coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        let n_points = mesh.vertices.len() as u64;
        // cells as vertex lists (legacy: n v0 … v(n−1); offsets/connectivity)
        let cells = |v: VertexNumbers| -> Result<Vec<Vec<u64>>, SurfaceError> {
            let mut out = Vec::new();
            match v {
                VertexNumbers::Legacy { vertices, .. } => {
                    let mut i = 0;
                    while i < vertices.len() {
                        let n = vertices[i] as usize;
                        let cell = vertices.get(i + 1..i + 1 + n).ok_or_else(|| {
                            vtk_err(
                                file,
                                None,
                                format!("cell {} runs past the list", out.len() + 1),
                            )
                        })?;
                        out.push(cell.iter().map(|&x| x as u64).collect());
                        i += 1 + n;
                    }
                }
                VertexNumbers::XML {
                    offsets,
                    connectivity,
                } => {
                    let mut start = 0usize;
                    for &end in &offsets {
                        let end = usize::try_from(end).unwrap_or(usize::MAX);
                        let cell = connectivity.get(start..end).ok_or_else(|| {
                            vtk_err(
                                file,
                                None,
                                format!("cell {} runs past the list", out.len() + 1),
                            )
                        })?;
                        out.push(cell.to_vec());
                        start = end;
                    }
                }
            }
            Ok(out)
        };
        let mut push = |a: u64, b: u64, c: u64| -> Result<(), SurfaceError> {
            for v in [a, b, c] {
                if base + v >= n_points {
                    return Err(SurfaceError::BadIndex {
                        file: file.to_string(),
                        triangle: format!("triangle {}", mesh.triangles.len() + 1),
                        vertex: v + 1,
                        count: (n_points - base) as usize,
                    });
                }
            }
            if mesh.triangles.len() as u64 >= limit {
                return Err(too_many(file, limit + 1, limit));
            }
            mesh.triangles
                .push([(base + a) as u32, (base + b) as u32, (base + c) as u32]);
            Ok(())
        };
        if let Some(polys) = p.polys {
            for cell in cells(polys)? {
                if cell.len() < 3 {
                    return Err(vtk_err(
                        file,
                        None,
                        format!("a polygon has {} corners", cell.len()),
                    ));
                }
                for k in 1..cell.len() - 1 {
                    push(cell[0], cell[k], cell[k + 1])?;
                }
            }
        }
        if let Some(strips) = p.strips {
            for cell in cells(strips)? {
                for k in 0..cell.len().saturating_sub(2) {
                    if k % 2 == 0 {
                        push(cell[k], cell[k + 1], cell[k + 2])?;
                    } else {
                        push(cell[k + 1], cell[k], cell[k + 2])?;
                    }
                }
            }
        }
    }
    Ok(RawSurface {
        file: file.to_string(),
        format: Format::VtkLegacy,
        mesh,
        lines: None,
    })
}

fn parse_obj(file: &str, bytes: &[u8], limit: u64) -> Result<RawSurface, SurfaceError> {
    let face_lines = lines_starting_with(bytes, b"f");
    let options = tobj::LoadOptions {
        single_index: false,
        triangulate: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| SurfaceError::Parse {
        file: file.to_string(),
        format: Format::Obj,
        at: obj_bad_index_line(bytes)
            .map(|l| format!(" at line {l}"))
            .unwrap_or_default(),
        message: e.to_string(),
    })?;
    let mut mesh = TriMesh::default();
    let mut lines = Vec::new();
    let mut face = 0usize;
    for m in models {
        let base = mesh.vertices.len() as u64;
        let pos = &m.mesh.positions;
        mesh.vertices.extend(
            pos.chunks_exact(3)
                .map(|c| [f64::from(c[0]), f64::from(c[1]), f64::from(c[2])]),
        );
        let n_points = mesh.vertices.len() as u64;
        let arities: Vec<usize> = if m.mesh.face_arities.is_empty() {
            vec![3; m.mesh.indices.len() / 3]
        } else {
            m.mesh.face_arities.iter().map(|&a| a as usize).collect()
        };
        let mut i = 0usize;
        for n in arities {
            let cell = m
                .mesh
                .indices
                .get(i..i + n)
                .ok_or_else(|| SurfaceError::Parse {
                    file: file.to_string(),
                    format: Format::Obj,
                    at: face_lines
                        .get(face)
                        .map(|l| format!(" at line {l}"))
                        .unwrap_or_default(),
                    message: "face runs past the index list".to_string(),
                })?;
            i += n;
            let line = face_lines.get(face).copied().unwrap_or(0);
            face += 1;
            for k in 1..n.saturating_sub(1) {
                let t = [cell[0], cell[k], cell[k + 1]];
                for v in t {
                    if base + v as u64 >= n_points {
                        return Err(SurfaceError::BadIndex {
                            file: file.to_string(),
                            triangle: format!(
                                "triangle {} (line {line})",
                                mesh.triangles.len() + 1
                            ),
                            vertex: v as u64 + 1,
                            count: (n_points - base) as usize,
                        });
                    }
                }
                if mesh.triangles.len() as u64 >= limit {
                    return Err(too_many(file, limit + 1, limit));
                }
                mesh.triangles.push(t.map(|v| (base + v as u64) as u32));
                lines.push(line);
            }
        }
    }
    Ok(RawSurface {
        file: file.to_string(),
        format: Format::Obj,
        mesh,
        lines: Some(lines),
    })
}

/// The first `f` line of an OBJ that names a vertex not defined before it
/// (tobj's error carries no line).
fn obj_bad_index_line(bytes: &[u8]) -> Option<usize> {
    let mut vertices = 0i64;
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let mut words = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        match words.next() {
            Some(b"v") => vertices += 1,
            Some(b"f") => {
                for w in words {
                    let idx = w.split(|&b| b == b'/').next().unwrap_or_default();
                    let n: i64 = std::str::from_utf8(idx).ok()?.parse().ok()?;
                    let k = if n < 0 { vertices + n + 1 } else { n };
                    if k < 1 || k > vertices {
                        return Some(i + 1);
                    }
                }
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const TET_STL: &str = "solid tet
facet normal 0 0 0
 outer loop
  vertex 0 0 0
  vertex 0 1 0
  vertex 1 0 0
 endloop
endfacet
facet normal 0 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0 1
  vertex 0 1 0
 endloop
endfacet
facet normal 0 0 0
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 0 1
 endloop
endfacet
facet normal 0 0 0
 outer loop
  vertex 1 0 0
  vertex 0 1 0
  vertex 0 0 1
 endloop
endfacet
endsolid tet
";

    #[test]
    fn ascii_stl_shares_corners_and_keeps_lines() {
        let s = parse_surface("tet.stl", TET_STL.as_bytes()).unwrap();
        assert_eq!(s.format, Format::StlAscii);
        assert_eq!(s.mesh.vertices.len(), 4);
        assert_eq!(s.mesh.triangles.len(), 4);
        assert_eq!(s.lines, Some(vec![2, 9, 16, 23]));
    }

    #[test]
    fn binary_stl_with_a_solid_header_is_binary() {
        let mut b = b"solid but binary".to_vec();
        b.resize(80, b' ');
        b.extend_from_slice(&1u32.to_le_bytes());
        for v in [
            0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&[0, 0]);
        let s = parse_surface("one.STL", &b).unwrap();
        assert_eq!(s.format, Format::StlBinary);
        assert_eq!(s.mesh.vertices[1], [1.0, 0.0, 0.0]);
    }

    #[test]
    fn hostile_binary_count_allocates_nothing() {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&4_000_000_000u32.to_le_bytes());
        let e = parse_surface("big.stl", &b).unwrap_err();
        assert_eq!(
            e.to_string(),
            "surface `big.stl`: binary STL header claims 4000000000 triangles (200000000084 bytes) but the file has 84 bytes (truncated, or not an STL)"
        );
    }

    #[test]
    fn vtk_polydata_and_obj_read() {
        let vtk = "# vtk DataFile Version 2.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\nPOLYGONS 1 5\n4 0 1 2 3\n";
        let s = parse_surface("q.vtk", vtk.as_bytes()).unwrap();
        assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let obj = "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
        let s = parse_surface("q.obj", obj.as_bytes()).unwrap();
        assert_eq!(s.mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(s.lines, Some(vec![6, 6]));
    }
}
