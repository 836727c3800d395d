//! [`RerunSink`]: an [`agv_replay::Sink`] that streams a replayed run to
//! the Rerun viewer (spawned or already running) or to an `.rrd` file.
//!
//! What a recording holds (entity paths in [`crate::paths`]):
//!
//! * static: board faces with notches (named), notch centres, the demand
//!   path sampled from the queue's segments (labelled `index kind`);
//! * the estimated and true tracks as [`Trail`]s, drawn up to the time
//!   cursor; at `end`, every correction point;
//! * per frame on the map: the estimated pose (vehicle outline through the
//!   corner sensors, heading arrow), its X/Y error-band rectangle and
//!   heading-band arrows (§4.4.2), the true pose when the log has truth,
//!   sensor rays to the last raw range of the interval and the fitted line
//!   end points, the latest correction;
//! * time series (columnar): y, θ', κ (segment, local position, demand,
//!   applied), V (demand, base), per sensor raw ranges, fitted line ends,
//!   compensated distances, gradient b1 and in_notch, estimate − truth;
//! * a text log of every `GuidanceEvent` and `SonarEvent`, and the replay
//!   summary as a text document.
//!
//! Timelines: `log_time` (duration, the frame stamps) and `frame`
//! (sequence). The SDK's own wall-clock `log_time`/`log_tick` are switched
//! off. Determinism: the sink only reads the records; nothing flows back
//! into the replay (pacing sleeps, it does not skip).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use agv_guidance::guidance::{GuidanceEvent, StepOutput};
use agv_guidance::sonar::notch::events::SonarEvent;
use agv_replay::{FrameRecord, Scene, Sink, SinkError, Summary};
use agv_types::Pose;
use agv_types::angle::angle_diff;
use agv_types::config::Geometry;
use rerun::{
    LineStrips2D, Points2D, RecordingStream, RecordingStreamBuilder, SeriesLines, SeriesPoints,
    TextDocument, TimeCell,
};

use rerun::datatypes::Rgba32;

use crate::connect::{ConnectError, DEFAULT_URL, WatchedGrpc};
use crate::geometry::{self, Point};
use crate::map::{
    MARKER_DRAW_ORDER, MapBuffer, MapFrame, MapStyle, PATH_DRAW_ORDER, PoseMarker, Trail,
};
use crate::paths::{CORNERS, EntityPaths, SensorPaths};
use crate::series::{FRAME, LOG_TIME, Level, SeriesBuffer, TextBuffer, time_value};

const SINK: &str = "rerun";
/// Length of the heading arrows on the map.
const ARROW_M: f64 = 0.3;
/// Largest step between demand-path samples on curves.
const PATH_STEP_M: f64 = 0.02;
/// Margin around the path and boards in the map view: a fraction of the
/// larger side, at least a vehicle width.
const MAP_MARGIN_FRACTION: f64 = 0.06;
const MAP_MIN_MARGIN_M: f64 = 0.8;
/// Correction markers and notch centres on the map (m): visible on a 5 m
/// map at 1920×1080 without hiding the trail (there is one per corrected
/// interval).
const MARKER_RADIUS_M: f32 = 0.012;
const NOTCH_RADIUS_M: f32 = 0.04;
/// In real-time mode, buffered series are sent at least this often.
const LIVE_FLUSH: Duration = Duration::from_millis(100);

const ESTIMATE: Rgba32 = Rgba32::from_rgb(0x1f, 0x77, 0xb4);
const TRUTH: Rgba32 = Rgba32::from_rgb(0x2c, 0xa0, 0x2c);
/// Error band: purple, apart from the blue estimate and the green truth.
const BAND: Rgba32 = Rgba32::from_rgb(0x94, 0x67, 0xbd);
const BOARD: Rgba32 = Rgba32::from_rgb(0x8c, 0x56, 0x4b);
const PATH: Rgba32 = Rgba32::from_rgb(0x7f, 0x7f, 0x7f);
const RAY: Rgba32 = Rgba32::from_rgb(0xff, 0x7f, 0x0e);
const FIT: Rgba32 = Rgba32::from_rgb(0xd6, 0x27, 0x28);
const CORRECTION: Rgba32 = Rgba32::from_rgb(0x94, 0x67, 0xbd);

/// Where the recording goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Start a viewer (`rerun` on `PATH`) and stream to it.
    Spawn,
    /// Stream to a running viewer; `None` is [`DEFAULT_URL`].
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

/// Options of a [`RerunSink`].
#[derive(Debug, Clone, PartialEq)]
pub struct RerunOptions {
    /// Pace the replay so that log time advances at this many times wall
    /// time (1.0 = real time); `None` = as fast as possible.
    pub realtime: Option<f64>,
    /// How long to wait for a viewer's gRPC connection.
    pub connect_timeout: Duration,
    /// How long `end` waits for the data to be written or sent.
    pub flush_timeout: Duration,
    /// Frames of time series buffered before they are sent as columns.
    pub block_frames: usize,
    /// Rerun application id (the viewer groups recordings by it).
    pub application_id: String,
}

