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
    let mut collector = Collector::with_echoes(&input.passages, &input.echo_truth);
    replay(input, &overrides, Window::default(), &mut [&mut collector], &mut |_, _| {})?;
    Ok(collector.observations)
}
