//! ASCII VTK XML UnstructuredGrid (`.vtu`) export for ParaView: hex meshes
//! (hexahedra, VTK type 12) with the part id as cell data, triangulated
//! surfaces (VTK type 5, e.g. a contact surface with its pressure), any
//! number of named f64 point- and cell-data fields, and ParaView `.pvd`
//! collections that list several `.vtu` files as the steps of one series.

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
    /// The surface is inconsistent (index out of range, non-finite point).
    #[error("invalid surface: {0}")]
    Surface(String),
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

/// Write `surface` as an ASCII VTU of triangles (VTK type 5) to `w`, with
/// named f64 point fields and cell fields. A field may have 1 component
/// (one value per point/cell) or 3 (`name` ends the values of a vector,
/// e.g. a displacement, given as `3 × n` values x, y, z, ...): the number of
/// components is the field length divided by the point or cell count.
/// Cell data always holds `part` (Int32). Errors, without writing anything,
/// on a triangle index out of range, a `part` list of the wrong length, a
/// non-finite coordinate, a bad field name or a field of the wrong length.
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
    let components = |fields: &[Field], n: usize| -> Result<Vec<usize>, VtuError> {
        fields
            .iter()
            .map(|(name, v)| {
                if v.len() == 3 * n && n > 0 {
                    check(&[(name, &v[..n])], n).map(|()| 3)
                } else {
                    check(&[(name, v)], n).map(|()| 1)
                }
            })
            .collect()
    };
    let pc = components(point_data, np)?;
    let cc = components(cell_data, nc)?;
    let mut w = std::io::BufWriter::new(w);
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">"
    )?;
    writeln!(w, "      <Points>")?;
    writeln!(
        w,
        "        <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for p in &surface.points {
        writeln!(w, "          {:.17e} {:.17e} {:.17e}", p[0], p[1], p[2])?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Cells>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for t in &surface.triangles {
        writeln!(w, "          {} {} {}", t[0], t[1], t[2])?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    for chunk in (1..=nc).collect::<Vec<_>>().chunks(12) {
        let s: Vec<String> = chunk.iter().map(|i| (3 * i).to_string()).collect();
        writeln!(w, "          {}", s.join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(
        w,
        "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">"
    )?;
    for chunk in surface.triangles.chunks(24) {
        writeln!(w, "          {}", vec!["5"; chunk.len()].join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    writeln!(w, "      </Cells>")?;
    match point_data.iter().zip(&pc).find(|(_, c)| **c == 1) {
        Some(((name, _), _)) => writeln!(w, "      <PointData Scalars=\"{name}\">")?,
        None => writeln!(w, "      <PointData>")?,
    }
    for ((name, v), &c) in point_data.iter().zip(&pc) {
        write_components(&mut w, name, v, c)?;
    }
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <CellData Scalars=\"part\">")?;
    writeln!(
        w,
        "        <DataArray type=\"Int32\" Name=\"part\" format=\"ascii\">"
    )?;
    for chunk in surface.part.chunks(24) {
        let s: Vec<String> = chunk.iter().map(|p| p.to_string()).collect();
        writeln!(w, "          {}", s.join(" "))?;
    }
    writeln!(w, "        </DataArray>")?;
    for ((name, v), &c) in cell_data.iter().zip(&cc) {
        write_components(&mut w, name, v, c)?;
    }
    writeln!(w, "      </CellData>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")?;
    w.flush()?;
    Ok(())
}

fn write_components<W: Write>(
    w: &mut W,
    name: &str,
    v: &[f64],
    components: usize,
) -> std::io::Result<()> {
    if components == 1 {
        return write_field(w, name, v);
    }
    writeln!(
        w,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">"
    )?;
    for chunk in v.chunks(components) {
        let line: Vec<String> = chunk.iter().map(|x| format!("{x:.17e}")).collect();
        writeln!(w, "          {}", line.join(" "))?;
    }
    writeln!(w, "        </DataArray>")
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
    use std::collections::BTreeMap;

    /// An XML element as the test parser reads it.
    #[derive(Debug, Default)]
    struct Node {
        name: String,
        attrs: BTreeMap<String, String>,
        text: String,
        children: Vec<Node>,
    }

    impl Node {
        fn child(&self, name: &str) -> &Node {
            self.children
                .iter()
                .find(|c| c.name == name)
                .unwrap_or_else(|| panic!("<{}> has no <{name}>", self.name))
        }
        fn arrays(&self) -> Vec<&Node> {
            self.children
                .iter()
                .filter(|c| c.name == "DataArray")
                .collect()
        }
        fn numbers(&self) -> Vec<f64> {
            self.text
                .split_whitespace()
                .map(|t| t.parse().unwrap_or_else(|_| panic!("not a number: {t}")))
                .collect()
        }
        fn attr(&self, k: &str) -> &str {
            self.attrs
                .get(k)
                .unwrap_or_else(|| panic!("<{}> has no {k}", self.name))
        }
    }

    /// A small strict XML reader (elements, quoted attributes, text; the
    /// `<?xml?>` declaration): fails on unbalanced or mismatched tags,
    /// unquoted attributes or trailing content.
    fn parse(xml: &str) -> Result<Node, String> {
        let mut s = xml.trim_start();
        if let Some(rest) = s.strip_prefix("<?") {
            let end = rest.find("?>").ok_or("unterminated declaration")?;
            s = &rest[end + 2..];
        }
        let mut stack: Vec<Node> = vec![Node::default()];
        while !s.is_empty() {
            let lt = s.find('<').unwrap_or(s.len());
            let text = &s[..lt];
            if stack.len() == 1 && !text.trim().is_empty() {
                return Err(format!("text outside the root: {text:?}"));
            }
            stack.last_mut().unwrap().text.push_str(text);
            s = &s[lt..];
            if s.is_empty() {
                break;
            }
            let gt = s.find('>').ok_or("unterminated tag")?;
            let tag = &s[1..gt];
            s = &s[gt + 1..];
            if let Some(name) = tag.strip_prefix('/') {
                let done = stack.pop().ok_or("too many closing tags")?;
                if done.name != name.trim() || stack.is_empty() {
                    return Err(format!("</{name}> closes <{}>", done.name));
                }
                stack.last_mut().unwrap().children.push(done);
                continue;
            }
            let (tag, empty) = match tag.strip_suffix('/') {
                Some(t) => (t, true),
                None => (tag, false),
            };
            let mut parts = tag.splitn(2, char::is_whitespace);
            let mut node = Node {
                name: parts.next().unwrap_or("").to_string(),
                ..Node::default()
            };
            let mut rest = parts.next().unwrap_or("").trim();
            while !rest.is_empty() {
                let eq = rest
                    .find("=\"")
                    .ok_or(format!("bad attribute in <{tag}>"))?;
                let key = rest[..eq].trim().to_string();
                let after = &rest[eq + 2..];
                let close = after.find('"').ok_or("unterminated attribute")?;
                node.attrs.insert(key, after[..close].to_string());
                rest = after[close + 1..].trim_start();
            }
            if empty {
                stack.last_mut().unwrap().children.push(node);
            } else {
                stack.push(node);
            }
        }
        if stack.len() != 1 {
            return Err(format!("{} unclosed elements", stack.len() - 1));
        }
        let mut doc = stack.pop().unwrap();
        if doc.children.len() != 1 {
            return Err(format!("{} root elements", doc.children.len()));
        }
        Ok(doc.children.pop().unwrap())
    }

    /// Parse a VTU and check its structure: counts, connectivity against
    /// offsets, types, and the length of every data array. Returns the
    /// piece and `(points, cells)`.
    fn check_vtu(xml: &str, nodes_per_cell: usize, vtk_type: f64) -> (Node, usize, usize) {
        let root = parse(xml).unwrap();
        assert_eq!(root.name, "VTKFile");
        assert_eq!(root.attr("type"), "UnstructuredGrid");
        let mut grid = root.children.into_iter().next().unwrap();
        assert_eq!(grid.name, "UnstructuredGrid");
        let piece = grid.children.remove(0);
        let np: usize = piece.attr("NumberOfPoints").parse().unwrap();
        let nc: usize = piece.attr("NumberOfCells").parse().unwrap();
        let pts = piece.child("Points").arrays()[0].numbers();
        assert_eq!(pts.len(), 3 * np);
        let cells = piece.child("Cells");
        let by_name = |n: &str| {
            cells
                .arrays()
                .into_iter()
                .find(|a| a.attr("Name") == n)
                .unwrap()
                .numbers()
        };
        let (conn, offs, types) = (
            by_name("connectivity"),
            by_name("offsets"),
            by_name("types"),
        );
        assert_eq!(offs.len(), nc);
        assert_eq!(types.len(), nc);
        assert!(types.iter().all(|&t| t == vtk_type));
        let mut prev = 0.0;
        for &o in &offs {
            assert_eq!(o - prev, nodes_per_cell as f64, "offsets step");
            prev = o;
        }
        assert_eq!(
            conn.len() as f64,
            prev,
            "connectivity ends at the last offset"
        );
        assert!(conn.iter().all(|&i| i >= 0.0 && (i as usize) < np));
        for (section, n) in [("PointData", np), ("CellData", nc)] {
            for a in piece.child(section).arrays() {
                let comps: usize = a
                    .attrs
                    .get("NumberOfComponents")
                    .map_or(1, |c| c.parse().unwrap());
                assert_eq!(
                    a.numbers().len(),
                    comps * n,
                    "{section} array {}",
                    a.attr("Name")
                );
            }
        }
        (piece, np, nc)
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
    fn surface_vtu_parses_back_with_consistent_arrays() {
        let s = square();
        let p = [0.0, 1.5, 2.5, 0.25];
        let u: Vec<f64> = (0..12).map(|i| i as f64 * 0.1).collect();
        let mut buf = Vec::new();
        write_surface_vtu(
            &mut buf,
            &s,
            &[("pressure_mpa", &p), ("displacement_mm", &u)],
            &[("area_mm2", &[0.5, 0.5])],
        )
        .unwrap();
        let xml = String::from_utf8(buf).unwrap();
        let (piece, np, nc) = check_vtu(&xml, 3, 5.0);
        assert_eq!((np, nc), (4, 2));
        let pd = piece.child("PointData");
        assert_eq!(pd.attr("Scalars"), "pressure_mpa");
        let arrays = pd.arrays();
        assert_eq!(arrays[0].numbers(), p.to_vec());
        assert_eq!(arrays[1].attr("NumberOfComponents"), "3");
        assert_eq!(arrays[1].numbers(), u);
        let part = &piece.child("CellData").arrays()[0];
        assert_eq!(part.attr("Name"), "part");
        assert_eq!(part.attr("type"), "Int32");
        assert_eq!(part.numbers(), vec![0.0, 1.0]);
        // Values round-trip exactly (17 significant digits).
        let pts = piece.child("Points").arrays()[0].numbers();
        assert_eq!(pts[11], 0.5);
    }

    #[test]
    fn hex_vtu_parses_back() {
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
        let (_, np, nc) = check_vtu(&String::from_utf8(buf).unwrap(), 8, 12.0);
        assert_eq!((np, nc), (hex.nodes.len(), hex.elements.len()));
    }

    #[test]
    fn the_checker_rejects_broken_xml() {
        assert!(parse("<a><b></a></b>").is_err());
        assert!(parse("<a><b>").is_err());
        assert!(parse("<a x=1></a>").is_err());
        assert!(parse("<a></a><b></b>").is_err());
        assert!(parse("<a><b x=\"1\"/>text</a>").is_ok());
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
        let root = parse(&String::from_utf8(buf).unwrap()).unwrap();
        assert_eq!(root.attr("type"), "Collection");
        let ds = &root.child("Collection").children;
        assert_eq!(ds.len(), 2);
        assert_eq!(ds[0].attr("timestep"), "0");
        assert_eq!(ds[1].attr("timestep"), "1");
        assert_eq!(ds[0].attr("file"), "run/ssm-walking.vtu");
        assert_eq!(ds[1].attr("name"), "a&amp;b");
        assert_eq!(ds[1].attr("file"), "run/a&quot;b.vtu");
    }
}
