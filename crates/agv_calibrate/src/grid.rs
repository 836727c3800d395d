//! The characterisation grid: true perpendicular distance × incidence
//! angle (the axes of tables 4.1 and 4.2). Set-points and pass samples
//! snap to the nearest node within a tolerance; anything else is off-grid
//! and reported, never put into a neighbouring cell.
//!
//! Invariant: both axes are finite and strictly increasing (they come from
//! a loaded `SonarCharacterisation` or are checked by [`Grid::new`]).

use agv_types::calibration::SonarCharacterisation;

/// Axes and snap tolerances.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub distances_m: Vec<f64>,
    pub angles_rad: Vec<f64>,
    /// A sample belongs to a node when within these of it.
    pub snap_distance_m: f64,
    pub snap_angle_rad: f64,
}

/// Default snap tolerance in distance (0.5 cm: the placement accuracy of
/// a "carefully measured" set-point, §4.6.2).
pub const DEFAULT_SNAP_DISTANCE_M: f64 = 0.005;
/// Default snap tolerance in angle (0.25°).
pub const DEFAULT_SNAP_ANGLE_RAD: f64 = 0.25 * std::f64::consts::PI / 180.0;

impl Grid {
    /// A grid from explicit axes; `None` unless both are non-empty, finite,
    /// strictly increasing and the tolerances are positive.
    pub fn new(
        distances_m: Vec<f64>,
        angles_rad: Vec<f64>,
        snap_distance_m: f64,
        snap_angle_rad: f64,
    ) -> Option<Self> {
        let increasing = |v: &[f64]| {
            !v.is_empty() && v.iter().all(|x| x.is_finite()) && v.windows(2).all(|w| w[0] < w[1])
        };
        let ok = increasing(&distances_m)
            && increasing(&angles_rad)
            && snap_distance_m > 0.0
            && snap_angle_rad > 0.0;
        ok.then_some(Self { distances_m, angles_rad, snap_distance_m, snap_angle_rad })
    }

    /// The axes of a characterisation with the default tolerances.
    pub fn of(table: &SonarCharacterisation) -> Self {
        Self {
            distances_m: table.distances_m().to_vec(),
            angles_rad: table.angles_rad().to_vec(),
            snap_distance_m: DEFAULT_SNAP_DISTANCE_M,
            snap_angle_rad: DEFAULT_SNAP_ANGLE_RAD,
        }
    }

    /// The node `(row, column)` within tolerance of `(d, θ)`, if any.
    pub fn snap(&self, distance_m: f64, angle_rad: f64) -> Option<(usize, usize)> {
        let nearest = |axis: &[f64], v: f64, tol: f64| {
            axis.iter()
                .enumerate()
                .map(|(i, a)| (i, (a - v).abs()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|(_, e)| *e <= tol)
                .map(|(i, _)| i)
        };
        Some((
            nearest(&self.distances_m, distance_m, self.snap_distance_m)?,
            nearest(&self.angles_rad, angle_rad.abs(), self.snap_angle_rad)?,
        ))
    }

    pub fn rows(&self) -> usize {
        self.distances_m.len()
    }

    pub fn columns(&self) -> usize {
        self.angles_rad.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snaps_within_tolerance_only() {
        let g = Grid::of(&SonarCharacterisation::pears1989().unwrap());
        assert_eq!(g.rows(), 9);
        assert_eq!(g.columns(), 12);
        assert_eq!(g.snap(0.602, 20.1f64.to_radians()), Some((4, 3)));
        assert_eq!(g.snap(0.61, 20f64.to_radians()), None);
        assert_eq!(g.snap(0.60, 21f64.to_radians()), None);
        assert_eq!(g.snap(0.60, -10f64.to_radians()), Some((4, 1)));
        assert!(Grid::new(vec![0.2, 0.2], vec![0.0], 0.01, 0.01).is_none());
        assert!(Grid::new(vec![0.2], vec![f64::NAN], 0.01, 0.01).is_none());
    }
}
