//! Time of flight → range (thesis §3.4.1, §4.6.1, §6.17, §8.3).
//!
//! The rig starts a timer at each transmit and reads it at the *first*
//! echo only (§6.17: later reflections are ignored, so [`SonarEcho`] holds
//! at most one time of flight). Range is half the out-and-back path:
//! `r = (ticks / f_timer) · V_s / 2` ([`crate::sound`], the one
//! conversion). Readings below 10 cm are ignored (§6.17 (1), §8.3: transmit
//! noise coupled onto the receive line) and readings beyond the usable
//! range (§4.6.1: ≈ 2 m) are rejected. The forward sensor is a "soft
//! bumper": below 50 cm it flags an obstacle (§6.17 (3)).
//!
//! Invariant: every function returns a finite, positive range or a typed
//! [`RangeRejection`]; nothing panics on any input.

use agv_types::SonarEcho;
use agv_types::config::SonarConfig;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::sound::{ticks_to_s, tof_s_to_range_m};

/// Why an echo yields no usable range.
#[derive(Debug, Clone, Copy, PartialEq, Error, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum RangeRejection {
    #[error("no echo before the next transmit")]
    NoEcho,
    #[error("range {range_m} m is below the {min_m} m noise floor (6.17)")]
    TooClose { range_m: f64, min_m: f64 },
    #[error("range {range_m} m is beyond the usable {max_m} m (4.6.1)")]
    TooFar { range_m: f64, max_m: f64 },
    #[error("speed of sound {speed_m_s} m/s is not a finite positive number")]
    BadSpeedOfSound { speed_m_s: f64 },
}

/// Converts raw echoes to ranges with the configured limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranger {
    pub timer_tick_hz: f64,
    pub min_range_m: f64,
    pub max_range_m: f64,
    pub obstacle_range_m: f64,
}

impl Ranger {
    pub fn from_config(cfg: &SonarConfig) -> Self {
        Self {
            timer_tick_hz: cfg.timer_tick_hz,
            min_range_m: cfg.min_range_m,
            max_range_m: cfg.max_range_m,
            obstacle_range_m: cfg.obstacle_range_m,
        }
    }

    /// Range of the first echo of `echo`, in metres.
    pub fn range_m(
        &self,
        echo: &SonarEcho,
        speed_of_sound_m_s: f64,
    ) -> Result<f64, RangeRejection> {
        let ticks = echo.tof_ticks.ok_or(RangeRejection::NoEcho)?;
        self.range_of_ticks_m(ticks, speed_of_sound_m_s)
    }

    /// Range for a raw time of flight in timer ticks.
    pub fn range_of_ticks_m(
        &self,
        tof_ticks: u32,
        speed_of_sound_m_s: f64,
    ) -> Result<f64, RangeRejection> {
        if !(speed_of_sound_m_s.is_finite() && speed_of_sound_m_s > 0.0) {
            return Err(RangeRejection::BadSpeedOfSound { speed_m_s: speed_of_sound_m_s });
        }
        // Out and back: half the path travelled during the time of flight.
        let range_m =
            tof_s_to_range_m(ticks_to_s(tof_ticks, self.timer_tick_hz), speed_of_sound_m_s);
        if range_m.is_nan() || range_m < self.min_range_m {
            return Err(RangeRejection::TooClose { range_m, min_m: self.min_range_m });
        }
        if range_m > self.max_range_m {
            return Err(RangeRejection::TooFar { range_m, max_m: self.max_range_m });
        }
        Ok(range_m)
    }

    /// The obstacle flag of the front sensor (§6.17 (3)): true when a valid
    /// reading lies below the obstacle range. Rejected readings (no echo,
    /// transmit noise below 10 cm) never raise it.
    pub fn is_obstacle(&self, range: Result<f64, RangeRejection>) -> bool {
        matches!(range, Ok(r) if r < self.obstacle_range_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::SensorId;

    fn ranger() -> Ranger {
        Ranger::from_config(&SonarConfig::default())
    }

    fn echo(t: Option<u32>) -> SonarEcho {
        SonarEcho { stamp_ns: 0, sensor: SensorId::Obstacle, tof_ticks: t }
    }

    #[test]
    fn one_metre_at_337_m_s() {
        // 2 m of path at 337 m/s = 5.9347 ms = 4747.8 ticks of 0.8 MHz.
        let ticks = (2.0 / 337.0 * 800_000.0_f64).round() as u32;
        let r = ranger().range_m(&echo(Some(ticks)), 337.0).unwrap();
        assert!((r - 1.0).abs() < 337.0 / 800_000.0, "{r}");
    }

    #[test]
    fn rejections_are_typed() {
        let g = ranger();
        assert_eq!(g.range_m(&echo(None), 337.0), Err(RangeRejection::NoEcho));
        assert!(matches!(g.range_m(&echo(Some(100)), 337.0), Err(RangeRejection::TooClose { .. })));
        assert!(matches!(g.range_m(&echo(Some(0)), 337.0), Err(RangeRejection::TooClose { .. })));
        assert!(matches!(
            g.range_m(&echo(Some(u32::MAX)), 337.0),
            Err(RangeRejection::TooFar { .. })
        ));
        for v in [f64::NAN, 0.0, -337.0, f64::INFINITY] {
            assert!(matches!(
                g.range_m(&echo(Some(3000)), v),
                Err(RangeRejection::BadSpeedOfSound { .. })
            ));
        }
    }

    #[test]
    fn ten_centimetre_floor_is_inclusive_above() {
        let g = ranger();
        // 0.10 m needs 474.78 ticks: 474 is below, 475 above the floor.
        assert!(g.range_of_ticks_m(474, 337.0).is_err());
        assert!(g.range_of_ticks_m(475, 337.0).is_ok());
    }

    #[test]
    fn obstacle_flag_below_half_a_metre() {
        let g = ranger();
        assert!(g.is_obstacle(Ok(0.49)));
        assert!(!g.is_obstacle(Ok(0.50)));
        assert!(!g.is_obstacle(Err(RangeRejection::NoEcho)));
        assert!(!g.is_obstacle(g.range_of_ticks_m(100, 337.0)));
    }
}
