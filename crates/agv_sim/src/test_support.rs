//! An analytic characterisation for the tests, shaped like Tables
//! 4.1/4.2 (DESIGN.md): visible up to 1 m; the beam half-angle narrows
//! linearly from 40° at 0.2 m to 15° at 1 m; the offset grows with range
//! (4 cm at 0.2 m to 8.5 cm at 1 m, head-on) and with angle, approaching
//! one pulse length (16.85 cm) at the edge of visibility; σ_filtered grows
//! from 0.5 mm to 2 mm with range and doubles at the beam edge.

use crate::sonar::Characterisation;

#[derive(Debug, Clone, Copy)]
pub struct Analytic;

impl Analytic {
    pub fn max_angle_rad(range_m: f64) -> f64 {
        let r = range_m.clamp(0.2, 1.0);
        (40.0 - 25.0 * (r - 0.2) / 0.8_f64).to_radians()
    }

    fn inside(range_m: f64, incidence_rad: f64) -> Option<f64> {
        if !(0.05..=1.0).contains(&range_m)
            || !(0.0..=Self::max_angle_rad(range_m)).contains(&incidence_rad)
        {
            return None;
        }
        Some(incidence_rad / Self::max_angle_rad(range_m))
    }
}

impl Characterisation for Analytic {
    fn offset_m(&self, range_m: f64, incidence_rad: f64) -> Option<f64> {
        let edge = Self::inside(range_m, incidence_rad)?;
        let head_on = 0.04 + 0.045 * (range_m.clamp(0.2, 1.0) - 0.2) / 0.8;
        Some(head_on + (0.1685 - head_on) * edge.powi(4))
    }

    fn sigma_filtered_m(&self, range_m: f64, incidence_rad: f64) -> Option<f64> {
        let edge = Self::inside(range_m, incidence_rad)?;
        Some((0.0005 + 0.0015 * (range_m.clamp(0.2, 1.0) - 0.2) / 0.8) * (1.0 + edge * edge))
    }
}
