//! Sparse symmetric linear algebra on top of faer 0.24: an upper-triangular
//! CSC matrix with a fixed pattern and a Cholesky solver whose symbolic
//! factorisation (AMD ordering + elimination tree + supernodes) is computed
//! once per pattern and reused for every numeric factorisation.
//!
//! By default the numeric factorisation and the triangular solves use
//! `Par::Seq`, so their floating-point results do not depend on the rayon
//! pool size. [`CholeskySolver::with_threads`] selects `Par::rayon(n)` with
//! a *fixed* n: faer then splits the work by n, not by the pool, and the
//! test `fe_determinism` checks that the bits are the same in a 1-thread
//! and a 2-thread pool (they may differ from the `Par::Seq` bits).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};

use super::FeError;

/// Upper triangle (row ≤ column) of a symmetric sparse matrix in CSC form.
#[derive(Debug, Clone)]
pub struct SymmetricCsc {
    /// Dimension.
    pub n: usize,
    /// Column pointers (length n + 1).
    pub col_ptr: Vec<usize>,
    /// Sorted row indices per column.
    pub row_idx: Vec<usize>,
    /// Values, same layout as `row_idx`.
    pub values: Vec<f64>,
}

impl SymmetricCsc {
    /// Builds the pattern from, per column, the (unsorted, possibly repeated)
    /// rows ≤ column; every diagonal entry is always present.
    pub fn from_columns(mut cols: Vec<Vec<u32>>) -> Self {
        let n = cols.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::new();
        for (c, rows) in cols.iter_mut().enumerate() {
            rows.push(c as u32);
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend(rows.iter().map(|&r| r as usize));
            col_ptr.push(row_idx.len());
        }
        let nnz = row_idx.len();
        Self {
            n,
            col_ptr,
            row_idx,
            values: vec![0.0; nnz],
        }
    }

    /// Position of entry (row, col) with row ≤ col in `values`.
    pub fn position(&self, row: usize, col: usize) -> Option<usize> {
        let s = self.col_ptr[col];
        let e = self.col_ptr[col + 1];
        self.row_idx[s..e].binary_search(&row).ok().map(|p| s + p)
    }

    /// y = A x using the symmetric (upper-stored) matrix.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.n];
        for c in 0..self.n {
            for p in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.row_idx[p];
                let v = self.values[p];
                y[r] += v * x[c];
                if r != c {
                    y[c] += v * x[r];
                }
            }
        }
        y
    }
}

/// Which numeric factorisation was used.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum FactorKind {
    /// LLᵀ (matrix positive definite).
    Llt,
    /// LDLᵀ fallback (LLᵀ found a non-positive pivot: indefinite tangent).
    Ldlt,
}

/// Cholesky solver with reusable symbolic factorisation.
pub struct CholeskySolver {
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    kind: FactorKind,
    factored: bool,
    /// Number of symbolic factorisations performed.
    pub symbolic_count: usize,
    /// Number of numeric factorisations performed.
    pub numeric_count: usize,
    /// Entries of the factor of the last symbolic analysis.
    pub factor_entries: usize,
    par: Par,
}

impl Default for CholeskySolver {
    fn default() -> Self {
        Self::new()
    }
}

fn sym_ref(a: &SymmetricCsc) -> SymbolicSparseColMatRef<'_, usize> {
    SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx)
}

impl CholeskySolver {
    /// An empty solver; call [`Self::analyze`] before factorising.
    pub fn new() -> Self {
        Self {
            symbolic: None,
            l_values: Vec::new(),
            kind: FactorKind::Llt,
            factored: false,
            symbolic_count: 0,
            numeric_count: 0,
            factor_entries: 0,
            par: Par::Seq,
        }
    }

    /// A solver whose numeric factorisation uses `threads` rayon tasks
    /// (`threads ≤ 1` means `Par::Seq`).
    pub fn with_threads(threads: usize) -> Self {
        let mut s = Self::new();
        if threads > 1 {
            s.par = Par::rayon(threads);
        }
        s
    }

