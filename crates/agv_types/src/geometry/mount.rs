//! Where each ultrasonic sensor sits and looks (thesis §3.2, figure 3.1a;
//! §4.3, eqs. 4.1–4.2; §6.9), and where it is at a vehicle pose (eq. 4.3).
//!
//! The vehicle frame has its origin at the reference point (the drive-axle
//! centre), `x` forward along the heading and `y` to the vehicle's right,
//! the handedness of the local path frame (crate docs). The four corner
//! sensors: the rear pair `s_r` behind the reference point, the front pair
//! `s_f` ahead of it, each `w/2` out to its side (left at `y = −w/2`),
//! looking straight out of that side (beam at `∓π/2` from the heading,
//! clockwise like θ). The thesis gives no position for the obstacle sensor
//! (§6.17); it sits on the front face level with the front corner sensors
//! (`x = s_f`), on the centre line, looking forward.
//!
//! Invariants: [`SensorMount::of`] is the only derivation of a sensor's
//! place from [`Geometry`]; [`SensorMount::placed`] is eq. 4.3 through
//! [`LocalFrame`], with `libm` trigonometry (module docs of
//! [`crate::geometry`]). Nothing panics; non-finite input gives non-finite
//! output.

use std::f64::consts::FRAC_PI_2;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::config::Geometry;
use crate::frame::{LocalFrame, LocalPose, Pose};
use crate::sensor::{SensorId, Side};

/// A sensor's place and beam in the vehicle frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SensorMount {
    pub sensor: SensorId,
    /// Vehicle-frame `x`: ahead of the reference point (rear sensors
    /// negative, `−s_r`).
    pub forward_m: f64,
    /// Vehicle-frame `y`: to the right of the reference point (left
    /// sensors negative, `−w/2`).
    pub lateral_m: f64,
    /// Beam axis relative to the vehicle heading, clockwise like θ:
    /// `+π/2` right, `−π/2` left, `0` forward.
    pub beam_rad: f64,
}

/// A sensor placed at a vehicle pose, in the global frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorPlacement {
    pub sensor: SensorId,
    /// Global position of the transducer.
    pub x_m: f64,
    pub y_m: f64,
    /// Global beam heading, `θ + beam_rad` wrapped to `[0, 2π)`.
    pub beam_heading_rad: f64,
    /// Global unit vector of the beam: `(cos, sin)` of `θ + beam_rad`
    /// (unwrapped; `libm`).
    pub beam_unit_x: f64,
    pub beam_unit_y: f64,
}

impl SensorMount {
    /// The mount of `sensor` on a vehicle of `geometry` (module docs).
    pub fn of(sensor: SensorId, geometry: &Geometry) -> Self {
        let (s_r, s_f, half_w) =
            (geometry.rear_sensor_offset_m, geometry.front_sensor_offset_m, geometry.width_m / 2.0);
        let (forward_m, lateral_m, beam_rad) = match sensor {
            SensorId::RearLeft => (-s_r, -half_w, -FRAC_PI_2),
            SensorId::FrontLeft => (s_f, -half_w, -FRAC_PI_2),
            SensorId::RearRight => (-s_r, half_w, FRAC_PI_2),
            SensorId::FrontRight => (s_f, half_w, FRAC_PI_2),
            SensorId::Obstacle => (s_f, 0.0, 0.0),
        };
        Self { sensor, forward_m, lateral_m, beam_rad }
    }

    /// The mount of a corner sensor; `None` for the obstacle sensor, whose
    /// forward range is no lateral measurement (§6.17).
    pub fn corner(sensor: SensorId, geometry: &Geometry) -> Option<Self> {
        sensor.side().map(|_| Self::of(sensor, geometry))
    }

    /// Every sensor's mount, in the order of [`SensorId::ALL`].
    pub fn all(geometry: &Geometry) -> [Self; 5] {
        SensorId::ALL.map(|sensor| Self::of(sensor, geometry))
    }

    /// The side the sensor (and the board it measures) is on; `None` for
    /// the obstacle sensor.
    pub fn side(&self) -> Option<Side> {
        self.sensor.side()
    }

    /// The sensor at vehicle pose `pose`: its position by eq. 4.3 with the
    /// vehicle frame at `pose`, and its beam.
    pub fn placed(&self, pose: Pose) -> SensorPlacement {
        let rotation = (libm::sin(pose.heading_rad), libm::cos(pose.heading_rad));
        let at = LocalFrame::at(pose).to_global_rotated(
            rotation,
            LocalPose { x_m: self.forward_m, y_m: self.lateral_m, heading_rad: self.beam_rad },
        );
        let beam_rad = pose.heading_rad + self.beam_rad;
        SensorPlacement {
            sensor: self.sensor,
            x_m: at.x_m,
            y_m: at.y_m,
            beam_heading_rad: at.heading_rad,
            beam_unit_x: libm::cos(beam_rad),
            beam_unit_y: libm::sin(beam_rad),
        }
    }

    /// The along-path offset of the sensor from the reference point at
    /// relative heading θ' (§8.7): `a cos θ' − b sin θ'` (the `x` row of
    /// eq. 4.3 for the mount's `a = forward_m`, `b = lateral_m`).
    pub fn x_offset_m(&self, theta_local_rad: f64) -> f64 {
        self.forward_m * theta_local_rad.cos() - self.lateral_m * theta_local_rad.sin()
    }

    /// The range gradient d(range)/dx of a board parallel to the path when
    /// the vehicle runs at relative heading θ' (§8.6; y to the right grows
    /// by tan θ' per metre): `−tan θ'` for a board on the right, `+tan θ'`
    /// on the left, 0 for the forward-looking obstacle sensor.
    pub fn board_gradient(&self, theta_local_rad: f64) -> f64 {
        self.side().map_or(0.0, |side| side.range_sign() * theta_local_rad.tan())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < EPS
    }

