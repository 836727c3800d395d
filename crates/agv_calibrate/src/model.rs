//! A monotone model of the offset surface (thesis §4.6.4, figure 4.4).
//!
//! The offset `measured − true` grows as the echo weakens, with range and
//! with incidence angle (§4.6.4: "offset errors are also a function of
//! range and orientation"; the detection point moves through the 1 ms
//! pulse as the amplitude drops). The model is the weighted least-squares
//! surface that is non-decreasing along every row (angle) and every
//! column (distance) of the grid — two-dimensional isotonic regression —
//! computed by Dykstra's alternating projections, each projection a
//! weighted pool-adjacent-violators pass over the measured cells of a row
//! or a column. Weights are `1/SE²` of the cell means, so the model moves
//! a cell only where the data break monotonicity by more than their
//! precision.
//!
//! Holes inside the measured region (a missing cell with measured cells
//! on both sides in its row, else in its column) are then filled by
//! linear interpolation of the model along that line, so the core's
//! interpolation (§8.8) never meets a gap inside the region. Nothing is
//! extrapolated: cells outside the region stay missing.
//!
//! *Choice*: isotonic rather than a parametric smooth surface — the
//! thesis gives no functional form, and the offsets rise steeply towards
//! the edge of visibility (up to one pulse, 16.85 cm), which low-order
//! polynomials do not follow. The model is piecewise (not everywhere
//! differentiable); it is exactly the raw table wherever the raw table is
//! already monotone.

/// One grid of optional values, `[row][column]`.
pub type Grid2 = Vec<Vec<Option<f64>>>;

/// Weighted pool-adjacent-violators: the non-decreasing sequence closest
/// to `y` in weighted least squares.
pub fn pava(y: &[f64], w: &[f64]) -> Vec<f64> {
    // Blocks of (mean, weight, length).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::with_capacity(y.len());
    for (&v, &wt) in y.iter().zip(w) {
        blocks.push((v, wt, 1));
        while blocks.len() > 1 {
            let n = blocks.len();
            let (b, a) = (blocks[n - 1], blocks[n - 2]);
            if a.0 <= b.0 {
                break;
            }
            let wsum = a.1 + b.1;
            let mean = if wsum > 0.0 { (a.0 * a.1 + b.0 * b.1) / wsum } else { 0.5 * (a.0 + b.0) };
            blocks.truncate(n - 2);
            blocks.push((mean, wsum, a.2 + b.2));
        }
    }
    blocks.into_iter().flat_map(|(m, _, n)| std::iter::repeat_n(m, n)).collect()
}

/// Project `x` onto row-monotone (`by_rows`) or column-monotone sequences
/// over the present cells.
fn project(x: &Grid2, w: &Grid2, by_rows: bool) -> Grid2 {
    let mut out = x.clone();
    let rows = x.len();
    let cols = x.first().map_or(0, |r| r.len());
    let lines = if by_rows { rows } else { cols };
    for line in 0..lines {
        let cells: Vec<(usize, usize)> = if by_rows {
            (0..cols).map(|k| (line, k)).collect()
        } else {
            (0..rows).map(|r| (r, line)).collect()
        };
        let present: Vec<(usize, usize, f64, f64)> = cells
            .into_iter()
            .filter_map(|(r, k)| {
                let v = x.get(r)?.get(k).copied().flatten()?;
                let wt = w.get(r)?.get(k).copied().flatten()?;
                Some((r, k, v, wt))
            })
            .collect();
        let y: Vec<f64> = present.iter().map(|p| p.2).collect();
        let wt: Vec<f64> = present.iter().map(|p| p.3).collect();
        for (p, v) in present.iter().zip(pava(&y, &wt)) {
            if let Some(cell) = out.get_mut(p.0).and_then(|row| row.get_mut(p.1)) {
                *cell = Some(v);
            }
        }
    }
    out
}

fn combine(a: &Grid2, b: &Grid2, f: impl Fn(f64, f64) -> f64) -> Grid2 {
    a.iter()
        .zip(b)
        .map(|(ra, rb)| ra.iter().zip(rb).map(|(x, y)| Some(f((*x)?, (*y)?))).collect())
        .collect()
}

/// The weighted 2-D isotonic regression of `values` (non-decreasing in
/// row and column index), by Dykstra's algorithm; missing cells stay
/// missing. `weights` must be present (and positive) where `values` is.
pub fn isotonic_2d(values: &Grid2, weights: &Grid2) -> Grid2 {
    let zero: Grid2 = values.iter().map(|r| r.iter().map(|c| c.map(|_| 0.0)).collect()).collect();
    let (mut x, mut p, mut q) = (values.clone(), zero.clone(), zero);
    for _ in 0..10_000 {
        let u = project(&combine(&x, &p, |a, b| a + b), weights, true);
        p = combine(&combine(&x, &p, |a, b| a + b), &u, |a, b| a - b);
        let next = project(&combine(&u, &q, |a, b| a + b), weights, false);
        q = combine(&combine(&u, &q, |a, b| a + b), &next, |a, b| a - b);
        let change = x
            .iter()
            .flatten()
            .zip(next.iter().flatten())
            .filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).abs()))
            .fold(0.0, f64::max);
        x = next;
        if change < 1e-12 {
            break;
        }
    }
    x
}

