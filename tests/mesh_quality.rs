//! Hex meshes of all six variants: positive Jacobians, scaling with element
//! size, node/face sets on the right surfaces, VTU output.

use std::sync::OnceLock;

use arthro::geometry::hip::{HipGeometry, HipParams, synthesize};
use arthro::geometry::variant::{Variant, apply_variant};
use arthro::mesh::quality::{check_quality, mesh_quality};
use arthro::mesh::vtu::{VtuError, write_vtu};
use arthro::mesh::{HEX_FACES, HexMesh, MeshError, MeshParams, PartKind, mesh_hip};

fn ssm() -> &'static HipGeometry {
    static G: OnceLock<HipGeometry> = OnceLock::new();
    G.get_or_init(|| synthesize(&HipParams::default()).unwrap())
}

fn norm(p: [f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

fn unit(p: [f64; 3]) -> [f64; 3] {
    let l = norm(p);
    [p[0] / l, p[1] / l, p[2] / l]
}

#[test]
fn every_variant_meshes_with_positive_jacobians() {
    for mp in [
        MeshParams::coarse(),
        MeshParams {
            element_size: 1.5,
            cartilage_layers: 3,
            bone_layers: 2,
            ..MeshParams::coarse()
        },
    ] {
        for v in Variant::ALL {
            let g = apply_variant(ssm(), v, None).unwrap();
            let t0 = std::time::Instant::now();
            let m = mesh_hip(&g, &mp).unwrap();
            let q = check_quality(&m).unwrap();
            println!(
                "{:>6} h={} elements {} (cartilage {}) nodes {} min SJ {:.3} max AR {:.2} [{:.2?}]",
                v.id(),
                mp.element_size,
                q.n_elements,
                m.cartilage_elements(),
                q.n_nodes,
                q.min_scaled_jacobian,
                q.max_aspect_ratio,
                t0.elapsed()
            );
            assert_eq!(q.n_inverted, 0);
            assert!(q.min_jacobian > 0.0);
            assert!(
                q.min_scaled_jacobian > 0.3,
                "{v:?}: {}",
                q.min_scaled_jacobian
            );
            assert_eq!(
                m.parts.iter().filter(|p| p.rigid).count(),
                if v == Variant::RigidBone { 2 } else { 0 }
            );
            for p in &m.parts {
                if p.rigid {
                    assert_eq!(p.kind, PartKind::Bone);
                }
            }
        }
    }
}

#[test]
fn coarse_mesh_size_and_scaling_with_element_size() {
    let count = |h: f64| {
        let m = mesh_hip(
            ssm(),
            &MeshParams {
                element_size: h,
                cartilage_layers: 2,
                bone_layers: 1,
                ..MeshParams::coarse()
            },
        )
        .unwrap();
        m.cartilage_elements() as f64
    };
    let coarse = mesh_hip(ssm(), &MeshParams::coarse()).unwrap();
    let n = coarse.cartilage_elements();
    assert!((1500..6000).contains(&n), "coarse cartilage elements {n}");
    // halving h quadruples a surface-extruded mesh (within discretisation rounding)
    let ratio = count(1.5) / count(3.0);
    assert!((ratio - 4.0).abs() < 0.5, "ratio {ratio}");
    let ratio = count(2.0) / count(3.0);
    assert!((ratio - 2.25).abs() < 0.35, "ratio {ratio}");
    // layers multiply the cartilage count exactly
    let m4 = mesh_hip(
        ssm(),
        &MeshParams {
            cartilage_layers: 4,
            ..MeshParams::coarse()
        },
    )
    .unwrap();
    assert_eq!(m4.cartilage_elements(), 2 * n);
}

/// Default (= paper) density for every variant: ~37k cartilage hexes,
/// positive Jacobians, identical topology across variants (as in the paper).
#[test]
fn paper_density_is_the_default_and_valid_for_every_variant() {
    assert_eq!(MeshParams::default(), MeshParams::paper());
    let t0 = std::time::Instant::now();
    let g0 = synthesize(&HipParams::default()).unwrap();
    println!("synthesize + fits: {:.2?}", t0.elapsed());
    assert_eq!(g0.fits, ssm().fits);
    let mut reference: Option<Vec<[usize; 8]>> = None;
    for v in Variant::ALL {
        let g = apply_variant(ssm(), v, None).unwrap();
        let t0 = std::time::Instant::now();
        let m = mesh_hip(&g, &MeshParams::default()).unwrap();
        let dt = t0.elapsed();
        let t1 = std::time::Instant::now();
        let q = check_quality(&m).unwrap();
        let dq = t1.elapsed();
        println!(
            "{:>6} paper: elements {} cartilage {} nodes {} min SJ {:.3} mean SJ {:.3} max AR {:.2} mean AR {:.2} mesh {:.2?} quality {:.2?}",
            v.id(),
            q.n_elements,
            m.cartilage_elements(),
            q.n_nodes,
            q.min_scaled_jacobian,
            q.mean_scaled_jacobian,
            q.max_aspect_ratio,
            q.mean_aspect_ratio,
            dt,
            dq
        );
        let n = m.cartilage_elements();
        assert!((33_000..41_000).contains(&n), "{n}");
        assert_eq!(q.n_inverted, 0);
        assert!(q.min_scaled_jacobian > 0.3);
        match &reference {
            None => reference = Some(m.elements.clone()),
            Some(r) => assert_eq!(r, &m.elements, "same topology for every variant"),
        }
    }
}

#[test]
fn node_and_face_sets_are_on_the_right_surfaces() {
    let g = ssm();
    let m = mesh_hip(g, &MeshParams::coarse()).unwrap();
    for (name, set) in &m.node_sets {
        assert!(!set.is_empty(), "{name} empty");
        assert!(set.windows(2).all(|w| w[0] < w[1]), "{name} sorted unique");
    }
    let on = |set: &str, f: &dyn Fn([f64; 3]) -> f64| {
        for &n in &m.node_sets[set] {
            let p = m.nodes[n];
            let r = f(unit(p));
            assert!(
                (norm(p) - r).abs() < 1e-9,
                "{set}: node {n} at {} vs surface {r}",
                norm(p)
            );
        }
    };
    on("femoral_articular", &|u| g.femoral_articular.radius(u));
    on("femoral_interface", &|u| g.femoral_bone.radius(u));
    on("femoral_bone_inner", &|u| {
        g.femoral_bone.radius(u) - g.femoral_cortical_thickness
    });
    on("acetabular_articular", &|u| {
        g.acetabular_articular.radius(u)
    });
    on("acetabular_interface", &|u| g.acetabular_bone.radius(u));
    on("acetabular_bone_outer", &|u| {
        g.acetabular_bone.radius(u) + g.acetabular_cortical_thickness
    });
    // face sets: the faces' nodes are exactly the node set of the same name
    for (fs, ns, part) in [
        (
            "femoral_articular",
            "femoral_articular",
            "femoral_cartilage",
        ),
        (
            "acetabular_articular",
            "acetabular_articular",
            "acetabular_cartilage",
        ),
        ("femoral_bone_inner", "femoral_bone_inner", "femoral_bone"),
        (
            "acetabular_bone_outer",
            "acetabular_bone_outer",
            "acetabular_bone",
        ),
    ] {
        let pid = m.part_index(part).unwrap();
        let mut nodes: Vec<usize> = Vec::new();
        for &(e, f) in &m.face_sets[fs] {
            assert_eq!(m.element_part[e], pid, "{fs}");
            for &l in &HEX_FACES[f as usize] {
                nodes.push(m.elements[e][l]);
            }
        }
        nodes.sort_unstable();
        nodes.dedup();
        assert_eq!(&nodes, &m.node_sets[ns], "{fs}");
    }
    // articular faces point towards the other joint surface: the outward
    // normal of the femoral face is radially outward, the acetabular inward.
    let face_normal = |e: usize, f: u8| {
        let q = HEX_FACES[f as usize].map(|l| m.nodes[m.elements[e][l]]);
        let a = [q[2][0] - q[0][0], q[2][1] - q[0][1], q[2][2] - q[0][2]];
        let b = [q[3][0] - q[1][0], q[3][1] - q[1][1], q[3][2] - q[1][2]];
        let n = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        let c = [0, 1, 2].map(|k| q.iter().map(|p| p[k]).sum::<f64>() / 4.0);
        // Abaqus face node lists have their right-hand-rule normal pointing
        // into the element: the outward normal is its negative.
        -(n[0] * c[0] + n[1] * c[1] + n[2] * c[2])
    };
    assert!(
        m.face_sets["femoral_articular"]
            .iter()
            .all(|&(e, f)| face_normal(e, f) > 0.0)
    );
    assert!(
        m.face_sets["acetabular_articular"]
            .iter()
            .all(|&(e, f)| face_normal(e, f) < 0.0)
    );
    // fossa and notch carry no acetabular cartilage
    let pid = m.part_index("acetabular_cartilage").unwrap();
    for (e, el) in m.elements.iter().enumerate() {
        if m.element_part[e] != pid {
            continue;
        }
        let c = [0, 1, 2].map(|k| el.iter().map(|&n| m.nodes[n][k]).sum::<f64>() / 8.0);
        let (psi, phi) = g.frame.acetabular_polar(unit(c));
        assert!(
            g.lunate.contains(psi, phi) || psi > g.lunate.inner(phi) - 0.02,
            "element {e} in the fossa"
        );
        let d = (phi - std::f64::consts::PI).abs();
        assert!(
            d >= g.lunate.notch_half_width - 1e-9,
            "element {e} in the notch"
        );
    }
}

/// A VTU read back with `vtkio`'s XML reader: its one piece, and each
/// data array as (name, components, values as f64).
fn read_vtu(
    xml: &[u8],
) -> (
    vtkio::model::UnstructuredGridPiece,
    Vec<(String, u32, Vec<f64>)>,
) {
    use vtkio::model::{Attribute, DataSet, Piece};
    let vtk = vtkio::Vtk::parse_xml(xml).expect("well-formed VTU");
    let DataSet::UnstructuredGrid { mut pieces, .. } = vtk.data else {
        panic!("not an unstructured grid");
    };
    assert_eq!(pieces.len(), 1);
    let Piece::Inline(piece) = pieces.remove(0) else {
        panic!("piece not inline");
    };
    let arrays = piece
        .data
        .point
        .iter()
        .chain(&piece.data.cell)
        .map(|a| match a {
            Attribute::DataArray(d) => (
                d.name.clone(),
                d.elem.num_comp(),
                d.data.cast_into::<f64>().unwrap(),
            ),
            Attribute::Field { name, .. } => panic!("field {name}"),
        })
        .collect();
    (*piece, arrays)
}

#[test]
fn vtu_export_is_well_formed() {
    let m: HexMesh = mesh_hip(
        ssm(),
        &MeshParams {
            element_size: 4.0,
            cartilage_layers: 1,
            bone_layers: 1,
            ..MeshParams::coarse()
        },
    )
    .unwrap();
    let radius: Vec<f64> = m.nodes.iter().map(|p| norm(*p)).collect();
    let q = mesh_quality(&m);
    let ids: Vec<f64> = (0..m.elements.len()).map(|e| e as f64).collect();
    let mut buf = Vec::new();
    write_vtu(
        &mut buf,
        &m,
        &[("radius", &radius)],
        &[("element_id", &ids)],
    )
    .unwrap();
    let (piece, arrays) = read_vtu(&buf);
    let (np, nc) = (piece.num_points(), piece.cells.types.len());
    assert_eq!((np, nc), (m.nodes.len(), m.elements.len()));
    assert_eq!((np, nc), (q.n_nodes, q.n_elements));
    assert!(
        piece
            .cells
            .types
            .iter()
            .all(|t| *t == vtkio::model::CellType::Hexahedron)
    );
    let (conn, offsets) = piece.cells.cell_verts.into_xml();
    assert_eq!(conn.len(), 8 * nc);
    assert_eq!(offsets.len(), nc);
    let array = |name: &str| &arrays.iter().find(|a| a.0 == name).unwrap().2;
    assert_eq!(array("part").len(), nc);
    assert_eq!(array("radius"), &radius, "round-trips exactly");
    assert_eq!(array("element_id"), &ids);
    // errors instead of panics
    let short = [1.0, 2.0];
    assert!(matches!(
        write_vtu(&mut Vec::new(), &m, &[("x", &short)], &[]),
        Err(VtuError::FieldLength { .. })
    ));
    assert!(matches!(
        write_vtu(&mut Vec::new(), &m, &[("a\"b", &radius)], &[]),
        Err(VtuError::FieldName(_))
    ));
}

#[test]
fn bad_mesh_params_are_errors() {
    for mp in [
        MeshParams {
            element_size: 0.0,
            ..MeshParams::coarse()
        },
        MeshParams {
            element_size: -1.0,
            ..MeshParams::coarse()
        },
        MeshParams {
            element_size: f64::NAN,
            ..MeshParams::coarse()
        },
        MeshParams {
            cartilage_layers: 0,
            ..MeshParams::coarse()
        },
        MeshParams {
            bone_layers: 0,
            ..MeshParams::coarse()
        },
    ] {
        assert!(
            matches!(
                mesh_hip(ssm(), &mp),
                Err(MeshError::InvalidParameter { .. })
            ),
            "{mp:?}"
        );
    }
}

#[test]
fn mesh_is_deterministic_and_serde_round_trips() {
    let mp = MeshParams {
        element_size: 4.0,
        cartilage_layers: 1,
        bone_layers: 1,
        ..MeshParams::coarse()
    };
    let a = mesh_hip(ssm(), &mp).unwrap();
    let b = mesh_hip(ssm(), &mp).unwrap();
    assert_eq!(a, b);
    a.validate().unwrap();
    let mut broken = a.clone();
    broken.elements[0][3] = broken.nodes.len();
    assert!(matches!(broken.validate(), Err(MeshError::Inconsistent(_))));
    let mut broken = a.clone();
    broken.face_sets.get_mut("femoral_articular").unwrap()[0].1 = 6;
    assert!(broken.validate().is_err());
    let mut broken = a.clone();
    broken.element_part.pop();
    assert!(broken.validate().is_err());
    let json = serde_json::to_string(&a).unwrap();
    let c: HexMesh = serde_json::from_str(&json).unwrap();
    // serde_json's default float parser may differ in the last ulp
    assert_eq!(a.elements, c.elements);
    assert_eq!(
        (&a.parts, &a.node_sets, &a.face_sets, &a.element_part),
        (&c.parts, &c.node_sets, &c.face_sets, &c.element_part)
    );
    assert_eq!(a.nodes.len(), c.nodes.len());
    for (p, q) in a.nodes.iter().zip(&c.nodes) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() <= 1e-12 * p[k].abs().max(1.0));
        }
    }
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Random anatomy and resolution: the SSM always meshes with positive
        /// Jacobians; other variants either mesh with positive Jacobians or
        /// return a typed error (never panic, never an inverted element).
        #[test]
        fn random_hips_mesh_validly(
            seed in 0u64..1_000_000,
            coverage in 95.0f64..130.0,
            rim in 75.0f64..95.0,
            fossa in 20.0f64..40.0,
            notch in 20.0f64..80.0,
            h in 2.0f64..4.0,
            layers in 1usize..4,
            vi in 0usize..6,
        ) {
            let p = HipParams {
                seed,
                femoral_coverage_deg: coverage,
                rim_deg: rim,
                fossa_deg: fossa,
                notch_width_deg: notch,
                fit_samples: 3000,
                ..HipParams::default()
            };
            let g = synthesize(&p).unwrap();
            let mp = MeshParams { element_size: h, cartilage_layers: layers, bone_layers: 1, ..MeshParams::coarse() };
            let m = mesh_hip(&g, &mp).unwrap();
            prop_assert!(check_quality(&m).is_ok());
            match apply_variant(&g, Variant::ALL[vi], None) {
                Ok(v) => {
                    let m = mesh_hip(&v, &mp).unwrap();
                    let q = check_quality(&m).unwrap();
                    prop_assert!(q.min_scaled_jacobian > 0.2);
                }
                Err(e) => prop_assert!(matches!(e, arthro::geometry::hip::GeometryError::NonPositiveThickness { .. }), "{e}"),
            }
        }
    }
}