impl Default for RerunOptions {
    fn default() -> Self {
        Self {
            realtime: None,
            connect_timeout: Duration::from_secs(3),
            flush_timeout: Duration::from_secs(60),
            block_frames: 2000,
            application_id: "agvtool".to_string(),
        }
    }
}

/// Why a [`RerunSink`] could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("cannot start the Rerun viewer: {0} (install it with `pip install rerun-sdk==0.36.3`)")]
    Spawn(#[source] rerun::SpawnError),
    #[error(transparent)]
    Connect(#[from] ConnectError),
    #[error("cannot write the Rerun recording {path}: {source}")]
    Save { path: String, source: rerun::RecordingStreamError },
    #[error("invalid Rerun application id {id:?} (it must not be empty)")]
    ApplicationId { id: String },
    #[error("cannot create the Rerun recording: {0}")]
    Stream(#[source] rerun::RecordingStreamError),
    #[error("invalid real-time factor {0}: must be finite and > 0")]
    Realtime(f64),
}

/// Sleeps so that log time advances at `factor` × wall time.
#[derive(Debug)]
struct Pacer {
    factor: f64,
    origin: Option<(u64, Instant)>,
}

/// How long to wait before showing the frame stamped `stamp_ns`, given the
/// first stamp, the factor and the wall time elapsed since the first frame.
fn pace_delay(first_ns: u64, stamp_ns: u64, factor: f64, elapsed: Duration) -> Duration {
    let log_s = stamp_ns.saturating_sub(first_ns) as f64 * 1e-9;
    let due = Duration::try_from_secs_f64(log_s / factor).unwrap_or(Duration::MAX);
    due.saturating_sub(elapsed)
}

impl Pacer {
    fn wait(&mut self, stamp_ns: u64) {
        let (first, start) = *self.origin.get_or_insert((stamp_ns, Instant::now()));
        let delay = pace_delay(first, stamp_ns, self.factor, start.elapsed());
        if !delay.is_zero() {
            std::thread::sleep(delay);
        }
    }
}

/// What `begin` learns from the scene.
#[derive(Debug, Clone)]
struct Run {
    geometry: Geometry,
    sensors: Vec<(agv_types::SensorId, SensorPaths)>,
}

/// The Rerun replay sink. See the module docs for what it records.
#[derive(Debug)]
pub struct RerunSink {
    rec: RecordingStream,
    grpc: Option<WatchedGrpc>,
    /// Where the data goes, for messages.
    target: String,
    save: bool,
    options: RerunOptions,
    pacer: Option<Pacer>,
    run: Option<Run>,
    map: MapBuffer,
    series: SeriesBuffer,
    /// Text-log rows by entity (`events/<kind>`).
    events: BTreeMap<String, TextBuffer>,
    frames_buffered: usize,
    last_send: Instant,
    estimate_trail: Trail,
    truth_trail: Trail,
    corrections: Vec<([f32; 2], String)>,
    /// The entity paths of the run being streamed (a variant's, in an A/B
    /// replay, after [`RerunSink::begin_variant`]).
    paths: EntityPaths,
    /// The colour of every entity of the variant run, `None` for the
    /// baseline (its entities keep their own colours).
    variant_color: Option<Rgba32>,
    /// The guidance events' kinds of each baseline frame, for marking the
    /// frames where a variant's differ (kept only while `hold_open`, i.e.
    /// when variants follow).
    baseline_events: Vec<String>,
    /// `end` does not close a saved recording (more runs follow).
    hold_open: bool,
}

/// Colours of the variants of an A/B replay, in order (the baseline keeps
/// the per-entity colours).
const VARIANT_COLORS: [Rgba32; 4] = [
    Rgba32::from_rgb(0xd6, 0x27, 0x28),
    Rgba32::from_rgb(0x17, 0xbe, 0xcf),
    Rgba32::from_rgb(0xbc, 0xbd, 0x22),
    Rgba32::from_rgb(0xe3, 0x77, 0xc2),
];

fn err(e: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>) -> SinkError {
    SinkError::new(SINK, e)
}

fn f32x2(p: Point) -> [f32; 2] {
    [p[0] as f32, p[1] as f32]
}

fn xy(pose: Pose) -> [f32; 2] {
    [pose.x_m as f32, pose.y_m as f32]
}

fn heading_vector(heading_rad: f64, length_m: f64) -> [f32; 2] {
    [(length_m * heading_rad.cos()) as f32, (length_m * heading_rad.sin()) as f32]
}

impl RerunSink {
    /// Start a viewer and stream to it.
    pub fn spawn(options: RerunOptions) -> Result<Self, VizError> {
        Self::open(Output::Spawn, options)
    }

    /// Stream to a running viewer at `url` (default [`DEFAULT_URL`]).
    /// Fails within `options.connect_timeout` when none answers.
    pub fn connect(url: Option<&str>, options: RerunOptions) -> Result<Self, VizError> {
        Self::open(Output::Connect(url.map(str::to_string)), options)
    }

    /// Write the recording to an `.rrd` file (complete when `end` returns).
    pub fn save(path: impl Into<PathBuf>, options: RerunOptions) -> Result<Self, VizError> {
        Self::open(Output::Save(path.into()), options)
    }

    pub fn open(output: Output, options: RerunOptions) -> Result<Self, VizError> {
        let pacer = match options.realtime {
            None => None,
            Some(f) if f.is_finite() && f > 0.0 => Some(Pacer { factor: f, origin: None }),
            Some(f) => return Err(VizError::Realtime(f)),
        };
        let builder = RecordingStreamBuilder::new(
            rerun::ApplicationId::try_new(options.application_id.clone())
                .map_err(|_| VizError::ApplicationId { id: options.application_id.clone() })?,
        );
        let (rec, grpc, target, save) = match output {
            Output::Save(path) => {
                let target = path.display().to_string();
                let rec = builder
                    .save(&path)
                    .map_err(|source| VizError::Save { path: target.clone(), source })?;
                (rec, None, target, true)
            }
            Output::Connect(url) => {
                let url = url.unwrap_or_else(|| DEFAULT_URL.to_string());
                let grpc = WatchedGrpc::connect(&url, options.connect_timeout)?;
                (stream_to(builder, &grpc)?, Some(grpc), url, false)
            }
            Output::Spawn => {
                let opts = rerun::SpawnOptions { wait_for_bind: true, ..Default::default() };
                let info = rerun::spawn(&opts).map_err(VizError::Spawn)?;
                let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
                let grpc = WatchedGrpc::connect(&url, options.connect_timeout)?;
                (stream_to(builder, &grpc)?, Some(grpc), url, false)
            }
        };
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        Ok(Self {
            rec,
            grpc,
            target,
            save,
            options,
            pacer,
            run: None,
            map: MapBuffer::default(),
            series: SeriesBuffer::default(),
            events: BTreeMap::new(),
            frames_buffered: 0,
            last_send: Instant::now(),
            estimate_trail: Trail::new(crate::paths::ESTIMATE_TRACK, ESTIMATE),
            truth_trail: Trail::new(crate::paths::TRUTH_TRACK, TRUTH),
            corrections: Vec::new(),
            paths: EntityPaths::baseline(),
            variant_color: None,
            baseline_events: Vec::new(),
            hold_open: false,
        })
    }

    /// Keep a saved recording open at `end` (an A/B replay streams more
    /// runs into it); `false` again before the last run.
    pub fn hold_open(&mut self, hold: bool) {
        self.hold_open = hold;
    }

    /// Stream the next run (after the baseline's `end`) as the variant
    /// `name`, the `index`-th from 0: its entities go under the variant's
    /// paths ([`EntityPaths::new`]) on the same timelines, drawn in the
    /// variant's colour, without the scene (boards, demand path) or the
    /// true pose again; frames whose guidance events differ from the
    /// baseline's are listed under `events/<name>/differs`.
    pub fn begin_variant(&mut self, name: &str, index: usize) {
        self.paths = EntityPaths::new(Some(name));
        let color = VARIANT_COLORS[index % VARIANT_COLORS.len()];
        self.variant_color = Some(color);
        self.estimate_trail = Trail::new(self.paths.estimate_track.as_str(), color);
        self.truth_trail = Trail::new(self.paths.truth_track.as_str(), color);
        self.corrections.clear();
    }

    /// Where the recording goes (file path or viewer URL).
    pub fn target(&self) -> &str {
        &self.target
    }

    fn check_connection(&self) -> Result<(), SinkError> {
        match &self.grpc {
            Some(g) => g.check().map_err(err),
            None => Ok(()),
        }
    }

    fn log_scene(&self, scene: &Scene<'_>) -> Result<(), SinkError> {
        let rec = &self.rec;
        rec.send_recording_name(scene.source).map_err(err)?;
        let witness = [scene.queue.initial.x_m, scene.queue.initial.y_m];
        let boards = &scene.boards.boards;
        let strips: Vec<Vec<[f32; 2]>> = boards
            .iter()
            .map(|b| geometry::board_outline(b, witness).into_iter().map(f32x2).collect())
            .collect();
        rec.log_static(
            self.paths.boards.as_str(),
            &LineStrips2D::new(strips.clone())
                .with_colors([BOARD])
                .with_radii([0.015])
                .with_labels(boards.iter().map(|b| b.name.as_str()))
                .with_show_labels(true)
                .with_draw_order(PATH_DRAW_ORDER),
        )
        .map_err(err)?;
        let notches: Vec<[f32; 2]> =
            boards.iter().flat_map(geometry::notch_centres).map(f32x2).collect();
        rec.log_static(
            self.paths.notches.as_str(),
            &Points2D::new(notches)
                .with_colors([BOARD])
                .with_radii([NOTCH_RADIUS_M])
                .with_draw_order(PATH_DRAW_ORDER + 1.0),
        )
        .map_err(err)?;
        let mut labels = Vec::new();
        let segments: Vec<Vec<[f32; 2]>> = scene
            .queue
            .commands
            .iter()
            .filter_map(|c| {
                let pts = geometry::sample_segment(c, PATH_STEP_M);
                (!pts.is_empty()).then(|| {
                    // Short: the index and the command's kind; the whole
                    // command on hover is in the events table.
                    let text = c.text();
                    let kind = text.split(',').next().unwrap_or_default();
                    labels.push(format!("{} {kind}", c.index));
                    pts.into_iter().map(f32x2).collect()
                })
            })
            .collect();
        rec.log_static(
            self.paths.demand_path.as_str(),
            &LineStrips2D::new(segments.clone())
                .with_colors([PATH])
                .with_radii([0.004])
                .with_labels(labels)
                .with_draw_order(PATH_DRAW_ORDER),
        )
        .map_err(err)?;
        // The layout, the map sized to the path and the boards.
        let initial = witness;
        let corners =
            strips.iter().chain(&segments).flatten().map(|p| [f64::from(p[0]), f64::from(p[1])]);
        let bounds = crate::blueprint::MapBounds::around(
            corners.chain([initial]),
            MAP_MARGIN_FRACTION,
            MAP_MIN_MARGIN_M,
        );
        crate::blueprint::send(rec, bounds).map_err(err)?;
        let style = MapStyle { estimate: ESTIMATE, band: BAND, truth: TRUTH, ray: RAY, fit: FIT };
        MapBuffer::log_styles(rec, &self.paths, style).map_err(err)?;
        self.log_series_styles(scene.has_truth)
    }

    fn log_series_styles(&self, has_truth: bool) -> Result<(), SinkError> {
        // A variant's series: its colour, its name after the series'.
        let styled = |name: &str, color: Rgba32| match (&self.paths.variant, self.variant_color) {
            (Some(v), Some(c)) => (format!("{name} [{v}]"), c),
            _ => (name.to_string(), color),
        };
        let line = |path: &str, name: &str, color: Rgba32| {
            let (name, color) = styled(name, color);
            self.rec
                .log_static(path, &SeriesLines::new().with_names([name]).with_colors([color]))
                .map_err(err)
        };
        let points = |path: &str, name: &str, color: Rgba32| {
            let (name, color) = styled(name, color);
            self.rec
                .log_static(
                    path,
                    &SeriesPoints::new()
                        .with_names([name])
                        .with_colors([color])
                        .with_marker_sizes([2.0]),
                )
                .map_err(err)
        };
        line(self.paths.lateral_y.as_str(), "y (estimate)", ESTIMATE)?;
        points(self.paths.lateral_measured.as_str(), "y (measured, 8.8)", CORRECTION)?;
        line(self.paths.lateral_band.as_str(), "band half-width normal to path", BAND)?;
        line(self.paths.heading_rel.as_str(), "θ' (estimate)", ESTIMATE)?;
        points(self.paths.heading_measured.as_str(), "θ' (measured)", CORRECTION)?;
        line(self.paths.kappa_segment.as_str(), "κ_seg", PATH)?;
        line(self.paths.kappa_local.as_str(), "κ_lp", TRUTH)?;
        line(self.paths.kappa_demand.as_str(), "κ_dem", RAY)?;
        line(self.paths.kappa_applied.as_str(), "κ applied", ESTIMATE)?;
        line(self.paths.speed_demand.as_str(), "V demand", PATH)?;
        line(self.paths.speed_base.as_str(), "V base", ESTIMATE)?;
        line(self.paths.adapted_diameter_ratio.as_str(), "E_d (on line)", ESTIMATE)?;
        line(self.paths.adapted_wheelbase_scale.as_str(), "E_b (on line)", TRUTH)?;
        if has_truth {
            line(self.paths.error_dx.as_str(), "X estimate − truth [m]", FIT)?;
            line(self.paths.error_dy.as_str(), "Y estimate − truth [m]", RAY)?;
            line(self.paths.error_dheading.as_str(), "θ estimate − truth [deg]", CORRECTION)?;
        }
        for sensor in CORNERS {
            let p = self.paths.sensor(sensor);
            let n = sensor.name();
            points(&p.raw, &format!("{n} raw"), RAY)?;
            line(&p.fit, &format!("{n} fitted line ends"), FIT)?;
            points(&p.compensated, &format!("{n} compensated"), CORRECTION)?;
            line(&p.gradient, &format!("{n} b1"), ESTIMATE)?;
            line(&p.in_notch, &format!("{n} in_notch"), BOARD)?;
        }
        Ok(())
    }

    fn buffer_map(
        &mut self,
        record: &FrameRecord<'_>,
        geometry: &Geometry,
    ) -> Result<(), SinkError> {
        let st = &record.output.state;
        let pose = st.pose;
        let b = st.bands;
        // The true pose is the log's, the same in every variant: drawn once.
        let truth = record.truth.filter(|_| self.variant_color.is_none()).map(|t| PoseMarker {
            outline: geometry::vehicle_outline(geometry, t.pose).map(f32x2),
            position: xy(t.pose),
            heading: heading_vector(t.pose.heading_rad, ARROW_M),
        });
        // Rays and line ends; empty when no datproc ran, so stale ones vanish.
        let mut rays = Vec::new();
        let mut line_ends = Vec::new();
        for s in record.output.datproc.iter().flat_map(|d| d.sensors()) {
            if let Some(sample) = s.samples.last()
                && let Some((o, v)) = geometry::sensor_ray(geometry, pose, s.sensor, sample.range_m)
            {
                rays.push((f32x2(o), f32x2(v)));
            }
            if let Some(line) = &s.line
                && let Some((o, v)) = geometry::sensor_ray(geometry, pose, s.sensor, line.end_y_m())
            {
                line_ends.push(f32x2([o[0] + v[0], o[1] + v[1]]));
            }
        }
        self.map.push(
            st.stamp_ns,
            record.index as u64,
            MapFrame {
                outline: geometry::vehicle_outline(geometry, pose).map(f32x2),
                position: xy(pose),
                heading: heading_vector(pose.heading_rad, ARROW_M),
                band_min: [b.x_lo_m as f32, b.y_lo_m as f32],
                band_size: [b.width_x_m() as f32, b.width_y_m() as f32],
                heading_band: [
                    heading_vector(b.heading_lo_rad, ARROW_M),
                    heading_vector(b.heading_hi_rad, ARROW_M),
                ],
                truth,
                rays,
                line_ends,
            },
        );
        if let Some(t) = record.truth.filter(|_| self.variant_color.is_none()) {
            self.truth_trail.push(&self.rec, st.stamp_ns, xy(t.pose)).map_err(err)?;
        }
        self.estimate_trail.push(&self.rec, st.stamp_ns, xy(pose)).map_err(err)?;
        for e in &record.output.events {
            if let GuidanceEvent::Corrected { kind, .. } = e {
                // Marker only; the kind is in the events table and on hover
                // of the static markers (a label here sat on the vehicle).
                self.rec
                    .log(
                        self.paths.correction.as_str(),
                        &Points2D::new([xy(pose)])
                            .with_colors([self.variant_color.unwrap_or(CORRECTION)])
                            .with_radii([MARKER_RADIUS_M])
                            .with_draw_order(MARKER_DRAW_ORDER),
                    )
                    .map_err(err)?;
                self.corrections.push((xy(pose), kind.name().to_string()));
            }
        }
        Ok(())
    }

    fn buffer_series(&mut self, record: &FrameRecord<'_>, run: &Run) {
        let out: &StepOutput = record.output;
        let st = &out.state;
        let (t, k) = (st.stamp_ns, record.index as u64);
        let s = &mut self.series;
        s.push(self.paths.lateral_y.as_str(), t, k, st.local.y_m);
        // Support of the X/Y band rectangle along the path normal
        // (−sin θ₀, cos θ₀), θ₀ = θ − θ'.
        let path_heading = st.pose.heading_rad - st.local.heading_rad;
        let normal_half = 0.5
            * (st.bands.width_x_m() * path_heading.sin().abs()
                + st.bands.width_y_m() * path_heading.cos().abs());
        s.push(self.paths.lateral_band.as_str(), t, k, normal_half);
        s.push(self.paths.heading_rel.as_str(), t, k, st.local.heading_rad.to_degrees());
        let c = st.curvature;
        s.push(self.paths.kappa_segment.as_str(), t, k, c.segment_per_m);
        s.push(self.paths.kappa_local.as_str(), t, k, c.local_position_per_m);
        s.push(self.paths.kappa_demand.as_str(), t, k, c.demand_per_m);
        s.push(self.paths.kappa_applied.as_str(), t, k, c.applied_per_m);
        s.push(self.paths.speed_demand.as_str(), t, k, st.demand_speed_m_s);
        s.push(self.paths.speed_base.as_str(), t, k, st.base_speed_m_s);
        if let Some(truth) = record.truth {
            s.push(self.paths.error_dx.as_str(), t, k, st.pose.x_m - truth.pose.x_m);
            s.push(self.paths.error_dy.as_str(), t, k, st.pose.y_m - truth.pose.y_m);
            let dh = angle_diff(st.pose.heading_rad, truth.pose.heading_rad);
            s.push(self.paths.error_dheading.as_str(), t, k, dh.to_degrees());
        }
        if let Some(a) = st.adaptation {
            s.push(self.paths.adapted_diameter_ratio.as_str(), t, k, a.diameter_ratio);
            s.push(self.paths.adapted_wheelbase_scale.as_str(), t, k, a.wheelbase_scale);
        }
        let Some(d) = &out.datproc else { return };
        if let Some(m) = &d.measurement {
            s.push(self.paths.lateral_measured.as_str(), t, k, m.y_m);
            s.push(self.paths.heading_measured.as_str(), t, k, m.heading_rad.to_degrees());
        }
        let compensated = d.measurement.map(|m| [m.rear_m, m.front_m]);
        for (slot, report) in d.sensors().into_iter().enumerate() {
            let Some((_, p)) = run.sensors.iter().find(|(id, _)| *id == report.sensor) else {
                continue;
            };
            for sample in &report.samples {
                s.push(&p.raw, sample.stamp_ns, k, sample.range_m);
            }
            if let (Some(line), Some(first), Some(last)) =
                (&report.line, report.samples.first(), report.samples.last())
            {
                s.push(&p.fit, first.stamp_ns, k, line.predict_m(line.x_first_m));
                s.push(&p.fit, last.stamp_ns, k, line.end_y_m());
                s.push(&p.gradient, t, k, line.b1);
            }
            s.push(&p.in_notch, t, k, if report.in_notch { 1.0 } else { 0.0 });
            if let Some(distance_m) = compensated.and_then(|c| c.get(slot).copied()) {
                s.push(&p.compensated, t, k, distance_m);
            }
        }
    }

    fn event_buffer(&mut self, path: &str) -> &mut TextBuffer {
        self.events.entry(path.to_string()).or_default()
    }

    fn buffer_events(&mut self, record: &FrameRecord<'_>) {
        let out = record.output;
        let (t, k) = (out.state.stamp_ns, record.index as u64);
        let rows: Vec<(EventRow, Level)> = out
            .events
            .iter()
            .map(|e| (EventRow::of(e, &self.paths.events, None), guidance_level(e)))
            .collect();
        let kinds: Vec<&str> = rows.iter().map(|(r, _)| r.kind.as_str()).collect();
        let kinds = kinds.join(" ");
        match &self.paths.variant {
            // Only an A/B replay (a held-open recording) compares later.
            None if !self.hold_open => {}
            None => {
                if self.baseline_events.len() <= record.index {
                    self.baseline_events.resize(record.index + 1, String::new());
                }
                self.baseline_events[record.index] = kinds;
            }
            Some(name) => {
                let baseline = self.baseline_events.get(record.index).map_or("", String::as_str);
                if *baseline != kinds {
                    let path = format!("{}/differs", self.paths.events);
                    let text = format!("{name} differs: [{kinds}], baseline [{baseline}]");
                    self.event_buffer(&path).push(t, k, Level::Warn, text);
                }
            }
        }
        // A variant's rows name it (the entity column is hidden).
        let tag = |body: String, variant: &Option<String>| match variant {
            Some(v) => format!("[{v}] {body}"),
            None => body,
        };
        for (row, level) in rows {
            let body = tag(row.body, &self.paths.variant);
            self.event_buffer(&row.path).push(t, k, level, body);
        }
        for s in out.datproc.iter().flat_map(|d| d.sensors()) {
            for e in &s.events {
                let row = EventRow::of(e, &self.paths.events, Some(s.sensor.name()));
                let body = tag(row.body, &self.paths.variant);
                self.event_buffer(&row.path).push(t, k, sonar_level(e), body);
            }
        }
    }

    fn send_buffers(&mut self) -> Result<(), SinkError> {
        self.map.send(&self.rec, &self.paths).map_err(err)?;
        self.series.send(&self.rec).map_err(err)?;
        for (path, rows) in &mut self.events {
            rows.send(&self.rec, path).map_err(err)?;
        }
        self.frames_buffered = 0;
        self.last_send = Instant::now();
        Ok(())
    }
}

/// An event as a row of the events table: its kind (the serde tag) as
/// the entity `events/<kind>` (sonar events: `events/<sensor>/<kind>`),
/// and a body that leads with the kind (the viewer clips the entity column
/// to its header), then the fields as `key=value` (numbers to 4
/// significant figures).
#[derive(Debug, Clone, PartialEq)]
struct EventRow {
    path: String,
    /// The serde tag (`corrected`, `correction_refused`, …).
    kind: String,
    /// `kind: key=value …` (sonar events: `sensor kind: …`).
    body: String,
}

impl EventRow {
    fn of(event: &impl serde::Serialize, root: &str, sensor: Option<&str>) -> Self {
        let value = serde_json::to_value(event).unwrap_or_default();
        let (kind, body) = match value {
            serde_json::Value::Object(map) => {
                let kind = map.get("event").and_then(|v| v.as_str()).unwrap_or("event").to_string();
                let details: Vec<String> = map
                    .iter()
                    .filter(|(key, _)| key.as_str() != "event")
                    .map(|(key, v)| format!("{key}={}", short(v)))
                    .collect();
                let lead = match sensor {
                    Some(sensor) => format!("{sensor} {kind}"),
                    None => kind.clone(),
                };
                let body = if details.is_empty() {
                    lead
                } else {
                    format!("{lead}: {}", details.join(" "))
                };
                (kind, body)
            }
            serde_json::Value::String(kind) => (kind.clone(), kind),
            other => ("event".to_string(), other.to_string()),
        };
        let path = match sensor {
            Some(sensor) => format!("{root}/{sensor}/{kind}"),
            None => format!("{root}/{kind}"),
        };
        Self { path, kind, body }
    }
}

/// A JSON value in few characters: numbers to 4 significant figures,
/// strings bare, nested objects as `{k=v …}`.
fn short(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(f)) => short_float(f),
            _ => n.to_string(),
        },
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Object(map) => {
            let inner: Vec<String> = map.iter().map(|(k, v)| format!("{k}={}", short(v))).collect();
            format!("{{{}}}", inner.join(" "))
        }
        other => other.to_string(),
    }
}

