//! Validation scores the core against the rig, never against what the
//! core believes (issue 24; ARCHITECTURE.md "Invariants").

use agv_replay::{
    FrameRecord, LogInput, Overrides, Scene, Sink, SinkError, Summary, Window, replay,
};
use agv_sim::record::record_run;
use agv_types::geometry::SensorMount;
use agv_types::{BoardMap, VehicleConfig};
use agv_validate::collect::{Collector, Observations};

use crate::support::{prepare_file, prepare_text, scenario_path, tables};

/// A sink that hands the collector a scene whose geometry and boards are
/// wrong: every sensor 10 cm off, every board 20 cm off. The core runs on
/// the log's own configuration; only what the collector is told changes.
struct Misinformed {
    inner: Collector,
    config: Option<VehicleConfig>,
    boards: BoardMap,
}

impl Sink for Misinformed {
    fn begin(&mut self, scene: &Scene<'_>) -> Result<(), SinkError> {
        let mut config = scene.config.clone();
        config.geometry.front_sensor_offset_m += 0.1;
        config.geometry.rear_sensor_offset_m += 0.1;
        config.geometry.width_m += 0.1;
        let mut boards = scene.boards.clone();
        for b in &mut boards.boards {
            b.start_x_m += 0.2;
            b.start_y_m += 0.2;
        }
        self.boards = boards;
        let config = self.config.insert(config);
        self.inner.begin(&Scene { config, boards: &self.boards, ..*scene })
    }
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<(), SinkError> {
        self.inner.frame(record)
    }
    fn end(&mut self, summary: &Summary) -> Result<(), SinkError> {
        self.inner.end(summary)
    }
}

fn observe(input: &LogInput, misinform: bool) -> Observations {
    let collector = Collector::with_truth(&input.passages, &input.echo_truth, input.rig.as_ref());
    let run = |sink: &mut dyn Sink| {
        replay(input, &Overrides::default(), Window::default(), &mut [sink], &mut |_, _| {})
            .unwrap();
    };
    if misinform {
        let mut sink = Misinformed { inner: collector, config: None, boards: BoardMap::default() };
        run(&mut sink);
        sink.inner.observations
    } else {
        let mut sink = collector;
        run(&mut sink);
        sink.observations
    }
}

fn simulated(name: &str) -> LogInput {
    let prepared = prepare_file(name).unwrap();
    let run = record_run(&prepared, &tables(), prepared.max_frames).unwrap();
    LogInput::from_records(name, &run.records, None).unwrap()
}

/// If `collect` took a sensor's place or a board's line from the belief,
/// the misinformed scene would move every end-point error by centimetres
/// and make notch passages ineligible; it must change nothing.
#[test]
fn truth_comes_from_the_rig_not_from_the_belief() {
    let input = simulated("section-8.10.3-complex.toml");
    let told = observe(&input, false);
    let misinformed = observe(&input, true);
    assert!(!told.intervals.is_empty() && told.passages.iter().any(|p| p.eligible));
    assert!(told.intervals.iter().all(|i| i.rear_distance_error_m.is_some()));
    assert_eq!(told, misinformed);
}

/// The default rig is the belief, and the log records it in `/sim/rig`.
#[test]
fn the_default_rig_equals_the_belief_and_is_recorded() {
    let input = simulated("section-8.10.1-corrected.toml");
    let rig = input.rig.as_ref().expect("/sim/rig");
    assert_eq!(rig.scenario, "section-8.10.1-corrected");
    assert_eq!(rig.mounts, SensorMount::all(&input.config.geometry).to_vec());
    assert_eq!(rig.boards, input.boards);
    assert_eq!(rig.air_temperature_c, input.config.sonar.temperature_c);
}

/// A rig whose board stands 1 cm off its survey and whose front right
/// sensor sits 5 mm out: the log records both, and the collector's true
/// distances are the rig's (the end points stay right: the sonar measures
/// the real distance), while the (y, θ') the core derives from the
/// believed geometry moves.
#[test]
fn a_mis_believed_rig_is_recorded_and_scored_against_its_own_geometry() {
    let dir = scenario_path("");
    let base = std::fs::read_to_string(scenario_path("section-8.10.1-corrected.toml")).unwrap();
    let matched = prepare_text(&base, "matched.toml", &dir).unwrap();
    let board = matched.boards.boards[0].name.clone();
    let text = format!(
        "{base}\n[rig]\nmounts.front_right = {{ lateral_m = 0.005 }}\n\
         boards = [{{ name = \"{board}\", dy_m = 0.01 }}]\n"
    );
    let off = prepare_text(&text, "off.toml", &dir).unwrap();
    let records = |p| record_run(p, &tables(), p.max_frames).unwrap().records;
    let matched = LogInput::from_records("matched", &records(&matched), None).unwrap();
    let off = LogInput::from_records("off", &records(&off), None).unwrap();
    let rig = off.rig.as_ref().unwrap();
    assert!((rig.boards.boards[0].start_y_m - off.boards.boards[0].start_y_m - 0.01).abs() < 1e-12);
    let mean = |o: &Observations, f: fn(&agv_validate::collect::IntervalRecord) -> f64| {
        o.intervals.iter().map(f).sum::<f64>() / o.intervals.len() as f64
    };
    let (m, o) = (observe(&matched, false), observe(&off, false));
    assert!(!m.intervals.is_empty() && !o.intervals.is_empty());
    let end = |i: &agv_validate::collect::IntervalRecord| i.rear_distance_error_m.unwrap();
    // The end points: the same few-millimetre error either way.
    assert!((mean(&m, end) - mean(&o, end)).abs() < 0.002, "{} {}", mean(&m, end), mean(&o, end));
    // y: the core puts the vehicle where the believed board says.
    let y = |i: &agv_validate::collect::IntervalRecord| i.error_y_m;
    assert!((mean(&o, y) - mean(&m, y)).abs() > 0.005, "{} {}", mean(&m, y), mean(&o, y));
}