    /// Symbolic analysis of the pattern of `a` (AMD ordering). Must be
    /// repeated only when the pattern changes.
    pub fn analyze(&mut self, a: &SymmetricCsc) -> Result<(), FeError> {
        self.analyze_with(a, None)
    }

    /// Symbolic analysis with a caller-supplied fill-reducing ordering
    /// (`fwd[new] = old`, e.g. from [`nested_dissection`]); `None` = AMD.
    pub fn analyze_with(&mut self, a: &SymmetricCsc, fwd: Option<&[usize]>) -> Result<(), FeError> {
        if let Some(f) = fwd {
            let mut seen = vec![false; a.n];
            if f.len() != a.n
                || f.iter()
                    .any(|&o| o >= a.n || std::mem::replace(&mut seen[o], true))
            {
                return Err(FeError::LinearSolver(
                    "ordering is not a permutation".into(),
                ));
            }
        }
        let inv = fwd.map(|f| {
            let mut inv = vec![0usize; f.len()];
            for (new, &old) in f.iter().enumerate() {
                inv[old] = new;
            }
            inv
        });

        let ord = match (fwd, inv.as_deref()) {
            (Some(f), Some(i)) => {
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(f, i, a.n))
            }
            _ => SymmetricOrdering::Amd,
        };
        let sym = factorize_symbolic_cholesky(
            sym_ref(a),
            Side::Upper,
            ord,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| FeError::LinearSolver(format!("symbolic factorisation failed: {e:?}")))?;
        self.l_values = vec![0.0; sym.len_val()];
        self.factor_entries = sym.len_val();
        self.symbolic = Some(sym);
        self.factored = false;
        self.symbolic_count += 1;
        Ok(())
    }

    /// Numeric factorisation: LLᵀ, and LDLᵀ if LLᵀ meets a non-positive pivot.
    pub fn factorize(&mut self, a: &SymmetricCsc) -> Result<FactorKind, FeError> {
        let sym = self
            .symbolic
            .as_ref()
            .ok_or_else(|| FeError::LinearSolver("factorize called before analyze".into()))?;
        if sym.nrows() != a.n {
            return Err(FeError::LinearSolver(
                "matrix size changed without analyze".into(),
            ));
        }
        if a.values.iter().any(|v| !v.is_finite()) {
            return Err(FeError::LinearSolver("non-finite stiffness entry".into()));
        }
        let mat = SparseColMatRef::new(sym_ref(a), &a.values);
        self.numeric_count += 1;
        self.factored = false;
        let req = sym.factorize_numeric_llt_scratch::<f64>(self.par, Default::default());
        let mut mem = MemBuffer::try_new(req)
            .map_err(|_| FeError::LinearSolver("out of memory (LLT workspace)".into()))?;
        let llt = sym.factorize_numeric_llt(
            &mut self.l_values,
            mat,
            Side::Upper,
            Default::default(),
            self.par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        if llt.is_ok() {
            self.kind = FactorKind::Llt;
            self.factored = true;
            return Ok(FactorKind::Llt);
        }
        let req = sym.factorize_numeric_ldlt_scratch::<f64>(self.par, Default::default());
        let mut mem = MemBuffer::try_new(req)
            .map_err(|_| FeError::LinearSolver("out of memory (LDLT workspace)".into()))?;
        let ldlt = sym.factorize_numeric_ldlt(
            &mut self.l_values,
            mat,
            Side::Upper,
            Default::default(),
            self.par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        match ldlt {
            Ok(_) => {
                if self.l_values.iter().any(|v| !v.is_finite()) {
                    return Err(FeError::LinearSolver(
                        "singular stiffness matrix (LDLT produced non-finite values); \
                         check that every rigid-body mode is constrained"
                            .into(),
                    ));
                }
                self.kind = FactorKind::Ldlt;
                self.factored = true;
                Ok(FactorKind::Ldlt)
            }
            Err(e) => Err(FeError::LinearSolver(format!(
                "singular stiffness matrix ({e:?}); check that every rigid-body mode is constrained"
            ))),
        }
    }

    /// Solves A x = b in place (b overwritten by x).
    pub fn solve_in_place(&self, b: &mut [f64]) -> Result<(), FeError> {
        let sym = self
            .symbolic
            .as_ref()
            .ok_or_else(|| FeError::LinearSolver("solve before analyze".into()))?;
        if !self.factored {
            return Err(FeError::LinearSolver("solve before factorize".into()));
        }
        let n = b.len();
        if n != sym.nrows() {
            return Err(FeError::LinearSolver(format!(
                "right-hand side has {n} entries for a {} × {} matrix",
                sym.nrows(),
                sym.nrows()
            )));
        }
        let req = sym.solve_in_place_scratch::<f64>(1, Par::Seq);
        let mut mem = MemBuffer::try_new(req)
            .map_err(|_| FeError::LinearSolver("out of memory (solve workspace)".into()))?;
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        match self.kind {
            FactorKind::Llt => LltRef::new(sym, &self.l_values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                MemStack::new(&mut mem),
            ),
            FactorKind::Ldlt => LdltRef::new(sym, &self.l_values).solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                MemStack::new(&mut mem),
            ),
        }
        if b.iter().any(|v| !v.is_finite()) {
            return Err(FeError::LinearSolver(
                "solution is not finite (singular matrix)".into(),
            ));
        }
        Ok(())
    }
}

