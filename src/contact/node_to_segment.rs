//! Building a [`NodeToSegment`] pair from two surfaces, moving it into
//! contact (initial overclosure, seating, closing the gap of a rigid side),
//! pairing each slave node with its closest master point, and the pair's
//! per-node and per-face results.

use super::*;

/// Signed ray parameter t with p + t·d on triangle (a, b, c), if any
/// (Möller–Trumbore; t may be negative).
fn ray_triangle(p: &Vec3, d: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> Option<f64> {
    let e1 = b - a;
    let e2 = c - a;
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() <= 1e-14 * e1.norm() * e2.norm() {
        return None;
    }
    let s = p - a;
    let u = s.dot(&h) / det;
    let q = s.cross(&e1);
    let v = d.dot(&q) / det;
    let tol = 1e-9;
    if u < -tol || v < -tol || u + v > 1.0 + tol {
        return None;
    }
    Some(e2.dot(&q) / det)
}

/// The translation t solving the seating normal equations `A t = b`
/// (`A = Σ w n nᵀ`) in the directions the gaps constrain: eigen-directions
/// with eigenvalue ≤ 1e-6 of the largest are left alone. `None` when `A`
/// is zero (nothing paired).
pub fn least_squares_translation(
    a: &nalgebra::Matrix3<f64>,
    b: &nalgebra::Vector3<f64>,
) -> Option<nalgebra::Vector3<f64>> {
    let eig = a.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if lmax == 0.0 {
        return None;
    }
    let mut t = nalgebra::Vector3::zeros();
    for i in 0..3 {
        let l = eig.eigenvalues[i];
        if l > 1e-6 * lmax {
            let v = eig.eigenvectors.column(i);
            t += v * (v.dot(b) / l);
        }
    }
    Some(t)
}

impl NodeToSegment {
    /// Contact of `slave` faces against `master` faces of `model`.
    pub fn new(
        model: &Model,
        slave: &[HexFace],
        master: &[HexFace],
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        let s = Surface::from_faces(model, slave)?;
        let m = Surface::from_faces(model, master)?;
        let modulus = match (s.effective_modulus(model), m.effective_modulus(model)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Self::from_surfaces(model, s, m, modulus, params)
    }

    /// As [`NodeToSegment::new`] with prebuilt surfaces; `modulus` is the E
    /// used by [`Penalty::Scaled`] when it gives none.
    pub fn from_surfaces(
        model: &Model,
        slave: Surface,
        master: Surface,
        modulus: Option<f64>,
        params: &ContactParameters,
    ) -> Result<Self, ContactError> {
        check_augmentation(&params.augmentation)?;
        if !(params.edge_taper.is_finite() && (0.0..=2.0).contains(&params.edge_taper)) {
            return Err(ContactError::InvalidParameter(format!(
                "edge taper must be in [0, 2] (got {})",
                params.edge_taper
            )));
        }
        let x0 = current_positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()]);
        if slave.nodes.last().is_some_and(|&n| n >= model.nodes.len())
            || master.nodes.last().is_some_and(|&n| n >= model.nodes.len())
        {
            return Err(ContactError::InvalidSurface(
                "surface node out of range".into(),
            ));
        }
        let hs = slave.mean_edge_length(&x0);
        let hm = master.mean_edge_length(&x0);
        let penalty = resolve_penalty(&params.penalty, modulus, hs)?;
        let search_radius = match params.search_radius {
            Some(r) => check_pos("search radius", r)?,
            None => check_pos("master edge length", hm)?,
        };
        let pattern_margin = match params.pattern_margin {
            Some(r) if r >= 0.0 && r.is_finite() => r,
            Some(r) => {
                return Err(ContactError::InvalidParameter(format!(
                    "pattern margin must be finite and ≥ 0 (got {r})"
                )));
            }
            None => 0.5 * hs,
        };
        let mk = |s: &Surface, m: &Surface, w: f64| Pass {
            areas: s.nodal_geometry(&x0).areas,
            slave: s.clone(),
            master: m.clone(),
            weight: w,
        };
        let passes = match params.passes {
            Passes::One => vec![mk(&slave, &master, 1.0)],
            Passes::TwoHalf => vec![mk(&slave, &master, 0.5), mk(&master, &slave, 0.5)],
        };
        let multipliers = passes
            .iter()
            .map(|p| vec![0.0; p.slave.nodes.len()])
            .collect();
        Ok(Self {
            passes,
            penalty,
            augmentation: params.augmentation,
            search_radius,
            pattern_margin,
            max_penetration: hs.max(hm),
            n_nodes: model.nodes.len(),
            multipliers: Mutex::new(Multipliers::new(multipliers)),
            shift: None,
            smooth_normals: params.smooth_normals,
            edge_taper: params.edge_taper,
            convex_tangent: params.convex_tangent,
            offsets: None,
        })
    }

    /// The penalty ε in use.
    pub fn penalty(&self) -> f64 {
        self.penalty
    }

    /// Translates the given nodes (e.g. all nodes of a rigid femur) by
    /// `shift` in every contact evaluation: the geometric pre-contact
    /// closure of [`force_control`] for meshed rigid bodies.
    pub fn set_rigid_shift(
        &mut self,
        nodes: &[usize],
        shift: [f64; 3],
    ) -> Result<(), ContactError> {
        let mut mask = vec![false; self.n_nodes];
        for &n in nodes {
            *mask.get_mut(n).ok_or_else(|| {
                ContactError::InvalidSurface(format!("shifted node {n} out of range"))
            })? = true;
        }
        if shift.iter().any(|v| !v.is_finite()) {
            return Err(ContactError::InvalidParameter("non-finite shift".into()));
        }
        self.shift = Some((mask, shift));
        Ok(())
    }

    /// Strain-free removal of initial overclosures (the "adjust" option of
    /// commercial codes): every slave node that penetrates the master in
    /// the reference configuration — e.g. by the faceting of two curved
    /// surfaces that touch, ~h²/8R — gets that penetration subtracted from
    /// its gap from now on, so it starts exactly in contact instead of
    /// preloaded. Returns the largest removed overclosure. Call after any
    /// rigid shift. Applied to a real overlap (e.g. two constant-thickness
    /// layers on independently shaped bones) it amounts to thinning the
    /// cartilage locally by the overlap.
    pub fn adjust_initial_overclosure(&mut self, model: &Model) -> Result<f64, ContactError> {
        self.offsets = None;
        let x = self
            .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
            .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
        let ev = self.evaluate(&x);
        let mut worst = 0.0f64;
        let off: Vec<Vec<f64>> = ev
            .iter()
            .map(|e| {
                e.iter()
                    .map(|ek| {
                        let g = ek.hit.map_or(0.0, |h| h.gap.min(0.0));
                        worst = worst.max(-g);
                        g
                    })
                    .collect()
            })
            .collect();
        self.offsets = Some(off);
        Ok(worst)
    }

    /// Seats the slave side by a rigid translation (applied as a rigid shift,
    /// see [`NodeToSegment::set_rigid_shift`]): the t that best closes the
    /// joint space in the least-squares sense, min Σ A_s (g_s + t·n_s)² over
    /// the paired slave nodes (reference configuration, tributary areas
    /// A_s, normals n_s from master to slave). For two equal spheres about
    /// offset centres it makes them concentric; for surfaces already in
    /// contact it is ≈ 0. Repeated while the pairing changes (at most 4
    /// times). Directions the gaps do not constrain (a singular 3×3 normal
    /// matrix) are left alone. Returns the total translation.
    pub fn seat(&mut self, model: &Model) -> Result<[f64; 3], ContactError> {
        let nodes = self.passes[0].slave.nodes.clone();
        let mut total = Vec3::zeros();
        for _ in 0..4 {
            let x = self
                .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
                .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
            let ev = self.evaluate(&x);
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut b = Vec3::zeros();
            for (e, &w) in ev[0].iter().zip(&self.passes[0].areas) {
                if let Some(h) = e.hit {
                    let w = w * h.weight;
                    a += w * h.normal * h.normal.transpose();
                    b -= w * h.gap * h.normal;
                }
            }
            let Some(t) = least_squares_translation(&a, &b) else {
                break;
            };
            total += t;
            let old = self.shift.as_ref().map_or([0.0; 3], |s| s.1);
            self.set_rigid_shift(&nodes, [old[0] + t[0], old[1] + t[1], old[2] + t[2]])?;
            if t.norm() <= 1e-9 * (1.0 + total.norm()) {
                break;
            }
        }
        Ok([total[0], total[1], total[2]])
    }

    /// Mean edge length of the first pass's slave quads in the reference
    /// configuration (the mesh size h of the contact surface).
    pub fn slave_edge_length(&self, model: &Model) -> f64 {
        let x = current_positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()]);
        self.passes[0].slave.mean_edge_length(&x)
    }

    /// Number of augmented-Lagrangian updates performed at λ = 1.
    pub fn final_updates(&self) -> usize {
        self.multipliers.lock().map_or(0, |g| g.updates_at_end())
    }

    /// A warning when the augmented Lagrangian stopped at its update limit
    /// with the largest penetration `max_penetration` still above its gap
    /// tolerance: the pressures are then the limit's, not converged ones.
    pub fn update_limit_warning(&self, max_penetration: f64) -> Option<String> {
        let aug = self.augmentation?;
        (self.final_updates() >= aug.max_updates && max_penetration > aug.gap_tolerance).then(
            || {
                format!(
                    "the augmented Lagrangian stopped at its limit of {} updates with a penetration of {:.2e} mm above the gap tolerance {:.2e} mm; the contact pressures near that node are not converged",
                    aug.max_updates, max_penetration, aug.gap_tolerance
                )
            },
        )
    }

    /// Stiffness of one average contact node of the first pass, ε·mean(A_s)
    /// (force/length); the scale for [`GroundingSpring::automatic`].
    pub fn node_stiffness(&self) -> f64 {
        let a = &self.passes[0].areas;
        self.penalty * a.iter().sum::<f64>() / a.len().max(1) as f64
    }

    /// Pre-contact closure for a meshed rigid side (e.g. the femur): finds
    /// the translation t along `direction` of the `moving` side (its
    /// surface nodes) that brings the two surfaces into first contact, in
    /// the reference configuration, and adds t·d̂ to the rigid shift (see
    /// [`NodeToSegment::set_rigid_shift`]). Every node of each surface is
    /// cast as a ray along the relative motion onto the other surface's
    /// quads (split into two triangles, Möller–Trumbore; exact for flat
    /// quads, O(warp) otherwise — the remaining sub-element gap is closed
    /// by the load step itself), counting only faces that face the
    /// motion; hits more than ½ element behind a node are ignored (far
    /// faces behind it). Returns t (negative: the sides overlapped slightly
    /// and were backed off).
    pub fn close_gap_along(
        &mut self,
        model: &Model,
        moving: Side,
        direction: [f64; 3],
    ) -> Result<f64, ContactError> {
        let d = Vec3::from(direction);
        let l = d.norm();
        if !(l.is_finite() && l > 0.0) {
            return Err(ContactError::InvalidParameter(
                "gap-closure direction must be a non-zero finite vector".into(),
            ));
        }
        let d = d / l;
        let x = self
            .positions(&model.nodes, &vec![[0.0; 3]; model.nodes.len()])
            .map_err(|e| ContactError::StateMismatch(e.to_string()))?;
        let pass = &self.passes[0];
        // relative motion of the slave side with respect to the master
        let ds = if moving == Side::Slave { d } else { -d };
        let mut best: Option<f64> = None;
        for (from, onto, dir) in [
            (&pass.slave, &pass.master, ds),
            (&pass.master, &pass.slave, -ds),
        ] {
            for q in &onto.quads {
                for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                    let (a, b, c) = (x[tri[0]], x[tri[1]], x[tri[2]]);
                    let n = (b - a).cross(&(c - a));
                    if n.dot(&dir) >= 0.0 {
                        continue; // face does not face the incoming side
                    }
                    for &s in &from.nodes {
                        if let Some(t) = ray_triangle(&x[s], &dir, &a, &b, &c)
                            && t >= -0.5 * self.max_penetration
                            && best.is_none_or(|bb| t < bb)
                        {
                            best = Some(t);
                        }
                    }
                }
            }
        }
        let t = best.ok_or_else(|| {
            ContactError::InvalidParameter(
                "moving along the direction, the surfaces never meet".into(),
            )
        })?;
        let nodes = match moving {
            Side::Slave => pass.slave.nodes.clone(),
            Side::Master => pass.master.nodes.clone(),
        };
        let old = self.shift.as_ref().map_or([0.0; 3], |s| s.1);
        let mut mask = self
            .shift
            .take()
            .map_or_else(|| vec![false; self.n_nodes], |s| s.0);
        for &n in &nodes {
            mask[n] = true;
        }
        self.shift = Some((mask, [0, 1, 2].map(|i| old[i] + t * d[i])));
        Ok(t)
    }

    pub(super) fn positions(
        &self,
        reference: &[[f64; 3]],
        u: &[[f64; 3]],
    ) -> Result<Vec<Vec3>, FeError> {
        if reference.len() != self.n_nodes || u.len() != self.n_nodes {
            return Err(ContactError::StateMismatch(format!(
                "{} nodes in the state, {} in the contact definition",
                u.len(),
                self.n_nodes
            ))
            .into());
        }
        let mut x = current_positions(reference, u);
        if let Some((mask, s)) = &self.shift {
            let s = Vec3::from(*s);
            for (xi, &m) in x.iter_mut().zip(mask) {
                if m {
                    *xi += s;
                }
            }
        }
        Ok(x)
    }

    /// Master nodal normals of every pass at `x` (only when smoothing).
    pub(super) fn master_normals(&self, x: &[Vec3]) -> Vec<Option<Vec<Vec3>>> {
        self.passes
            .iter()
            .map(|pass| {
                self.smooth_normals
                    .then(|| pass.master.nodal_geometry(x).normals)
            })
            .collect()
    }

    pub(super) fn evaluate(&self, x: &[Vec3]) -> Vec<Vec<Eval>> {
        self.evaluate_with(x, &self.master_normals(x))
    }

    /// [`NodeToSegment::evaluate`] with the master nodal normals `mn`
    /// (from [`NodeToSegment::master_normals`] at `x`) already computed.
    pub(super) fn evaluate_with(&self, x: &[Vec3], mn: &[Option<Vec<Vec3>>]) -> Vec<Vec<Eval>> {
        self.passes
            .iter()
            .enumerate()
            .map(|(pi, pass)| {
                let xq = pass.master.quad_positions(x);
                let grid = BucketGrid::build(&xq, self.search_radius);
                let spheres =
                    search::bounding_spheres(&xq, &pass.master.boundary_edge, self.edge_taper);
                let normals = pass.slave.nodal_geometry(x).normals;
                let offsets = self.offsets.as_ref().map(|o| &o[pi]);
                pass.slave
                    .nodes
                    .par_iter()
                    .zip(normals.par_iter())
                    .enumerate()
                    .map(|(k, (&s, ns))| {
                        let mut hit = closest_master(
                            &pass.master,
                            &xq,
                            &grid,
                            &spheres,
                            &x[s],
                            ns,
                            self.edge_taper,
                        );
                        if let Some(h) = hit.as_mut() {
                            if let Some(nn) = &mn[pi] {
                                let ql = pass.master.quad_local[h.quad];
                                let corner = [nn[ql[0]], nn[ql[1]], nn[ql[2]], nn[ql[3]]];
                                let (n, g) = smoothed_pairing(&h.projection, &x[s], &corner);
                                h.normal = n;
                                h.gap = g;
                            }
                            if let Some(o) = offsets {
                                h.gap -= o[k];
                            }
                        }
                        Eval { hit }
                    })
                    .collect()
            })
            .collect()
    }

    /// Contact results at displacements `u` (e.g. `Solution::displacements`).
    pub fn results(&self, model: &Model, u: &[[f64; 3]]) -> Result<Vec<ContactResult>, FeError> {
        let x = self.positions(&model.nodes, u)?;
        let ev = self.evaluate(&x);
        let mult = self
            .multipliers
            .lock()
            .map_err(|_| FeError::LinearSolver("poisoned contact state".into()))?;
        let mut out = Vec::new();
        for (pi, pass) in self.passes.iter().enumerate() {
            let mut slave = Vec::with_capacity(pass.slave.nodes.len());
            let mut face_f = vec![Vec3::zeros(); pass.master.quads.len()];
            let mut hit_face = vec![false; pass.master.quads.len()];
            let mut total = Vec3::zeros();
            let (mut area, mut area0, mut pmax, mut pen) = (0.0, 0.0, 0.0f64, 0.0f64);
            let cur = pass.slave.nodal_geometry(&x).areas;
            for (k, (&s, e)) in pass.slave.nodes.iter().zip(&ev[pi]).enumerate() {
                let a = pass.areas[k];
                let (gap, p, f, face) = match e.hit {
                    Some(h) => {
                        let t = (mult[pi][k] - self.penalty * h.gap).max(0.0);
                        let p = h.weight * t;
                        let mut f = pass.weight * p * a * h.normal;
                        if h.weight < 1.0 && t > 0.0 {
                            // the band's conservative part on the slave node
                            let rb = self.band_residual(&x, s, pass, h.quad, pass.weight * a, t);
                            f -= Vec3::new(rb[0], rb[1], rb[2]);
                        }
                        face_f[h.quad] -= f;
                        hit_face[h.quad] |= p > 0.0;
                        (h.gap, p, f, Some(h.quad))
                    }
                    None => (f64::INFINITY, 0.0, Vec3::zeros(), None),
                };
                total += f;
                let pc = if cur[k] > 0.0 { p * a / cur[k] } else { 0.0 };
                if p > 0.0 {
                    area += cur[k];
                    area0 += a;
                }
                pmax = pmax.max(pc);
                pen = pen.max(-gap);
                slave.push(SlaveNodeResult {
                    node: s,
                    gap,
                    pressure: pc,
                    nominal_pressure: p,
                    area: a,
                    current_area: cur[k],
                    force: [f[0], f[1], f[2]],
                    master_face: face,
                });
            }
            let xq = pass.master.quad_positions(&x);
            let master = (0..pass.master.quads.len())
                .filter(|&q| hit_face[q])
                .map(|q| {
                    let c = xq[q];
                    let ar = 0.5 * (c[2] - c[0]).cross(&(c[3] - c[1])).norm();
                    let f = face_f[q];
                    MasterFaceResult {
                        face: q,
                        force: [f[0], f[1], f[2]],
                        pressure: if ar > 0.0 { f.norm() / ar } else { 0.0 },
                        area: ar,
                    }
                })
                .collect();
            out.push(ContactResult {
                slave,
                master,
                total_force: [total[0], total[1], total[2]],
                contact_area: area,
                reference_contact_area: area0,
                max_pressure: pmax,
                max_penetration: pen.max(0.0),
            });
        }
        Ok(out)
    }

    /// Total force the master side exerts on the slave side (first-pass
    /// orientation), summed over the passes.
    pub fn total_force(&self, model: &Model, u: &[[f64; 3]]) -> Result<[f64; 3], FeError> {
        let mut t = [0.0; 3];
        for (k, r) in self.results(model, u)?.iter().enumerate() {
            // the second pass's slave is the first pass's master
            let sg = if k == 0 { 1.0 } else { -1.0 };
            for (ti, fi) in t.iter_mut().zip(&r.total_force) {
                *ti += sg * fi;
            }
        }
        Ok(t)
    }
}