#[test]
fn fits_of_mesh_interface_nodes_agree_with_the_sampled_fits() {
    use arthro::geometry::fit::fit_sphere;
    let g = ssm();
    let m = mesh_hip(
        g,
        &MeshParams {
            element_size: 1.5,
            cartilage_layers: 1,
            bone_layers: 1,
            ..MeshParams::coarse()
        },
    )
    .unwrap();
    let pts = |set: &str| {
        m.node_sets[set]
            .iter()
            .map(|&n| m.nodes[n])
            .collect::<Vec<_>>()
    };
    let f = fit_sphere(&pts("femoral_interface")).unwrap();
    let a = fit_sphere(&pts("acetabular_interface")).unwrap();
    println!(
        "mesh-node fits: femur r {:.4} err {:.4}; acetabulum r {:.4} err {:.4}",
        f.radius, f.fit_error, a.radius, a.fit_error
    );
    // same surfaces, different (mesh-node vs area-uniform) sampling
    assert!((f.radius / g.fits.femur_sphere.radius - 1.0).abs() < 0.01);
    assert!((a.radius / g.fits.acetabulum_sphere.radius - 1.0).abs() < 0.01);
    assert!((f.fit_error / g.fits.femur_sphere.fit_error - 1.0).abs() < 0.15);
    assert!((a.fit_error / g.fits.acetabulum_sphere.fit_error - 1.0).abs() < 0.15);
}

