//! Structured hexahedral mesh generation (boxes and layered slabs), used by
//! the tests and benchmarks and handy for the runner's synthetic studies.

/// A structured box mesh of `nx × ny × nz` hexahedra on
/// [0, lx] × [0, ly] × [0, lz], nodes numbered x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxMesh {
    /// Node coordinates.
    pub nodes: Vec<[f64; 3]>,
    /// Elements in C3D8 order.
    pub elements: Vec<[usize; 8]>,
    /// Divisions.
    pub n: [usize; 3],
}

impl BoxMesh {
    /// Builds the mesh with uniform spacing.
    pub fn new(n: [usize; 3], size: [f64; 3]) -> Self {
        Self::with_map(n, |i, j, k| {
            [
                size[0] * i as f64 / n[0] as f64,
                size[1] * j as f64 / n[1] as f64,
                size[2] * k as f64 / n[2] as f64,
            ]
        })
    }

    /// Builds the mesh with node positions given by `pos(i, j, k)`.
    pub fn with_map(n: [usize; 3], pos: impl Fn(usize, usize, usize) -> [f64; 3]) -> Self {
        let [nx, ny, nz] = n;
        let mut nodes = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
        for k in 0..=nz {
            for j in 0..=ny {
                for i in 0..=nx {
                    nodes.push(pos(i, j, k));
                }
            }
        }
        let id = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
        let mut elements = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    elements.push([
                        id(i, j, k),
                        id(i + 1, j, k),
                        id(i + 1, j + 1, k),
                        id(i, j + 1, k),
                        id(i, j, k + 1),
                        id(i + 1, j, k + 1),
                        id(i + 1, j + 1, k + 1),
                        id(i, j + 1, k + 1),
                    ]);
                }
            }
        }
        Self { nodes, elements, n }
    }

    /// Node index of grid point (i, j, k).
    pub fn node(&self, i: usize, j: usize, k: usize) -> usize {
        i + (self.n[0] + 1) * (j + (self.n[1] + 1) * k)
    }

    /// Element index of cell (i, j, k).
    pub fn element(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }

    /// Nodes whose coordinate `axis` equals `value` (within 1e-12 relative).
    pub fn nodes_where(&self, axis: usize, value: f64) -> Vec<usize> {
        let tol = 1e-12 * (1.0 + value.abs());
        (0..self.nodes.len())
            .filter(|&a| (self.nodes[a][axis] - value).abs() <= tol)
            .collect()
    }
}
