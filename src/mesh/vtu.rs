//! ASCII VTK XML UnstructuredGrid (`.vtu`) export of hex meshes for
//! ParaView: points, hexahedra (VTK type 12), the part id as cell data, and
//! any number of named f64 point- and cell-data fields.

use std::io::Write;

use thiserror::Error;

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
    /// A field name would break the XML.
    #[error("invalid field name `{0}` (use letters, digits, `_`, `-`, `.`)")]
    FieldName(String),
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

fn write_field<W: Write>(w: &mut W, name: &str, v: &[f64]) -> std::io::Result<()> {
    writeln!(
        w,
        "        <DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
    )?;
    for chunk in v.chunks(6) {
        let line: Vec<String> = chunk.iter().map(|x| format!("{x:.17e}")).collect();
        writeln!(w, "          {}", line.join(" "))?;
    }
    writeln!(w, "        </DataArray>")
}

/// Write `mesh` as an ASCII VTU to `w`, with extra point and cell fields.
/// Cell data always contains `part` (Int32, index into `mesh.parts`).
pub fn write_vtu<W: Write>(
    w: &mut W,
    mesh: &HexMesh,
    point_data: &[Field],
    cell_data: &[Field],
) -> Result<(), VtuError> {
    check(point_data, mesh.nodes.len())?;
    check(cell_data, mesh.elements.len())?;
    let mut w = std::io::BufWriter::new(w);
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        mesh.nodes.len(),
        mesh.elements.len()
    )?;
    writeln!(w, "      <Points>")?;
    writeln!(
        w,
        "        <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for p in &mesh.nodes {
        writeln!(w, "          {:.17e} {:.17e} {:.17e}", p[0], p[1], p[2])?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Cells>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for e in &mesh.elements {
        let s: Vec<String> = e.iter().map(|n| n.to_string()).collect();
        writeln!(w, "          {}", s.join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    for chunk in (1..=mesh.elements.len()).collect::<Vec<_>>().chunks(12) {
        let s: Vec<String> = chunk.iter().map(|i| (8 * i).to_string()).collect();
        writeln!(w, "          {}", s.join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">"
    )?;
    for chunk in mesh.elements.chunks(24) {
        writeln!(w, "          {}", vec!["12"; chunk.len()].join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Cells>")?;
    writeln!(w, "      <PointData>")?;
    for (name, v) in point_data {
        write_field(&mut w, name, v)?;
    }
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <CellData Scalars=\"part\">")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"part\" format=\"ascii\">"
    )?;
    for chunk in mesh.element_part.chunks(24) {
        let s: Vec<String> = chunk.iter().map(|p| p.to_string()).collect();
        writeln!(w, "          {}", s.join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    for (name, v) in cell_data {
        write_field(&mut w, name, v)?;
    }
    writeln!(w, "      </CellData>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")?;
    w.flush()?;
    Ok(())
}