#[test]
fn masked_disc_layout_removes_fossa_and_notch_cells() {
    use arthro::mesh::AcetabularLayout;
    let g = ssm();
    let conforming = mesh_hip(g, &MeshParams::coarse()).unwrap();
    let masked = mesh_hip(
        g,
        &MeshParams {
            acetabular_layout: AcetabularLayout::MaskedDisc,
            ..MeshParams::coarse()
        },
    )
    .unwrap();
    check_quality(&masked).unwrap();
    let pid = masked.part_index("acetabular_cartilage").unwrap();
    let count = |m: &HexMesh| m.element_part.iter().filter(|&&p| p == pid).count();
    // both layouts cover the same lunate area: similar element counts
    let ratio = count(&masked) as f64 / count(&conforming) as f64;
    assert!((0.7..1.4).contains(&ratio), "ratio {ratio}");
    // every masked cartilage element centroid is on the lunate
    for (e, el) in masked.elements.iter().enumerate() {
        if masked.element_part[e] != pid {
            continue;
        }
        let c = [0, 1, 2].map(|k| el.iter().map(|&n| masked.nodes[n][k]).sum::<f64>() / 8.0);
        let (psi, phi) = g.frame.acetabular_polar(unit(c));
        assert!(g.lunate.contains(psi, phi), "element {e} off the lunate");
    }
    // the femoral side is unchanged
    let fid = masked.part_index("femoral_cartilage").unwrap();
    let fcount = |m: &HexMesh| m.element_part.iter().filter(|&&p| p == fid).count();
    assert_eq!(fcount(&masked), fcount(&conforming));
}

