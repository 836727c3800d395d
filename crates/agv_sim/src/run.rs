//! The closed loop: a [`Driver`] (the guidance core, wired by the lead)
//! turns each control frame into wheel outputs; the [`Rig`] applies them
//! for one interval and returns the next frame.

use agv_types::{ControlFrame, WheelOutput};

use crate::world::{Rig, Truth};

/// The controller side of the loop.
pub trait Driver {
    /// Wheel outputs for the coming interval given the latest frame;
    /// `None` when the run is finished.
    fn step(&mut self, frame: &ControlFrame) -> Option<WheelOutput>;
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSummary {
    /// Intervals stepped (frames produced after the initial frame).
    pub frames: usize,
    /// The driver said it was done (else `max_frames` was reached).
    pub finished: bool,
}

/// Run the loop from the rig's initial frame for at most `max_frames`
/// intervals. `observer` sees each interval's command, the resulting frame
/// and the truth, in order.
pub fn run<D: Driver + ?Sized>(
    rig: &mut Rig,
    driver: &mut D,
    max_frames: usize,
    mut observer: impl FnMut(&WheelOutput, &ControlFrame, &Truth),
) -> RunSummary {
    let mut frame = rig.initial_frame();
    for frames in 0..max_frames {
        let Some(wheels) = driver.step(&frame) else {
            return RunSummary { frames, finished: true };
        };
        let (next, truth) = rig.step(wheels);
        observer(&wheels, &next, &truth);
        frame = next;
    }
    RunSummary { frames: max_frames, finished: false }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::Analytic;
    use crate::world::RigSetup;
    use agv_types::{BoardMap, Pose, VehicleConfig};

    /// Drives straight at 0.2 m/s until the encoders say 1 m.
    struct OneMetre {
        start: Option<u32>,
        k_dr: f64,
        steps_per_s: f64,
    }

    impl Driver for OneMetre {
        fn step(&mut self, frame: &ControlFrame) -> Option<WheelOutput> {
            let start = *self.start.get_or_insert(frame.encoders.left_counter);
            let counts = frame.encoders.left_counter.wrapping_sub(start) as u16;
            (f64::from(counts) * self.k_dr < 1.0).then_some(WheelOutput {
                left_steps_per_s: self.steps_per_s,
                right_steps_per_s: self.steps_per_s,
            })
        }
    }

    #[test]
    fn a_driver_closes_the_loop_on_the_encoders() {
        let vehicle = VehicleConfig::default();
        let k_dr = vehicle.geometry.metres_per_count;
        let steps_per_m =
            200.0 * 36.0 / 7.0 / (std::f64::consts::PI * vehicle.geometry.wheel_diameter_m());
        let setup = RigSetup::ideal(vehicle, BoardMap::default(), Pose::new(0.0, 0.0, 0.0), 1);
        let mut rig = Rig::new(&setup, Box::new(Analytic)).unwrap();
        let mut driver = OneMetre { start: None, k_dr, steps_per_s: 0.2 * steps_per_m };
        let mut last = None;
        let summary = run(&mut rig, &mut driver, 1000, |_, _, t| last = Some(*t));
        assert!(summary.finished);
        // The encoders reach 1 m at ⌈1/k_dr⌉ counts; at 2 cm per interval
        // the driver sees that after ⌈counts·k_dr / 0.02⌉ intervals.
        let counts = (1.0 / k_dr).ceil();
        let intervals = (counts * k_dr / 0.02).ceil();
        assert_eq!(summary.frames as f64, intervals);
        let x = last.unwrap().pose.x_m;
        assert!((x - 0.02 * intervals).abs() < 1e-9, "{x}");
    }
}
