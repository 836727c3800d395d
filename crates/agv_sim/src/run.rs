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
