//! A real closed-loop run (agv_sim) turned into replay records, shared by
//! the tests and the benchmark.
#![allow(dead_code)]

use agv_guidance::guidance::StepOutput;
use agv_guidance::queue::PreparedQueue;
use agv_guidance::sonar::notch::GradientThresholdTable;
use agv_log::TruthSample;
use agv_replay::summary::{Determinism, PoseError, Tally};
use agv_replay::{FrameRecord, Scene, Sink, SinkError, Summary};
use agv_sim::closed_loop::{ClosedLoop, Tables, prepare};
use agv_sim::scenario::Scenario;
use agv_types::calibration::SonarCharacterisation;
use agv_types::{BoardMap, ControlFrame, VehicleConfig};

/// Everything a replay hands a sink, owned.
pub struct Run {
    pub config: VehicleConfig,
    pub queue: PreparedQueue,
    pub boards: BoardMap,
    pub frames: Vec<ControlFrame>,
    pub outputs: Vec<StepOutput>,
    pub truths: Vec<TruthSample>,
}

/// The 8.10.1 five-metre run beside the x-axis board, with corrections.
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
    let table = SonarCharacterisation::pears1989().unwrap();
    let tables = Tables {
        truth: table.clone(),
        calibration: table.clone(),
        thresholds: GradientThresholdTable::from_csv_str(include_str!(
            "../../../../calibration/notch_threshold/gradient_threshold.csv"
        ))
        .unwrap(),
    };
    let prepared = prepare(
        &scenario,
        "five-metre scenario",
        VehicleConfig::default(),
        boards.clone(),
        &tables,
    )
    .unwrap();
    let mut sim = ClosedLoop::new(&prepared, tables.truth.clone()).unwrap();
    let (mut frames, mut outputs, mut truths) = (Vec::new(), Vec::new(), Vec::new());
    sim.run(prepared.max_frames, |step| {
        frames.push(step.frame.clone());
        outputs.push(step.output.clone());
        truths.push(TruthSample {
            stamp_ns: step.truth.stamp_ns,
            pose: step.truth.pose,
            left_wheel_distance_m: Some(step.truth.left_ground_m),
            right_wheel_distance_m: Some(step.truth.right_ground_m),
        });
    });
    Run {
        config: prepared.guidance.config.clone(),
        queue: prepared.guidance.queue.clone(),
        boards,
        frames,
        outputs,
        truths,
    }
}

impl Run {
    /// The run repeated `times` times end to end (stamps shifted), for a
    /// long replay without a long simulation.
    pub fn repeated(&self, times: usize) -> Run {
        let period = self.frames.last().map_or(0, |f| f.stamp_ns) + 100_000_000;
        let mut long = Run {
            frames: Vec::new(),
            outputs: Vec::new(),
            truths: Vec::new(),
            ..self.clone_scene()
        };
        for k in 0..times as u64 {
            let dt = k * period;
            for ((f, o), t) in self.frames.iter().zip(&self.outputs).zip(&self.truths) {
                let mut f = f.clone();
                f.stamp_ns += dt;
                f.encoders.stamp_ns += dt;
                for e in &mut f.echoes {
                    e.stamp_ns += dt;
                }
                let mut o = o.clone();
                o.state.stamp_ns += dt;
                let mut t = *t;
                t.stamp_ns += dt;
                long.frames.push(f);
                long.outputs.push(o);
                long.truths.push(t);
            }
        }
        long
    }

    fn clone_scene(&self) -> Run {
        Run {
            config: self.config.clone(),
            queue: self.queue.clone(),
            boards: self.boards.clone(),
            frames: Vec::new(),
            outputs: Vec::new(),
            truths: Vec::new(),
        }
    }

    pub fn summary(&self) -> Summary {
        let mut tally = Tally::default();
        for o in &self.outputs {
            tally.add(o);
        }
        let last = self.outputs.last().map(|o| o.state.clone()).unwrap_or_default();
        let goal = self.queue.commands.last().map_or(self.queue.initial, |c| c.end);
        let truth = self.truths.last().map(|t| t.pose);
        Summary {
            source: "five-metre scenario".into(),
            frames: tally.frames,
            duration_s: tally.duration_s(),
            corrections: tally.corrections,
            notches: tally.notches,
            lost_events: tally.lost_events,
            aborts: tally.aborts,
            final_status: last.status.clone(),
            final_estimate: last.pose,
            goal,
            estimate_minus_goal: PoseError::between(last.pose, goal),
            final_truth: truth,
            estimate_minus_truth: truth.map(|t| PoseError::between(last.pose, t)),
            truth_minus_goal: truth.map(|t| PoseError::between(t, goal)),
            determinism: Determinism::NotChecked,
            read_issues: Vec::new(),
        }
    }

    /// Drive a sink as the replay driver does: begin, every frame, end.
    pub fn replay_into(&self, sink: &mut dyn Sink) -> Result<(), SinkError> {
        let scene = Scene {
            source: "five-metre scenario",
            config: &self.config,
            queue: &self.queue,
            boards: &self.boards,
            frames: self.frames.len(),
            has_truth: true,
        };
        sink.begin(&scene)?;
        for (index, ((frame, output), truth)) in
            self.frames.iter().zip(&self.outputs).zip(&self.truths).enumerate()
        {
            sink.frame(&FrameRecord { index, frame, output, logged: None, truth: Some(truth) })?;
        }
        sink.end(&self.summary())
    }
}
