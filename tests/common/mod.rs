//! Shared model builders for the contact verification tests.

#![allow(dead_code)]

pub mod knee;
pub mod thin_layer;

use arthro::fe::mesh::BoxMesh;
use arthro::fe::{ElementBlock, Formulation, Material, Model, PrescribedDisplacement};

/// Graded 1-D coordinates on [0, length]: uniform spacing `h0` on
/// [0, fine], then geometric growth (ratio ≤ `growth`) to `length`.
pub fn graded(h0: f64, fine: f64, length: f64, growth: f64) -> Vec<f64> {
    let mut x = vec![0.0];
    let nf = (fine / h0).round().max(1.0) as usize;
    for i in 1..=nf {
        x.push(i as f64 * fine / nf as f64);
    }
    let mut h = fine / nf as f64;
    while *x.last().unwrap() < length - 1e-12 {
        h *= growth;
        let last = *x.last().unwrap();
        if last + 1.5 * h >= length {
            x.push(length);
        } else {
            x.push(last + h);
        }
    }
    x
}

/// Uniform coordinates `n` divisions on [a, b].
pub fn uniform(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|i| a + (b - a) * i as f64 / n as f64).collect()
}

/// Tensor-product box mesh on the coordinate lines.
pub fn tensor_mesh(cx: &[f64], cy: &[f64], cz: &[f64]) -> BoxMesh {
    BoxMesh::with_map([cx.len() - 1, cy.len() - 1, cz.len() - 1], |i, j, k| {
        [cx[i], cy[j], cz[k]]
    })
}

/// Top faces (face 1, ζ = +1) of the top element layer of `mesh`, with the
/// element indices offset by `first_element` inside `block`.
pub fn top_faces(mesh: &BoxMesh, block: usize, first_element: usize) -> Vec<(usize, usize, usize)> {
    let [nx, ny, nz] = mesh.n;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push((block, first_element + mesh.element(i, j, nz - 1), 1));
        }
    }
    f
}

/// Bottom faces (face 0, ζ = −1) of the bottom element layer.
pub fn bottom_faces(
    mesh: &BoxMesh,
    block: usize,
    first_element: usize,
) -> Vec<(usize, usize, usize)> {
    let [nx, ny, _] = mesh.n;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push((block, first_element + mesh.element(i, j, 0), 0));
        }
    }
    f
}

/// Appends `mesh` as a new block of `model`; returns the node offset.
pub fn add_block(
    model: &mut Model,
    mesh: &BoxMesh,
    name: &str,
    material: Material,
    formulation: Formulation,
) -> usize {
    let off = model.nodes.len();
    model.nodes.extend_from_slice(&mesh.nodes);
    let elements = mesh.elements.iter().map(|e| e.map(|n| n + off)).collect();
    model.blocks.push(ElementBlock {
        name: name.into(),
        elements,
        material,
        formulation,
        modulus_scale: None,
    });
    off
}

/// Prescribes component `c` of `node` to `value` (at λ = 1).
pub fn prescribe(model: &mut Model, node: usize, c: usize, value: f64) {
    model.prescribed.push(PrescribedDisplacement {
        node,
        component: c,
        value,
    });
}

/// Nodes of `mesh` (offset by `off`) whose coordinate `axis` is `value`.
pub fn nodes_at(mesh: &BoxMesh, off: usize, axis: usize, value: f64) -> Vec<usize> {
    mesh.nodes_where(axis, value)
        .into_iter()
        .map(|n| n + off)
        .collect()
}

/// Least-squares fit of p² = c0 + c1 r² over the samples; returns
/// (p0, a) with p0² = c0, a² = −c0/c1 (Hertz profile p0 √(1 − r²/a²)).
pub fn fit_hertz(samples: &[(f64, f64)]) -> (f64, f64) {
    let n = samples.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &(r, p) in samples {
        let (x, y) = (r * r, p * p);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let c1 = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    let c0 = (sy - c1 * sx) / n;
    (c0.sqrt(), (-c0 / c1).sqrt())
}

/// The case `name` of the bundled study at `study` (relative to the crate,
/// or absolute).
pub fn study_case(study: &str, name: &str) -> arthro::study::Case {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(study);
    let src =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let study = arthro::study::check_source(&src).expect("the study checks");
    arthro::study::expand(&study)
        .unwrap()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case `{name}` in {}", path.display()))
}

/// Every node with a prescribed displacement component, once, sorted.
pub fn prescribed_nodes(model: &Model) -> Vec<usize> {
    model
        .prescribed
        .iter()
        .map(|p| p.node)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect()
}

/// Every node of the blocks whose name passes `keep`, once, sorted.
pub fn block_nodes(
    model: &Model,
    keep: impl Fn(&str) -> bool,
) -> std::collections::BTreeSet<usize> {
    model
        .blocks
        .iter()
        .filter(|b| keep(&b.name))
        .flat_map(|b| b.elements.iter().flatten().copied())
        .collect()
}

/// Whether CalculiX's `ccx` is on PATH. Missing under `CI=true` (CI
/// installs it, see `.ci/run`) it panics; otherwise it prints a skip
/// notice and the caller returns.
pub fn ccx_available() -> bool {
    let found = std::process::Command::new("ccx").arg("-v").output().is_ok();
    if !found {
        if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
            panic!(
                "CalculiX `ccx` not found on PATH but CI=true: install it with `apt-get install -y calculix-ccx`"
            );
        }
        eprintln!(
            "SKIP: CalculiX `ccx` not found on PATH; install calculix-ccx to run this cross-check"
        );
    }
    found
}