    #[test]
    fn corners_from_the_geometry() {
        let g = Geometry::default();
        let m = SensorMount::all(&g);
        assert_eq!(m.map(|m| m.sensor), SensorId::ALL);
        let rl = SensorMount::of(SensorId::RearLeft, &g);
        assert_eq!((rl.forward_m, rl.lateral_m), (-g.rear_sensor_offset_m, -0.5 * g.width_m));
        let fr = SensorMount::of(SensorId::FrontRight, &g);
        assert_eq!((fr.forward_m, fr.lateral_m), (g.front_sensor_offset_m, 0.5 * g.width_m));
        assert_eq!(fr.beam_rad, FRAC_PI_2);
        assert_eq!(rl.beam_rad, -FRAC_PI_2);
        assert!(SensorMount::corner(SensorId::Obstacle, &g).is_none());
        assert_eq!(SensorMount::corner(SensorId::FrontLeft, &g), Some(m[1]));
        assert_eq!(fr.side(), Some(Side::Right));
    }

    #[test]
    fn rear_and_front_sensors_placed_at_a_known_pose() {
        // Heading 90° (+Y): forward is +Y, the vehicle's right is −X.
        let g = Geometry::default();
        let pose = Pose::new(1.0, 2.0, FRAC_PI_2);
        let fl = SensorMount::of(SensorId::FrontLeft, &g).placed(pose);
        assert!(
            close(fl.x_m, 1.0 + g.width_m / 2.0) && close(fl.y_m, 2.0 + g.front_sensor_offset_m)
        );
        // Looking out of the left side: +X.
        assert!(close(fl.beam_unit_x, 1.0) && close(fl.beam_unit_y, 0.0));
        assert!(close(fl.beam_heading_rad, 0.0));
        let rr = SensorMount::of(SensorId::RearRight, &g).placed(pose);
        assert!(
            close(rr.x_m, 1.0 - g.width_m / 2.0) && close(rr.y_m, 2.0 - g.rear_sensor_offset_m)
        );
        assert!(close(rr.beam_unit_x, -1.0) && close(rr.beam_heading_rad, std::f64::consts::PI));
        let ob = SensorMount::of(SensorId::Obstacle, &g).placed(pose);
        assert!(close(ob.x_m, 1.0) && close(ob.y_m, 2.0 + g.front_sensor_offset_m));
        assert!(close(ob.beam_unit_x, 0.0) && close(ob.beam_unit_y, 1.0));
        // Heading 0: the right sensors sit at +w/2 and look along +Y.
        let rr0 = SensorMount::of(SensorId::RearRight, &g).placed(Pose::new(0.0, 0.0, 0.0));
        assert!(close(rr0.x_m, -g.rear_sensor_offset_m) && close(rr0.y_m, g.width_m / 2.0));
        assert!(close(rr0.beam_unit_y, 1.0));
    }

    #[test]
    fn vehicle_frame_right_is_plus_y_at_heading_zero_and_minus_x_at_ninety() {
        // A point 0.5 m ahead and 0.25 m right (the viewer's old
        // `vehicle_to_global` check).
        let m = SensorMount {
            sensor: SensorId::FrontRight,
            forward_m: 0.5,
            lateral_m: 0.25,
            beam_rad: 0.0,
        };
        let p = m.placed(Pose::new(1.0, 2.0, 0.0));
        assert!(close(p.x_m, 1.5) && close(p.y_m, 2.25));
        let m = SensorMount { forward_m: 1.0, lateral_m: 1.0, ..m };
        let p = m.placed(Pose::new(0.0, 0.0, FRAC_PI_2));
        assert!(close(p.x_m, -1.0) && close(p.y_m, 1.0));
    }

    #[test]
    fn placement_is_eq_4_3_with_libm() {
        // Bit for bit the simulator's historical formula.
        let g = Geometry::default();
        for pose in [Pose::new(0.3, -0.2, 0.0), Pose::new(1.0, 2.0, 1.2), Pose::new(0.0, 0.0, 4.0)]
        {
            for m in SensorMount::all(&g) {
                let p = m.placed(pose);
                let (s, c) = (libm::sin(pose.heading_rad), libm::cos(pose.heading_rad));
                assert_eq!(p.x_m, pose.x_m + c * m.forward_m - s * m.lateral_m);
                assert_eq!(p.y_m, pose.y_m + s * m.forward_m + c * m.lateral_m);
                let axis = pose.heading_rad + m.beam_rad;
                assert_eq!((p.beam_unit_x, p.beam_unit_y), (libm::cos(axis), libm::sin(axis)));
            }
        }
    }

    #[test]
    fn mount_geometry() {
        let m = SensorMount {
            sensor: SensorId::FrontLeft,
            forward_m: 0.8,
            lateral_m: -0.4,
            beam_rad: -FRAC_PI_2,
        };
        assert!((m.x_offset_m(0.0) - 0.8).abs() < 1e-12);
        let th = 10f64.to_radians();
        assert!((m.x_offset_m(th) - (0.8 * th.cos() + 0.4 * th.sin())).abs() < 1e-12);
        assert!((m.board_gradient(th) - th.tan()).abs() < 1e-12);
        let r = SensorMount { sensor: SensorId::FrontRight, ..m };
        assert!((r.board_gradient(th) + th.tan()).abs() < 1e-12);
        let o = SensorMount { sensor: SensorId::Obstacle, ..m };
        assert_eq!(o.board_gradient(th), 0.0);
    }
}
