//! Direct FFD (Hsu, Hughes, Kaufman 1992) for the moved rows only.
//!
//! For the k moved data points with rows A_s of A (k × m over the m control points they touch)
//! and displacements Δd_s, the control change is the minimum-norm solution
//! Δp = A_sᵀ (A_s A_sᵀ)⁻¹ Δd_s (SEED-NOTES §8). It meets the targets exactly when A_s has full
//! row rank (k ≤ m). When more points move than control points they touch (k > m: a palm
//! pressed flat on a fine surface), A_s A_sᵀ is singular and the same pseudo-inverse is
//! Δp = (A_sᵀ A_s)⁻¹ A_sᵀ Δd_s, the least-squares fit; we then solve the m × m system instead.
//! Both are the pseudo-inverse A_s⁺ Δd_s; we apply it through nalgebra's symmetric
//! eigen-decomposition of the smaller Gram matrix (k × k or m × m), truncating its spectrum so
//! nearly dependent rows cannot fling control points away (see TRUNCATE). With the cut-off,
//! targets are met exactly when the moved rows are well conditioned (σ_min > cut-off · σ_max).

use crate::ClayError;
use handclay_geometry::mesh::Point;
use handclay_geometry::sparse::Csr;
use nalgebra::DMatrix;

/// Default relative singular-value cut-off (config `solver.truncate`). Without one, control
/// points that the moved rows reach only with tiny weights, or rows a lattice cell cannot tell
/// apart, are flung far to fit what they can barely reach (a 3 mm fingertip press then raised
/// the top face by 12 mm). Eigenvalues of the Gram matrix are dropped below its square.
pub const TRUNCATE: f64 = 0.1;

/// Which of the two equivalent systems was solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum System {
    /// k × k: A_s A_sᵀ (targets met exactly).
    Rows,
    /// m × m: A_sᵀ A_s (least squares: more moved points than control points they touch).
    Columns,
}

/// The control-point change of one direct-FFD solve.
#[derive(Clone, Debug, Default)]
pub struct ControlDelta {
    pub columns: Vec<u32>,
    pub delta: Vec<Point>,
}

/// Reusable scratch for solving.
#[derive(Clone, Debug)]
pub struct DirectFfd {
    slot: Vec<u32>,
    /// Relative singular-value cut-off (TRUNCATE unless changed).
    pub truncate: f64,
}

impl Default for DirectFfd {
    fn default() -> Self {
        DirectFfd {
            slot: Vec::new(),
            truncate: TRUNCATE,
        }
    }
}

impl DirectFfd {
    pub fn with_truncate(truncate: f64) -> Self {
        DirectFfd {
            slot: Vec::new(),
            truncate,
        }
    }

    /// Solves for moved rows `rows` with displacements `delta` (same length).
    pub fn solve(
        &mut self,
        a: &Csr,
        rows: &[u32],
        delta: &[Point],
    ) -> Result<(ControlDelta, System), ClayError> {
        assert_eq!(rows.len(), delta.len());
        if self.slot.len() != a.cols {
            self.slot = vec![u32::MAX; a.cols];
        }
        // The m columns the moved rows touch, in first-seen order.
        let mut columns: Vec<u32> = Vec::new();
        for &r in rows {
            for (c, _) in a.row(r as usize) {
                if self.slot[c as usize] == u32::MAX {
                    self.slot[c as usize] = columns.len() as u32;
                    columns.push(c);
                }
            }
        }
        let (k, m) = (rows.len(), columns.len());
        // Pseudo-inverse through the eigen-decomposition of the smaller Gram matrix, with the
        // spectrum truncated below (truncate · σ_max)².
        let cut = self.truncate.powi(2);
        let (dp, system) = if k <= m {
            let mut b = DMatrix::<f64>::zeros(k, m);
            for (i, &r) in rows.iter().enumerate() {
                for (c, w) in a.row(r as usize) {
                    b[(i, self.slot[c as usize] as usize)] = w;
                }
            }
            let mut d = DMatrix::<f64>::zeros(k, 3);
            for (i, v) in delta.iter().enumerate() {
                for j in 0..3 {
                    d[(i, j)] = v[j];
                }
            }
            let y = pinv_gram_apply(&b * b.transpose(), &d, cut)?;
            (b.transpose() * y, System::Rows)
        } else {
            // Many moved rows (a palm): accumulate A_sᵀA_s and A_sᵀΔd row by row from the
            // sparse rows (~20 entries each) instead of forming the dense k × m block.
            let mut g = DMatrix::<f64>::zeros(m, m);
            let mut rhs = DMatrix::<f64>::zeros(m, 3);
            for (&r, v) in rows.iter().zip(delta) {
                for (ca, wa) in a.row(r as usize) {
                    let sa = self.slot[ca as usize] as usize;
                    for (cb, wb) in a.row(r as usize) {
                        g[(sa, self.slot[cb as usize] as usize)] += wa * wb;
                    }
                    for j in 0..3 {
                        rhs[(sa, j)] += wa * v[j];
                    }
                }
            }
            (pinv_gram_apply(g, &rhs, cut)?, System::Columns)
        };
        for &c in &columns {
            self.slot[c as usize] = u32::MAX;
        }
        let delta = (0..m)
            .map(|i| Point::new(dp[(i, 0)], dp[(i, 1)], dp[(i, 2)]))
            .collect();
        Ok((ControlDelta { columns, delta }, system))
    }
}

/// G⁺ · rhs for a symmetric positive semi-definite G, dropping eigenvalues below
/// `truncate` · λ_max.
fn pinv_gram_apply(
    g: DMatrix<f64>,
    rhs: &DMatrix<f64>,
    truncate: f64,
) -> Result<DMatrix<f64>, ClayError> {
    let n = g.nrows();
    let eig = g.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    if !(lmax > 0.0 && lmax.is_finite()) {
        return Err(ClayError::Singular { n });
    }
    let cut = truncate * lmax;
    let v = &eig.eigenvectors;
    let mut y = v.transpose() * rhs;
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        let s = if l > cut { 1.0 / l } else { 0.0 };
        for j in 0..y.ncols() {
            y[(i, j)] *= s;
        }
    }
    Ok(v * y)
}
