//! A real closed-loop run (agv_sim) as a decoded log, replayed into a sink
//! by the real replay driver (so the summary a sink ends with is replay's
//! own), shared by the tests, the benchmark and the example.
#![allow(dead_code)]

use agv_guidance::guidance::StepOutput;
use agv_replay::{FrameRecord, LogInput, Overrides, ReplayError, Scene, Sink, SinkError, Summary};
use agv_sim::closed_loop::{Tables, prepare};
use agv_sim::record::record_run;
use agv_sim::scenario::Scenario;
use agv_types::{BoardMap, VehicleConfig};

/// A simulated log, decoded for replay, and the core's outputs on it.
pub struct Run {
    pub input: LogInput,
    pub outputs: Vec<StepOutput>,
}

/// Keeps every output the replay hands it.
#[derive(Default)]
struct Outputs(Vec<StepOutput>);

impl Sink for Outputs {
    fn begin(&mut self, _: &Scene<'_>) -> Result<(), SinkError> {
        Ok(())
    }
    fn frame(&mut self, f: &FrameRecord<'_>) -> Result<(), SinkError> {
        self.0.push(f.output.clone());
        Ok(())
    }
    fn end(&mut self, _: &Summary) -> Result<(), SinkError> {
        Ok(())
    }
}

/// The §8.10.1 five-metre run beside the x-axis board, with corrections.
pub fn five_metre_run() -> Run {
    let scenario = Scenario::from_toml_str(
        r#"
seed = 7
duration_s = 60.0
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
[initial_pose]
x_m = 0.0
y_m = 0.0
heading_rad = 0.0
"#,
        "five-metre scenario",
    )
    .unwrap();
    let boards = BoardMap::from_toml_str(
        include_str!("../../../../data/boards/section-8.10.1.toml"),
        "section-8.10.1.toml",
    )
    .unwrap();
    let tables = Tables::shipped().unwrap();
    let prepared =
        prepare(&scenario, "five-metre scenario", VehicleConfig::default(), boards, &tables)
            .unwrap();
    let records = record_run(&prepared, &tables, prepared.max_frames).unwrap().records;
    let input = LogInput::from_records("five-metre scenario", &records, None).unwrap();
    let mut outputs = Outputs::default();
    agv_replay::replay(
        &input,
        &Overrides::default(),
        Default::default(),
        &mut [&mut outputs],
        &mut |_, _| {},
    )
    .unwrap();
    Run { input, outputs: outputs.0 }
}

impl Run {
    /// The log repeated `times` times end to end (stamps shifted), for a
    /// long replay without a long simulation. The on-board states are
    /// dropped: the core runs on from where the last repeat left it, so
    /// they would not match.
    pub fn repeated(&self, times: usize) -> Run {
        let one = &self.input;
        let period = one.frames.last().map_or(0, |f| f.stamp_ns) + 100_000_000;
        let mut long = LogInput {
            frames: Vec::new(),
            states: Default::default(),
            truth: Default::default(),
            ..one.clone()
        };
        for k in 0..times as u64 {
            let dt = k * period;
            for f in &one.frames {
                let mut f = f.clone();
                f.stamp_ns += dt;
                f.encoders.stamp_ns += dt;
                for e in &mut f.echoes {
                    e.stamp_ns += dt;
                }
                long.frames.push(f);
            }
            for (stamp_ns, t) in &one.truth {
                long.truth.insert(
                    stamp_ns + dt,
                    agv_types::TruthSample { stamp_ns: t.stamp_ns + dt, ..*t },
                );
            }
        }
        Run { input: long, outputs: Vec::new() }
    }

    pub fn frames(&self) -> usize {
        self.input.frames.len()
    }

    /// Replay the log into a sink with the replay driver.
    pub fn replay_into(&self, sink: &mut dyn Sink) -> Result<Summary, ReplayError> {
        self.replay_with(sink, &Overrides::default())
    }

    pub fn replay_with(
        &self,
        sink: &mut dyn Sink,
        overrides: &Overrides,
    ) -> Result<Summary, ReplayError> {
        agv_replay::replay(&self.input, overrides, Default::default(), &mut [sink], &mut |_, _| {})
    }
}
