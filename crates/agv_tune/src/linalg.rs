//! Small dense linear algebra for the normal equations (at most 3
//! unknowns): symmetric inverse with a conditioning check.
//!
//! Invariant: an inverse is returned only when the matrix, scaled to unit
//! diagonal, has a reciprocal condition (smallest over largest
//! eigenvalue) of at least `min_rcond`; otherwise `None`.

/// Inverse of the symmetric 2×2 matrix `[[a, b], [b, c]]`, or `None` when
/// it is not positive definite or is ill-conditioned.
pub fn inverse_2x2(a: f64, b: f64, c: f64, min_rcond: f64) -> Option<[[f64; 2]; 2]> {
    if !(a > 0.0 && c > 0.0 && a.is_finite() && b.is_finite() && c.is_finite()) {
        return None;
    }
    // Correlation form: eigenvalues 1 ± |ρ|.
    let rho = b / (a * c).sqrt();
    let rcond = (1.0 - rho.abs()) / (1.0 + rho.abs());
    if rcond.is_nan() || rcond < min_rcond {
        return None;
    }
    let det = a * c - b * b;
    Some([[c / det, -b / det], [-b / det, a / det]])
}

/// Reciprocal condition of `[[a, b], [b, c]]` scaled to unit diagonal.
pub fn rcond_2x2(a: f64, b: f64, c: f64) -> f64 {
    if !(a > 0.0 && c > 0.0) {
        return 0.0;
    }
    let rho = (b / (a * c).sqrt()).abs();
    (1.0 - rho) / (1.0 + rho)
}

/// `J C Jᵀ` for a 3×3 `J` and a symmetric 3×3 `C`.
pub fn sandwich(j: &[[f64; 3]; 3], c: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut jc = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            jc[r][k] = (0..3).map(|m| j[r][m] * c[m][k]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            out[r][k] = (0..3).map(|m| jc[r][m] * j[k][m]).sum();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_conditioning() {
        let inv = inverse_2x2(4.0, 1.0, 3.0, 1e-12).unwrap();
        let id = [4.0 * inv[0][0] + inv[1][0], 4.0 * inv[0][1] + inv[1][1]];
        assert!((id[0] - 1.0).abs() < 1e-12 && id[1].abs() < 1e-12);
        assert!(inverse_2x2(1.0, 1.0, 1.0, 1e-12).is_none());
        assert!(inverse_2x2(1.0, 0.0, -1.0, 1e-12).is_none());
        assert!((rcond_2x2(1.0, 0.0, 5.0) - 1.0).abs() < 1e-15);
    }
}
