//! A layered block: cartilage on bone, for compression studies that exercise
//! the solver without contact (confined and unconfined compression).
//!
//! Millimetres. The block spans [0, width] × [0, depth] in x and y; bone
//! occupies z ∈ [0, bone_thickness], cartilage the layer above it.

use super::{HexMesh, MeshError, Part, PartKind};
use std::collections::BTreeMap;

/// Dimensions and resolution of a layered block (mm).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BlockParams {
    /// Extent in x.
    pub width: f64,
    /// Extent in y.
    pub depth: f64,
    /// Bone layer thickness (z from 0).
    pub bone_thickness: f64,
    /// Cartilage layer thickness (on top of the bone).
    pub cartilage_thickness: f64,
    /// Target in-plane element size.
    pub element_size: f64,
    /// Element layers through the cartilage.
    pub cartilage_layers: usize,
    /// Element layers through the bone.
    pub bone_layers: usize,
}

/// Mesh a layered block. Parts: `bone` (0) and `cartilage` (1). Node sets:
/// `bottom`, `top`, `x_min`, `x_max`, `y_min`, `y_max`, `interface`; face
/// set `top` (local face 1 = S2, the top of each cartilage element).
pub fn mesh_block(p: &BlockParams) -> Result<HexMesh, MeshError> {
    let positive = |name: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(MeshError::InvalidParameter {
                name,
                reason: "must be finite and > 0",
            })
        }
    };
    positive("width", p.width)?;
    positive("depth", p.depth)?;
    positive("bone_thickness", p.bone_thickness)?;
    positive("cartilage_thickness", p.cartilage_thickness)?;
    positive("element_size", p.element_size)?;
    let layers_ok = |n: usize| (1..=64).contains(&n);
    if !layers_ok(p.cartilage_layers) || !layers_ok(p.bone_layers) {
        return Err(MeshError::InvalidParameter {
            name: "layers",
            reason: "element layers must be 1..=64",
        });
    }
    let divisions = |len: f64| ((len / p.element_size).round() as usize).max(1);
    let (nx, ny) = (divisions(p.width), divisions(p.depth));
    if nx * ny > 4_000_000 {
        return Err(MeshError::InvalidParameter {
            name: "element_size",
            reason: "more than 4 million elements per layer",
        });
    }
    let nz = p.bone_layers + p.cartilage_layers;
    let z_of = |k: usize| {
        if k <= p.bone_layers {
            p.bone_thickness * k as f64 / p.bone_layers as f64
        } else {
            p.bone_thickness
                + p.cartilage_thickness * (k - p.bone_layers) as f64 / p.cartilage_layers as f64
        }
    };
    let mut mesh = HexMesh::with_parts(vec![
        Part {
            name: "bone".into(),
            kind: PartKind::Bone,
            rigid: false,
        },
        Part {
            name: "cartilage".into(),
            kind: PartKind::Cartilage,
            rigid: false,
        },
    ]);
    let id = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let n = mesh.nodes.len();
                mesh.nodes.push([
                    p.width * i as f64 / nx as f64,
                    p.depth * j as f64 / ny as f64,
                    z_of(k),
                ]);
                let mut put = |name: &str, yes: bool| {
                    if yes {
                        sets.entry(name.to_string()).or_default().push(n);
                    }
                };
                put("bottom", k == 0);
                put("top", k == nz);
                put("interface", k == p.bone_layers);
                put("x_min", i == 0);
                put("x_max", i == nx);
                put("y_min", j == 0);
                put("y_max", j == ny);
            }
        }
    }
    let mut top_faces = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                mesh.elements.push([
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ]);
                mesh.element_part.push(usize::from(k >= p.bone_layers));
                if k == nz - 1 {
                    top_faces.push((mesh.elements.len() - 1, 1u8));
                }
            }
        }
    }
    mesh.node_sets = sets;
    mesh.face_sets.insert("top".into(), top_faces);
    mesh.validate()?;
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_sets_and_positive_jacobians() {
        let m = mesh_block(&BlockParams {
            width: 4.0,
            depth: 2.0,
            bone_thickness: 1.0,
            cartilage_thickness: 2.0,
            element_size: 1.0,
            cartilage_layers: 2,
            bone_layers: 1,
        })
        .unwrap();
        assert_eq!(m.elements.len(), 4 * 2 * 3);
        assert_eq!(m.nodes.len(), 5 * 3 * 4);
        assert_eq!(m.node_sets["top"].len(), 15);
        assert_eq!(m.face_sets["top"].len(), 8);
        assert_eq!(m.part_counts(), vec![8, 16]);
        let q = super::super::quality::check_quality(&m).unwrap();
        assert!((q.min_scaled_jacobian - 1.0).abs() < 1e-12);
        assert!(m.nodes[m.node_sets["top"][0]][2] == 3.0);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let mut p = BlockParams {
            width: 4.0,
            depth: 2.0,
            bone_thickness: 1.0,
            cartilage_thickness: 2.0,
            element_size: 1.0,
            cartilage_layers: 2,
            bone_layers: 1,
        };
        p.width = -1.0;
        assert!(mesh_block(&p).is_err());
        p.width = 4.0;
        p.cartilage_layers = 0;
        assert!(mesh_block(&p).is_err());
    }
}
