//! One validation run: a log replayed with a variant into a
//! [`Collector`](crate::collect::Collector).
//!
//! Invariant: a pure function of (log records, variant, build); nothing
//! is written. (Replay checks the baseline against the recorded on-board
//! states as it always does; a variant changes them on purpose.)

use agv_replay::{LogInput, Overrides, ReplayError, Window, replay};

use crate::collect::{Collector, Observations};
use crate::variant::Variant;

/// Replay `input` with `variant` and collect what it claimed.
pub fn observe(input: &LogInput, variant: &Variant) -> Result<Observations, ReplayError> {
    let overrides = Overrides { set: variant.set.clone(), ..Overrides::default() };
    let mut collector =
        Collector::with_truth(&input.passages, &input.echo_truth, input.rig.as_ref());
    // The claim the truth-free scatter check tests: the characterisation
    // the core compensates with (a log whose tables do not load was
    // refused by replay's set-up already).
    if let Ok(c) = agv_types::calibration::Calibration::from_record(&input.run.calibration) {
        collector = collector.with_characterisation(c.characterisation);
    }
    replay(input, &overrides, Window::default(), &mut [&mut collector], &mut |_, _| {})?;
    Ok(collector.observations)
}