/// Fill the holes of `grid` that have present cells on both sides in
/// their row (else in their column), linearly in the axis values.
pub fn fill_interior(grid: &Grid2, distances: &[f64], angles: &[f64]) -> Grid2 {
    let mut out = grid.clone();
    let rows = grid.len();
    let cols = grid.first().map_or(0, |r| r.len());
    let at = |r: usize, k: usize| grid.get(r).and_then(|row| row.get(k)).copied().flatten();
    let lerp = |x0: f64, v0: f64, x1: f64, v1: f64, x: f64| v0 + (x - x0) / (x1 - x0) * (v1 - v0);
    for r in 0..rows {
        for k in 0..cols {
            if at(r, k).is_some() {
                continue;
            }
            let left = (0..k).rev().find_map(|j| Some((j, at(r, j)?)));
            let right = (k + 1..cols).find_map(|j| Some((j, at(r, j)?)));
            let up = (0..r).rev().find_map(|i| Some((i, at(i, k)?)));
            let down = (r + 1..rows).find_map(|i| Some((i, at(i, k)?)));
            let value = match (left, right, up, down) {
                (Some((j0, v0)), Some((j1, v1)), _, _) => {
                    Some(lerp(angles[j0], v0, angles[j1], v1, angles[k]))
                }
                (_, _, Some((i0, v0)), Some((i1, v1))) => {
                    Some(lerp(distances[i0], v0, distances[i1], v1, distances[r]))
                }
                _ => None,
            };
            if let Some(cell) = out.get_mut(r).and_then(|row| row.get_mut(k)) {
                *cell = value;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pava_pools_violators_by_weight() {
        assert_eq!(pava(&[1.0, 2.0, 3.0], &[1.0; 3]), vec![1.0, 2.0, 3.0]);
        assert_eq!(pava(&[1.0, 3.0, 2.0], &[1.0, 1.0, 1.0]), vec![1.0, 2.5, 2.5]);
        let v = pava(&[1.0, 3.0, 2.0], &[1.0, 3.0, 1.0]);
        assert!((v[1] - 2.75).abs() < 1e-12 && v[1] == v[2]);
        assert_eq!(pava(&[3.0, 2.0, 1.0], &[1.0; 3]), vec![2.0; 3]);
    }

    #[test]
    fn isotonic_keeps_monotone_data_and_repairs_violations() {
        let g: Grid2 =
            vec![vec![Some(1.0), Some(2.0), None], vec![Some(1.5), Some(3.0), Some(4.0)]];
        let w: Grid2 = g.iter().map(|r| r.iter().map(|c| c.map(|_| 1.0)).collect()).collect();
        assert_eq!(isotonic_2d(&g, &w), g);
        // A cell below its upper neighbour in the column.
        let bad: Grid2 = vec![vec![Some(1.0), Some(3.0)], vec![Some(2.0), Some(2.0)]];
        let wb: Grid2 = vec![vec![Some(1.0); 2]; 2];
        let m = isotonic_2d(&bad, &wb);
        for row in &m {
            assert!(row[0].unwrap() <= row[1].unwrap() + 1e-9);
        }
        for (upper, lower) in m[0].iter().zip(&m[1]) {
            assert!(upper.unwrap() <= lower.unwrap() + 1e-9);
        }
        assert!((m[0][1].unwrap() - 2.5).abs() < 1e-6, "{m:?}");
        assert!(m[0][0] == Some(1.0) && m[1][0] == Some(2.0));
    }

    #[test]
    fn fills_interior_holes_only() {
        let g: Grid2 = vec![
            vec![Some(1.0), None, Some(3.0), None],
            vec![None, Some(2.0), None, None],
            vec![Some(5.0), None, None, None],
        ];
        let f = fill_interior(&g, &[0.2, 0.3, 0.4], &[0.0, 1.0, 2.0, 3.0]);
        assert_eq!(f[0][1], Some(2.0));
        assert!((f[1][0].unwrap() - 3.0).abs() < 1e-12); // column fill between 1 and 5
        assert_eq!(f[0][3], None); // beyond the row's last measurement
        assert_eq!(f[1][2], None);
        assert_eq!(f[2][1], None);
    }
}