/// Hollow shells are meshed past the cartilage (`BoneShells::Extended`):
/// the cartilage is the same patch as without the extension (same element
/// count per part, same articular area within the notch's column rounding),
/// every node is used by an element, the bone covers the fossa and notch
/// and reaches the femoral neck, and the shells' held rims are the bones'
/// far edges (femoral at the extent, acetabular at the cup's rim).
#[test]
fn extended_shells_reach_past_the_cartilage() {
    use arthro::mesh::BoneShells;
    let extent = 140f64.to_radians();
    for (h, layers) in [(3.0, 2), (1.05, 4)] {
        let base = MeshParams {
            element_size: h,
            cartilage_layers: layers,
            bone_layers: 1,
            ..MeshParams::coarse()
        };
        let ext = MeshParams {
            bone_shells: BoneShells::Extended {
                femoral_extent: extent,
            },
            ..base
        };
        for v in [Variant::SubjectSpecific, Variant::Sphere] {
            let g = apply_variant(ssm(), v, None).unwrap();
            let (a, b) = (mesh_hip(&g, &base).unwrap(), mesh_hip(&g, &ext).unwrap());
            let (qa, qb) = (check_quality(&a).unwrap(), check_quality(&b).unwrap());
            println!(
                "{:>6} h={h}: elements {} -> {} per part {:?} -> {:?}; min SJ {:.3} -> {:.3}, max AR {:.1} -> {:.1}",
                v.id(),
                qa.n_elements,
                qb.n_elements,
                qa.elements_per_part,
                qb.elements_per_part,
                qa.min_scaled_jacobian,
                qb.min_scaled_jacobian,
                qa.max_aspect_ratio,
                qb.max_aspect_ratio
            );
            assert_eq!(qb.n_inverted, 0);
            assert!(qb.min_scaled_jacobian > 0.3, "{}", qb.min_scaled_jacobian);
            // femoral cartilage: the same disc
            assert_eq!(qa.elements_per_part[0], qb.elements_per_part[0]);
            // bone: more than under the cartilage alone
            for k in [2, 3] {
                assert!(
                    qb.elements_per_part[k] as f64 > 1.2 * qa.elements_per_part[k] as f64,
                    "part {k}"
                );
            }
            // every node belongs to an element (no free, unheld nodes)
            let mut used = vec![false; b.nodes.len()];
            for e in &b.elements {
                for &n in e {
                    used[n] = true;
                }
            }
            assert!(used.iter().all(|&u| u), "orphan nodes");
            // articular faces: the acetabular area within 3 % of the
            // conforming lunate's (notch edges on the nearest columns),
            // the femoral area equal
            let area = |m: &HexMesh, set: &str| -> f64 {
                m.face_sets[set]
                    .iter()
                    .map(|&(e, f)| {
                        let q = HEX_FACES[f as usize].map(|i| m.nodes[m.elements[e][i]]);
                        let d1 = [0, 1, 2].map(|k| q[2][k] - q[0][k]);
                        let d2 = [0, 1, 2].map(|k| q[3][k] - q[1][k]);
                        let c = [
                            d1[1] * d2[2] - d1[2] * d2[1],
                            d1[2] * d2[0] - d1[0] * d2[2],
                            d1[0] * d2[1] - d1[1] * d2[0],
                        ];
                        0.5 * norm(c)
                    })
                    .sum()
            };
            let (fa, fb) = (area(&a, "femoral_articular"), area(&b, "femoral_articular"));
            assert!((fa - fb).abs() < 1e-9 * fa, "femoral {fa} vs {fb}");
            let (aa, ab) = (
                area(&a, "acetabular_articular"),
                area(&b, "acetabular_articular"),
            );
            assert!((ab / aa - 1.0).abs() < 0.03, "acetabular {aa} vs {ab}");
            // held rims: acetabular rim nodes all at the cup's rim angle,
            // femoral rim nodes at the extent about the head axis
            let angle = |p: [f64; 3], axis: [f64; 3]| {
                let u = unit([
                    p[0] - g.frame.joint_centre[0],
                    p[1] - g.frame.joint_centre[1],
                    p[2] - g.frame.joint_centre[2],
                ]);
                (u[0] * axis[0] + u[1] * axis[1] + u[2] * axis[2])
                    .clamp(-1.0, 1.0)
                    .acos()
            };
            for &n in &b.node_sets["acetabular_bone_rim"] {
                let psi = angle(b.nodes[n], g.frame.acetabular_pole);
                assert!((psi - g.lunate.rim).abs() < 1e-6, "acetabular rim at {psi}");
            }
            for &n in &b.node_sets["femoral_bone_rim"] {
                let psi = angle(b.nodes[n], g.femoral_cap.axis);
                assert!((psi - extent).abs() < 1e-6, "femoral rim at {psi}");
            }
            // interface sets stay the cartilage's
            for (set, part) in [("femoral_interface", 0), ("acetabular_interface", 1)] {
                let mut cart = vec![false; b.nodes.len()];
                for (e, el) in b.elements.iter().enumerate() {
                    if b.element_part[e] == part {
                        for &n in el {
                            cart[n] = true;
                        }
                    }
                }
                assert!(b.node_sets[set].iter().all(|&n| cart[n]), "{set}");
                let (na, nb) = (a.node_sets[set].len() as f64, b.node_sets[set].len() as f64);
                assert!((nb / na - 1.0).abs() < 0.03, "{set}: {na} vs {nb}");
            }
        }
    }
}

/// A notch narrower than half an azimuthal column still gets its own
/// column in the extended acetabular shell: bone there, no cartilage (the
/// ring's closing cell must not bridge the notch as cartilage).
#[test]
fn extended_acetabular_shell_keeps_a_narrow_notch_open() {
    let g = synthesize(&HipParams {
        notch_width_deg: 0.5,
        ..HipParams::default()
    })
    .unwrap();
    let (q, _, cartilage) = arthro::mesh::acetabular_shell_quads(&g, 3.0).unwrap();
    let beyond_fossa = g.lunate.fossa + g.lunate.fossa_eccentricity.abs();
    let outer_ring_bone_only = (0..q.quads.len())
        .filter(|&c| {
            let x = q.centroid(c);
            x[0].hypot(x[1]) > beyond_fossa
        })
        .filter(|&c| !cartilage[c])
        .count();
    assert!(outer_ring_bone_only > 0, "the notch column is cartilage");
}
