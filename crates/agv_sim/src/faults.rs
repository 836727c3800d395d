//! Injected faults: encoder and sonar dropouts, static obstacles, people
//! crossing between a board and the vehicle, and the error of the initial
//! pose estimate.
//!
//! Invariants: every fault is a pure function of time (and the fixed
//! scenario data), so a run stays a pure function of (scenario, seed).
//! Time windows are half-open, `[start_s, end_s)`, in seconds from the
//! start of the run.

use agv_types::config::{Issues, Validate};
use agv_types::{Pose, SensorId};
use serde::{Deserialize, Serialize};

use crate::encoders::Wheel;
use crate::sonar::{Face, Reflector};

/// A half-open time window `[start_s, end_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub start_s: f64,
    pub end_s: f64,
}

impl Window {
    pub fn contains(&self, t_s: f64) -> bool {
        self.start_s <= t_s && t_s < self.end_s
    }

    /// True when the window overlaps `(from_s, to_s]`.
    pub fn overlaps(&self, from_s: f64, to_s: f64) -> bool {
        self.start_s < to_s && from_s < self.end_s
    }

    pub fn validate(&self, i: &mut Issues) {
        i.non_negative("start_s", self.start_s);
        i.finite("end_s", self.end_s);
        if self.end_s <= self.start_s {
            i.push("end_s", format!("must be after start_s ({})", self.start_s));
        }
    }
}

/// An encoder counter freezes for a time window (pulses lost).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderDropout {
    pub wheel: Wheel,
    pub start_s: f64,
    pub end_s: f64,
}

impl EncoderDropout {
    pub fn window(&self) -> Window {
        Window { start_s: self.start_s, end_s: self.end_s }
    }
}

/// A sensor returns no echo for a time window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SonarDropout {
    pub sensor: SensorId,
    pub start_s: f64,
    pub end_s: f64,
}

impl SonarDropout {
    pub fn window(&self) -> Window {
        Window { start_s: self.start_s, end_s: self.end_s }
    }
}

/// A static obstacle: a flat face from `(x0, y0)` to `(x1, y1)`, or a post
/// of `radius_m` at `(x0, y0)` when both ends coincide.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub x0_m: f64,
    pub y0_m: f64,
    pub x1_m: f64,
    pub y1_m: f64,
    #[serde(default)]
    pub radius_m: f64,
}

impl Obstacle {
    pub fn reflector(&self) -> Reflector {
        if self.x0_m == self.x1_m && self.y0_m == self.y1_m {
            Reflector::Cylinder { centre: (self.x0_m, self.y0_m), radius_m: self.radius_m }
        } else {
            Reflector::Face(Face::segment((self.x0_m, self.y0_m), (self.x1_m, self.y1_m)))
        }
    }
}

/// A person (a cylinder of `radius_m`) walking at constant velocity from
/// `(from_x_m, from_y_m)` to `(to_x_m, to_y_m)` during the window, absent
/// outside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Crossing {
    pub from_x_m: f64,
    pub from_y_m: f64,
    pub to_x_m: f64,
    pub to_y_m: f64,
    #[serde(default = "default_person_radius_m")]
    pub radius_m: f64,
    pub start_s: f64,
    pub end_s: f64,
}

fn default_person_radius_m() -> f64 {
    0.2
}

impl Crossing {
    pub fn window(&self) -> Window {
        Window { start_s: self.start_s, end_s: self.end_s }
    }

    /// The person at time `t_s`, if present.
    pub fn reflector_at(&self, t_s: f64) -> Option<Reflector> {
        if !self.window().contains(t_s) {
            return None;
        }
        let f = (t_s - self.start_s) / (self.end_s - self.start_s);
        Some(Reflector::Cylinder {
            centre: (
                self.from_x_m + f * (self.to_x_m - self.from_x_m),
                self.from_y_m + f * (self.to_y_m - self.from_y_m),
            ),
            radius_m: self.radius_m,
        })
    }
}

/// Error of the initial pose *estimate* relative to the true initial pose
/// (§8.10.2 starts the vehicle misaligned); the sim only reports it, the
/// guidance core is initialised with true pose + this error.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseError {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

impl PoseError {
    /// `true_pose` + this error, heading wrapped into `[0, 2π)`.
    pub fn apply(&self, true_pose: Pose) -> Pose {
        Pose {
            x_m: true_pose.x_m + self.x_m,
            y_m: true_pose.y_m + self.y_m,
            heading_rad: agv_types::angle::wrap_two_pi(true_pose.heading_rad + self.heading_rad),
        }
    }
}

/// All injected faults of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    pub encoder_dropouts: Vec<EncoderDropout>,
    pub sonar_dropouts: Vec<SonarDropout>,
    pub obstacles: Vec<Obstacle>,
    pub crossings: Vec<Crossing>,
}

impl Faults {
    /// Is `wheel`'s counter frozen at any time in `(from_s, to_s]`?
    pub fn encoder_frozen(&self, wheel: Wheel, from_s: f64, to_s: f64) -> bool {
        self.encoder_dropouts.iter().any(|d| d.wheel == wheel && d.window().overlaps(from_s, to_s))
    }

    /// Is `sensor` silent at `t_s`?
    pub fn sonar_silent(&self, sensor: SensorId, t_s: f64) -> bool {
        self.sonar_dropouts.iter().any(|d| d.sensor == sensor && d.window().contains(t_s))
    }

    /// Obstacle and person reflectors present at `t_s`.
    pub fn reflectors_at(&self, t_s: f64) -> impl Iterator<Item = Reflector> + '_ {
        self.obstacles
            .iter()
            .map(Obstacle::reflector)
            .chain(self.crossings.iter().filter_map(move |c| c.reflector_at(t_s)))
    }
}

impl Validate for Faults {
    fn validate(&self, i: &mut Issues) {
        for (k, d) in self.encoder_dropouts.iter().enumerate() {
            i.section(&format!("encoder_dropouts[{k}]"), |i| d.window().validate(i));
        }
        for (k, d) in self.sonar_dropouts.iter().enumerate() {
            i.section(&format!("sonar_dropouts[{k}]"), |i| d.window().validate(i));
        }
        for (k, o) in self.obstacles.iter().enumerate() {
            i.section(&format!("obstacles[{k}]"), |i| {
                for (name, v) in
                    [("x0_m", o.x0_m), ("y0_m", o.y0_m), ("x1_m", o.x1_m), ("y1_m", o.y1_m)]
                {
                    i.finite(name, v);
                }
                i.non_negative("radius_m", o.radius_m);
            });
        }
        for (k, c) in self.crossings.iter().enumerate() {
            i.section(&format!("crossings[{k}]"), |i| {
                for (name, v) in [
                    ("from_x_m", c.from_x_m),
                    ("from_y_m", c.from_y_m),
                    ("to_x_m", c.to_x_m),
                    ("to_y_m", c.to_y_m),
                ] {
                    i.finite(name, v);
                }
                i.positive("radius_m", c.radius_m);
                c.window().validate(i);
            });
        }
    }
}

impl Validate for PoseError {
    fn validate(&self, i: &mut Issues) {
        i.finite("x_m", self.x_m);
        i.finite("y_m", self.y_m);
        i.in_range("heading_rad", self.heading_rad, -std::f64::consts::PI, std::f64::consts::PI);
    }
}
