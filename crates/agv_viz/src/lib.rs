//! The Rerun replay sink of agvtool — the only crate that knows Rerun.
//!
//! [`RerunSink`] implements [`agv_replay::Sink`]: it streams a replayed
//! run to a spawned viewer ([`RerunSink::spawn`]), to a running one over
//! gRPC ([`RerunSink::connect`]) or to an `.rrd` file
//! ([`RerunSink::save`]), optionally paced to real time
//! ([`RerunOptions::realtime`]). The recording shows a top-down map
//! (boards, demand path, estimated and true pose, error bands, sensor
//! rays, corrections), time series of the guidance state and the sonar
//! data, and a text log of events, laid out by [`blueprint::layout`].
//!
//! `examples/save_five_metre.rs` writes the closed-loop §8.10.1 run to an
//! `.rrd` to look at (`rerun FILE`); `benches/throughput.rs` measures the
//! sink (`cargo bench -p agv_viz --bench throughput --profile dev`).
//!
//! Invariants: the sink only reads what the replay hands it (no feedback,
//! replay stays deterministic); it never waits on a viewer without a
//! bound: connecting times out, the connection is checked every frame,
//! and the final flush has a timeout.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod blueprint;
pub mod connect;
pub mod geometry;
pub mod map;
pub mod paths;
pub mod series;
pub mod sink;

pub use connect::{ConnectError, DEFAULT_URL};
pub use sink::{Output, RerunOptions, RerunSink, VizError};
