//! VTK XML UnstructuredGrid (`.vtu`) export for ParaView, written through
//! the `vtkio` crate: hex meshes (hexahedra, VTK type 12) with the part id
//! as cell data, triangulated surfaces (VTK type 5, e.g. a contact surface
//! with its pressure), any number of named f64 point- and cell-data fields
//! (base64 binary, so values round-trip bit for bit), and ParaView `.pvd`
//! collections that list several `.vtu` files as the steps of one series.
//!
//! The `.pvd` writer is the one hand-written part: a `.pvd` is ParaView's
//! own collection format, which `vtkio` (like VTK itself) has no model for;
//! it is a dozen lines of XML with escaped attributes.

use std::io::Write;

use thiserror::Error;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

use super::HexMesh;

/// VTU export errors.
#[derive(Debug, Error)]
pub enum VtuError {
    /// Writing failed.
    #[error("I/O error writing VTU: {0}")]
    Io(#[from] std::io::Error),
    /// A field has the wrong number of values.
    #[error("field `{name}` has {got} values, expected {expected}")]
    FieldLength {
        /// Field name.
        name: String,
        /// Values supplied.
        got: usize,
        /// Values expected.
        expected: usize,
    },
    /// The surface is inconsistent (index out of range, non-finite point).
    #[error("invalid surface: {0}")]
    Surface(String),
    /// A field name would break the XML.
    #[error("invalid field name `{0}` (use letters, digits, `_`, `-`, `.`)")]
    FieldName(String),
    /// The VTK writer refused the data set.
    #[error("VTK writer: {0}")]
    Vtk(String),
}

/// A named f64 field (one value per point or per cell).
pub type Field<'a> = (&'a str, &'a [f64]);

fn check(fields: &[Field], n: usize) -> Result<(), VtuError> {
    for (name, v) in fields {
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(VtuError::FieldName(name.to_string()));
        }
        if v.len() != n {
            return Err(VtuError::FieldLength {
                name: name.to_string(),
                got: v.len(),
                expected: n,
            });
        }
    }
    Ok(())
}

/// One f64 field as a `vtkio` data array: 1 component is a scalar field, 3
/// a vector field (the first of each kind becomes ParaView's active one).
fn attribute(name: &str, v: &[f64], components: usize) -> Attribute {
    let a = if components == 3 {
        Attribute::vectors(name)
    } else {
        Attribute::scalars(name, components as u32)
    };
    a.with_data(v.to_vec())
}

/// Write an unstructured grid (points, cells of one type, the Int32 `part`
/// cell array, then the given fields) as VTU XML to `w`.
fn write_grid<W: Write>(
    w: &mut W,
    points: Vec<f64>,
    cells: Cells,
    part: Vec<i32>,
    point_data: Vec<Attribute>,
    cell_data: Vec<Attribute>,
) -> Result<(), VtuError> {
    let mut cell = vec![Attribute::scalars("part", 1).with_data(part)];
    cell.extend(cell_data);
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: points.into(),
            cells,
            data: Attributes {
                point: point_data,
                cell,
            },
        }),
    };
    let mut buf = Vec::new();
    vtk.write_xml(&mut buf)
        .map_err(|e| VtuError::Vtk(e.to_string()))?;
    buf.push(b'\n');
    w.write_all(&buf)?;
    w.flush()?;
    Ok(())
}

/// Cells of one VTK type, each with the point indices in `conn` (every
/// `per_cell` of them one cell).
fn cells(conn: Vec<u64>, per_cell: usize, kind: CellType) -> Cells {
    let n = conn.len() / per_cell;
    Cells {
        cell_verts: VertexNumbers::XML {
            offsets: (1..=n as u64).map(|i| i * per_cell as u64).collect(),
            connectivity: conn,
        },
        types: vec![kind; n],
    }
}