/// 4 significant figures; scientific notation outside [1e-3, 1e5).
fn short_float(f: f64) -> String {
    if f == 0.0 {
        "0".to_string()
    } else if f.abs() < 1e-3 || f.abs() >= 1e5 {
        format!("{f:.3e}")
    } else {
        let digits = (3 - f.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{f:.digits$}")
    }
}

fn guidance_level(e: &GuidanceEvent) -> Level {
    match e {
        GuidanceEvent::Lost { .. } | GuidanceEvent::Aborted { .. } => Level::Error,
        GuidanceEvent::EncoderFault { .. }
        | GuidanceEvent::LocalisationFailed { .. }
        | GuidanceEvent::TimeNotIncreasing { .. }
        | GuidanceEvent::AmbiguousNotch { .. }
        | GuidanceEvent::SpuriousNotch { .. }
        | GuidanceEvent::Obstacle { .. } => Level::Warn,
        GuidanceEvent::CorrectionRefused { .. } => Level::Debug,
        GuidanceEvent::CommandStarted { .. }
        | GuidanceEvent::Corrected { .. }
        | GuidanceEvent::NotchIdentified { .. }
        | GuidanceEvent::Finished => Level::Info,
    }
}

fn sonar_level(e: &SonarEvent) -> Level {
    match e {
        SonarEvent::NotchAccepted { .. } => Level::Info,
        SonarEvent::NonFiniteReadings { .. } | SonarEvent::FitFailed { .. } => Level::Warn,
        _ => Level::Debug,
    }
}

fn stream_to(
    builder: RecordingStreamBuilder,
    grpc: &WatchedGrpc,
) -> Result<RecordingStream, VizError> {
    // The layout is sent at `begin`, when the scene is known.
    let (_enabled, store_info, properties, batcher, hooks, _blueprint) = builder.into_args();
    RecordingStream::new(store_info, properties, batcher, hooks, grpc.log_sink())
        .map_err(VizError::Stream)
}

impl Sink for RerunSink {
    fn begin(&mut self, scene: &Scene<'_>) -> Result<(), SinkError> {
        self.check_connection()?;
        match self.variant_color {
            None => self.log_scene(scene)?,
            Some(color) => {
                let style =
                    MapStyle { estimate: color, band: color, truth: color, ray: color, fit: color };
                MapBuffer::log_styles(&self.rec, &self.paths, style).map_err(err)?;
                self.log_series_styles(scene.has_truth)?;
            }
        }
        self.run = Some(Run {
            geometry: scene.config.geometry.clone(),
            sensors: CORNERS.iter().map(|&s| (s, self.paths.sensor(s))).collect(),
        });
        Ok(())
    }

    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<(), SinkError> {
        self.check_connection()?;
        let Some(run) = self.run.take() else {
            return Err(err("frame before begin"));
        };
        let stamp = record.output.state.stamp_ns;
        if let Some(p) = &mut self.pacer {
            p.wait(stamp);
        }
        self.rec.set_time(LOG_TIME, TimeCell::from_duration_nanos(time_value(stamp)));
        self.rec.set_time_sequence(FRAME, time_value(record.index as u64));
        let result = self.buffer_map(record, &run.geometry);
        self.buffer_series(record, &run);
        self.buffer_events(record);
        self.run = Some(run);
        result?;
        self.frames_buffered += 1;
        let live_due = self.pacer.is_some() && self.last_send.elapsed() >= LIVE_FLUSH;
        if self.frames_buffered >= self.options.block_frames.max(1) || live_due {
            self.send_buffers()?;
        }
        Ok(())
    }

    fn end(&mut self, summary: &Summary) -> Result<(), SinkError> {
        self.send_buffers()?;
        let rec = &self.rec;
        self.estimate_trail.flush(rec).map_err(err)?;
        self.truth_trail.flush(rec).map_err(err)?;
        // Every correction, at the end of the run (so the markers do not
        // run ahead of the cursor); the kinds show on hover only.
        rec.log(
            self.paths.corrections.as_str(),
            &Points2D::new(self.corrections.iter().map(|(p, _)| *p))
                .with_labels(self.corrections.iter().map(|(_, l)| l.as_str()))
                .with_show_labels(false)
                .with_colors([self.variant_color.unwrap_or(CORRECTION)])
                .with_radii([MARKER_RADIUS_M])
                .with_draw_order(MARKER_DRAW_ORDER),
        )
        .map_err(err)?;
        let text = serde_json::to_string_pretty(summary).map_err(err)?;
        rec.log_static(self.paths.summary.as_str(), &TextDocument::new(text)).map_err(err)?;
        rec.flush_with_timeout(self.options.flush_timeout)
            .map_err(|e| err(format!("flushing to {}: {e}", self.target)))?;
        if let Some(g) = &self.grpc {
            g.probe(self.options.connect_timeout).map_err(err)?;
        }
        if self.save && !self.hold_open {
            // Dropping the file sink writes the .rrd footer.
            rec.disconnect();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_read_as_kind_and_short_details() {
        let e = GuidanceEvent::Corrected {
            kind: agv_guidance::guidance::CorrectionKind::HeadingAndLateral,
            dx_m: 0.0,
            dy_m: -0.012345,
            dheading_rad: 0.00012,
        };
        let row = EventRow::of(&e, crate::paths::EVENTS, None);
        assert_eq!(row.path, "events/corrected");
        assert_eq!(
            row.body,
            "corrected: dheading_rad=1.200e-4 dx_m=0 dy_m=-0.01235 kind=heading_and_lateral"
        );
        let finished = EventRow::of(&GuidanceEvent::Finished, crate::paths::EVENTS, None);
        assert_eq!(
            (finished.path.as_str(), finished.body.as_str()),
            ("events/finished", "finished")
        );
        let refused = GuidanceEvent::CorrectionRefused {
            refusal: agv_guidance::guidance::CorrectionRefusal::OutsideBands {
                y_m: 0.5,
                heading_rad: 12.5,
            },
        };
        let row = EventRow::of(&refused, crate::paths::EVENTS, Some("rear_left"));
        assert_eq!(row.path, "events/rear_left/correction_refused");
        assert_eq!(
            row.body,
            "rear_left correction_refused: refusal={heading_rad=12.50 reason=outside_bands y_m=0.5000}"
        );
    }

    #[test]
    fn pacing_waits_for_log_time_over_the_factor() {
        let s = Duration::from_secs;
        // 10 s of log at 2× real time is due after 5 s of wall time.
        assert_eq!(pace_delay(0, 10_000_000_000, 2.0, s(3)), s(2));
        assert_eq!(pace_delay(0, 10_000_000_000, 2.0, s(6)), Duration::ZERO);
        assert_eq!(pace_delay(5, 5, 1.0, Duration::ZERO), Duration::ZERO);
        // Stamps before the first do not wait.
        assert_eq!(pace_delay(100, 50, 1.0, Duration::ZERO), Duration::ZERO);
        assert_eq!(pace_delay(0, 1_000_000_000, 0.5, Duration::ZERO), s(2));
    }

    #[test]
    fn invalid_realtime_factors_are_refused() {
        for f in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let opts = RerunOptions { realtime: Some(f), ..RerunOptions::default() };
            let dir = std::env::temp_dir().join("agv_viz_invalid_realtime.rrd");
            assert!(matches!(RerunSink::save(dir, opts), Err(VizError::Realtime(_))));
        }
    }
}