/// Geometric nested-dissection ordering of the unknowns of `a`: the set is
/// split at the median of its longest coordinate extent, the nodes of one
/// half adjacent to the other half form the separator, which is numbered
/// last; recursion down to 128 unknowns. `coords[i]` is the position of
/// unknown i (non-finite = no position, numbered at the very end, e.g.
/// rigid-body dofs). Returns `fwd` with `fwd[new] = old`.
pub fn nested_dissection(a: &SymmetricCsc, coords: &[[f64; 3]]) -> Vec<usize> {
    let n = a.n;
    // full adjacency from the upper pattern
    let mut deg = vec![0usize; n + 1];
    for c in 0..n {
        for &r in &a.row_idx[a.col_ptr[c]..a.col_ptr[c + 1]] {
            if r != c {
                deg[r] += 1;
                deg[c] += 1;
            }
        }
    }
    let mut ptr = vec![0usize; n + 1];
    for i in 0..n {
        ptr[i + 1] = ptr[i] + deg[i];
    }
    let mut fill = ptr.clone();
    let mut adj = vec![0usize; ptr[n]];
    for c in 0..n {
        for &r in &a.row_idx[a.col_ptr[c]..a.col_ptr[c + 1]] {
            if r != c {
                adj[fill[r]] = c;
                fill[r] += 1;
                adj[fill[c]] = r;
                fill[c] += 1;
            }
        }
    }
    let ok = |i: usize| {
        coords
            .get(i)
            .is_some_and(|p| p.iter().all(|v| v.is_finite()))
    };
    let mut order = Vec::with_capacity(n);
    let free: Vec<usize> = (0..n).filter(|&i| ok(i)).collect();
    let mut side = vec![0u8; n]; // scratch: 1 = left, 2 = right
    let mut stack: Vec<(Vec<usize>, usize)> = Vec::new();
    // iterative post-order: (set, state) — state 0 = split, 1 = emit separator
    let mut seps: Vec<Vec<usize>> = Vec::new();
    stack.push((free, 0));
    while let Some((set, state)) = stack.pop() {
        if state == 1 {
            if let Some(s) = seps.pop() {
                order.extend(s);
            }
            continue;
        }
        if set.len() <= 128 {
            order.extend(set);
            continue;
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &i in &set {
            for d in 0..3 {
                lo[d] = lo[d].min(coords[i][d]);
                hi[d] = hi[d].max(coords[i][d]);
            }
        }
        let axis = (0..3)
            .max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y])))
            .unwrap_or(0);
        let mut sorted = set;
        sorted.sort_by(|&x, &y| coords[x][axis].total_cmp(&coords[y][axis]).then(x.cmp(&y)));
        let mid = sorted.len() / 2;
        // keep unknowns with equal coordinate on the same side
        let split = coords[sorted[mid]][axis];
        let (mut left, mut right): (Vec<usize>, Vec<usize>) =
            sorted.iter().partition(|&&i| coords[i][axis] < split);
        if left.is_empty() || right.is_empty() {
            left = sorted[..mid].to_vec();
            right = sorted[mid..].to_vec();
        }
        for &i in &left {
            side[i] = 1;
        }
        for &i in &right {
            side[i] = 2;
        }
        let (sep, left_in): (Vec<usize>, Vec<usize>) = left
            .iter()
            .partition(|&&i| adj[ptr[i]..ptr[i + 1]].iter().any(|&j| side[j] == 2));
        for &i in left.iter().chain(right.iter()) {
            side[i] = 0;
        }
        seps.push(sep);
        stack.push((Vec::new(), 1));
        stack.push((right, 0));
        stack.push((left_in, 0));
    }
    order.extend((0..n).filter(|&i| !ok(i)));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laplacian(n: usize, shift: f64) -> SymmetricCsc {
        let mut cols = vec![Vec::new(); n];
        for (c, col) in cols.iter_mut().enumerate() {
            if c > 0 {
                col.push((c - 1) as u32);
            }
        }
        let mut a = SymmetricCsc::from_columns(cols);
        for c in 0..n {
            let p = a.position(c, c).unwrap();
            a.values[p] = 2.0 + shift;
            if c > 0 {
                let p = a.position(c - 1, c).unwrap();
                a.values[p] = -1.0;
            }
        }
        a
    }

    #[test]
    fn llt_solves_and_reuses_symbolic() {
        let mut a = laplacian(50, 0.0);
        let mut s = CholeskySolver::new();
        s.analyze(&a).unwrap();
        for shift in [0.0, 0.5, 1.0] {
            for c in 0..a.n {
                let p = a.position(c, c).unwrap();
                a.values[p] = 2.0 + shift;
            }
            assert_eq!(s.factorize(&a).unwrap(), FactorKind::Llt);
            let x: Vec<f64> = (0..a.n).map(|i| (i as f64 * 0.3).sin()).collect();
            let mut b = a.mul_vec(&x);
            s.solve_in_place(&mut b).unwrap();
            for i in 0..a.n {
                assert!((b[i] - x[i]).abs() < 1e-10);
            }
        }
        assert_eq!(s.symbolic_count, 1);
        assert_eq!(s.numeric_count, 3);
    }

    #[test]
    fn nested_dissection_is_a_permutation_and_solves() {
        let mut a = laplacian(300, 0.1);
        let coords: Vec<[f64; 3]> = (0..300)
            .map(|i| {
                if i == 7 {
                    [f64::NAN; 3]
                } else {
                    [i as f64, 0.0, 0.0]
                }
            })
            .collect();
        let fwd = nested_dissection(&a, &coords);
        let mut seen = vec![false; 300];
        for &o in &fwd {
            assert!(!seen[o]);
            seen[o] = true;
        }
        assert_eq!(*fwd.last().unwrap(), 7);
        for c in 0..a.n {
            let p = a.position(c, c).unwrap();
            a.values[p] = 2.1;
        }
        let mut s = CholeskySolver::new();
        s.analyze_with(&a, Some(&fwd)).unwrap();
        s.factorize(&a).unwrap();
        let x: Vec<f64> = (0..a.n).map(|i| (i as f64).cos()).collect();
        let mut b = a.mul_vec(&x);
        s.solve_in_place(&mut b).unwrap();
        assert!(b.iter().zip(&x).all(|(u, v)| (u - v).abs() < 1e-10));
        assert!(s.analyze_with(&a, Some(&fwd[1..])).is_err());
    }

    #[test]
    fn indefinite_falls_back_to_ldlt() {
        let mut a = laplacian(20, 0.0);
        let p = a.position(5, 5).unwrap();
        a.values[p] = -3.0;
        let mut s = CholeskySolver::new();
        s.analyze(&a).unwrap();
        assert_eq!(s.factorize(&a).unwrap(), FactorKind::Ldlt);
        let x: Vec<f64> = (0..a.n).map(|i| i as f64).collect();
        let mut b = a.mul_vec(&x);
        s.solve_in_place(&mut b).unwrap();
        for i in 0..a.n {
            assert!((b[i] - x[i]).abs() < 1e-9);
        }
    }
}