/// Write `mesh` as a VTU to `w`, with extra point and cell fields (one
/// value per node or element). Cell data always contains `part` (Int32,
/// index into `mesh.parts`). Errors, without writing anything, on a bad
/// field name or length.
pub fn write_vtu<W: Write>(
    w: &mut W,
    mesh: &HexMesh,
    point_data: &[Field],
    cell_data: &[Field],
) -> Result<(), VtuError> {
    check(point_data, mesh.nodes.len())?;
    check(cell_data, mesh.elements.len())?;
    let conn = mesh.elements.iter().flatten().map(|&i| i as u64).collect();
    write_grid(
        w,
        mesh.nodes.iter().flatten().copied().collect(),
        cells(conn, 8, CellType::Hexahedron),
        mesh.element_part.iter().map(|&p| p as i32).collect(),
        point_data.iter().map(|(n, v)| attribute(n, v, 1)).collect(),
        cell_data.iter().map(|(n, v)| attribute(n, v, 1)).collect(),
    )
}

/// A triangulated surface for [`write_surface_vtu`]: 3-D points, triangles
/// as point indices, and an integer id per triangle (the part or material
/// the face belongs to), written as the `part` cell array.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Point coordinates (any length unit; ParaView shows them as given).
    pub points: Vec<[f64; 3]>,
    /// Triangles as indices into `points`.
    pub triangles: Vec<[usize; 3]>,
    /// Part (material) id of each triangle.
    pub part: Vec<i32>,
}

/// Write `surface` as a VTU of triangles (VTK type 5) to `w`, with named
/// f64 point fields and cell fields. A field may have 1 component (one
/// value per point/cell) or 3 (a vector, e.g. a displacement, given as
/// `3 × n` values x, y, z, ...): the number of components is the field
/// length divided by the point or cell count. Cell data always holds `part`
/// (Int32). Errors, without writing anything, on a triangle index out of
/// range, a `part` list of the wrong length, a non-finite coordinate, a bad
/// field name or a field of the wrong length.
pub fn write_surface_vtu<W: Write>(
    w: &mut W,
    surface: &Surface,
    point_data: &[Field],
    cell_data: &[Field],
) -> Result<(), VtuError> {
    let np = surface.points.len();
    let nc = surface.triangles.len();
    if let Some(t) = surface
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i >= np))
    {
        return Err(VtuError::Surface(format!(
            "triangle {t:?} refers past the {np} points"
        )));
    }
    if surface.part.len() != nc {
        return Err(VtuError::FieldLength {
            name: "part".into(),
            got: surface.part.len(),
            expected: nc,
        });
    }
    if surface.points.iter().flatten().any(|x| !x.is_finite()) {
        return Err(VtuError::Surface("non-finite point coordinate".into()));
    }
    let attributes = |fields: &[Field], n: usize| -> Result<Vec<Attribute>, VtuError> {
        fields
            .iter()
            .map(|(name, v)| {
                if v.len() == 3 * n && n > 0 {
                    check(&[(name, &v[..n])], n).map(|()| attribute(name, v, 3))
                } else {
                    check(&[(name, v)], n).map(|()| attribute(name, v, 1))
                }
            })
            .collect()
    };
    let pd = attributes(point_data, np)?;
    let cd = attributes(cell_data, nc)?;
    let conn = surface
        .triangles
        .iter()
        .flatten()
        .map(|&i| i as u64)
        .collect();
    write_grid(
        w,
        surface.points.iter().flatten().copied().collect(),
        cells(conn, 3, CellType::Triangle),
        surface.part.clone(),
        pd,
        cd,
    )
}

/// Escape `&`, `<`, `>`, `"` and `'` for an XML attribute value.
fn xml_attr(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Write a ParaView collection (`.pvd`) listing `datasets` as
/// `(name, file)` pairs, the file relative to the `.pvd`'s folder. Data set
/// `i` is time step `i`, so ParaView's time controls step through them (one
/// solved case per step; the names show in the collection's metadata).
pub fn write_pvd<W: Write>(w: &mut W, datasets: &[(String, String)]) -> Result<(), VtuError> {
    let mut w = std::io::BufWriter::new(w);
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "  <Collection>")?;
    for (i, (name, file)) in datasets.iter().enumerate() {
        writeln!(
            w,
            "    <DataSet timestep=\"{i}\" group=\"\" part=\"0\" name=\"{}\" file=\"{}\"/>",
            xml_attr(name),
            xml_attr(file)
        )?;
    }
    writeln!(w, "  </Collection>")?;
    writeln!(w, "</VTKFile>")?;
    w.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vtkio::model::{DataArray, IOBuffer, Piece};

    /// What a VTU holds, as `vtkio`'s XML reader gives it back.
    struct ReadBack {
        points: Vec<f64>,
        connectivity: Vec<u64>,
        offsets: Vec<u64>,
        types: Vec<CellType>,
        point: Vec<(String, u32, IOBuffer)>,
        cell: Vec<(String, u32, IOBuffer)>,
    }

    fn read_back(xml: &[u8]) -> ReadBack {
        let text = std::str::from_utf8(xml).unwrap();
        assert!(
            text.starts_with("<VTKFile type=\"UnstructuredGrid\""),
            "{text:.200}"
        );
        let vtk = Vtk::parse_xml(xml).unwrap();
        let DataSet::UnstructuredGrid { mut pieces, .. } = vtk.data else {
            panic!("not an unstructured grid");
        };
        assert_eq!(pieces.len(), 1);
        let Piece::Inline(piece) = pieces.remove(0) else {
            panic!("piece not inline");
        };
        let arrays = |a: Vec<Attribute>| {
            a.into_iter()
                .map(|a| match a {
                    Attribute::DataArray(DataArray { name, elem, data }) => {
                        (name, elem.num_comp(), data)
                    }
                    Attribute::Field { name, .. } => panic!("field {name}"),
                })
                .collect()
        };
        let (connectivity, offsets) = piece.cells.cell_verts.into_xml();
        ReadBack {
            points: piece.points.into_vec().unwrap(),
            connectivity,
            offsets,
            types: piece.cells.types,
            point: arrays(piece.data.point),
            cell: arrays(piece.data.cell),
        }
    }

    fn square() -> Surface {
        Surface {
            points: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.5],
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            part: vec![0, 1],
        }
    }

    #[test]
    fn surface_vtu_reads_back_exactly() {
        let s = square();
        let p = [0.0, 1.0 / 3.0, 2.5, 0.25];
        let u: Vec<f64> = (0..12).map(|i| i as f64 * 0.1).collect();
        let mut buf = Vec::new();
        write_surface_vtu(
            &mut buf,
            &s,
            &[("pressure_mpa", &p), ("displacement_mm", &u)],
            &[("area_mm2", &[0.5, 0.5])],
        )
        .unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(text.contains("<PointData Scalars=\"pressure_mpa\" Vectors=\"displacement_mm\""));
        assert!(text.contains("<CellData Scalars=\"part\""));
        let r = read_back(&buf);
        let flat: Vec<f64> = s.points.iter().flatten().copied().collect();
        assert_eq!(r.points, flat);
        assert_eq!(r.connectivity, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(r.offsets, vec![3, 6]);
        assert_eq!(r.types, vec![CellType::Triangle; 2]);
        assert_eq!(r.point[0].0, "pressure_mpa");
        assert_eq!(r.point[0].1, 1);
        // bit for bit: 1/3 survives (binary, not decimal text)
        assert_eq!(r.point[0].2.clone().into_vec::<f64>().unwrap(), p.to_vec());
        assert_eq!(r.point[1].0, "displacement_mm");
        assert_eq!(r.point[1].1, 3);
        assert_eq!(r.point[1].2.clone().into_vec::<f64>().unwrap(), u);
        assert_eq!(r.cell[0].0, "part");
        assert_eq!(r.cell[0].2.clone().into_vec::<i32>().unwrap(), vec![0, 1]);
        assert_eq!(r.cell[1].0, "area_mm2");
        assert_eq!(
            r.cell[1].2.clone().into_vec::<f64>().unwrap(),
            vec![0.5, 0.5]
        );
    }

    #[test]
    fn hex_vtu_reads_back() {
        let hex = crate::mesh::block::mesh_block(&crate::mesh::block::BlockParams {
            width: 2.0,
            depth: 2.0,
            bone_thickness: 1.0,
            cartilage_thickness: 1.0,
            element_size: 1.0,
            cartilage_layers: 1,
            bone_layers: 1,
        })
        .unwrap();
        let f: Vec<f64> = (0..hex.nodes.len()).map(|i| i as f64).collect();
        let mut buf = Vec::new();
        write_vtu(&mut buf, &hex, &[("id", &f)], &[]).unwrap();
        let r = read_back(&buf);
        assert_eq!(r.points.len(), 3 * hex.nodes.len());
        assert_eq!(r.types, vec![CellType::Hexahedron; hex.elements.len()]);
        let conn: Vec<u64> = hex.elements.iter().flatten().map(|&i| i as u64).collect();
        assert_eq!(r.connectivity, conn);
        assert_eq!(r.offsets.last(), Some(&(conn.len() as u64)));
        assert_eq!(r.point[0].2.clone().into_vec::<f64>().unwrap(), f);
        let part: Vec<i32> = hex.element_part.iter().map(|&p| p as i32).collect();
        assert_eq!(r.cell[0].0, "part");
        assert_eq!(r.cell[0].2.clone().into_vec::<i32>().unwrap(), part);
    }

    #[test]
    fn surface_errors_write_nothing() {
        let mut s = square();
        let mut buf = Vec::new();
        let r = write_surface_vtu(&mut buf, &s, &[("p", &[1.0, 2.0])], &[]);
        assert!(matches!(r, Err(VtuError::FieldLength { .. })));
        let r = write_surface_vtu(&mut buf, &s, &[("p q", &[0.0; 4])], &[]);
        assert!(matches!(r, Err(VtuError::FieldName(_))));
        s.triangles.push([0, 1, 7]);
        s.part.push(0);
        assert!(matches!(
            write_surface_vtu(&mut buf, &s, &[], &[]),
            Err(VtuError::Surface(_))
        ));
        let mut s = square();
        s.part.pop();
        assert!(write_surface_vtu(&mut buf, &s, &[], &[]).is_err());
        let mut s = square();
        s.points[0][1] = f64::NAN;
        assert!(write_surface_vtu(&mut buf, &s, &[], &[]).is_err());
        assert!(buf.is_empty());
    }

    #[test]
    fn pvd_lists_every_dataset_as_a_time_step() {
        let sets = vec![
            ("ssm/walking".to_string(), "run/ssm-walking.vtu".to_string()),
            ("a&b".to_string(), "run/a\"b.vtu".to_string()),
        ];
        let mut buf = Vec::new();
        write_pvd(&mut buf, &sets).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "<?xml version=\"1.0\"?>");
        assert!(lines[1].starts_with("<VTKFile type=\"Collection\""));
        let ds: Vec<&str> = lines
            .iter()
            .filter(|l| l.contains("<DataSet "))
            .copied()
            .collect();
        assert_eq!(ds.len(), 2);
        assert!(ds[0].contains("timestep=\"0\"") && ds[0].contains("file=\"run/ssm-walking.vtu\""));
        assert!(ds[1].contains("timestep=\"1\" group=\"\" part=\"0\" name=\"a&amp;b\""));
        assert!(ds[1].contains("file=\"run/a&quot;b.vtu\""));
        assert_eq!(lines.last(), Some(&"</VTKFile>"));
    }
}
