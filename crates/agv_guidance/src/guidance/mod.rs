//! The guidance step API: one call per control interval, in the order of
//! the rig's control interrupt *cisr* (thesis 6.2): *odom* (5.6, 4.4.2) →
//! *localpos* (5.7) → *datproc* and *correct* (6.12, chapter 8) → *ramp*
//! (6.13) → *controller* (6.14, 7.1–7.6) → *transform* (6.15) → *wspout*
//! (5.8, 6.16); plus the command sequencing of *execute*, *cprep* and
//! *dmon* (6.10).
//!
//! Invariants:
//! * deterministic: the output is a pure function of the setup and the
//!   frames stepped so far (no clock, no randomness, no I/O);
//! * never panics on a frame: bad counters, NaN ranges or a stamp that
//!   does not increase are reported as events and the frame's bad part is
//!   skipped;
//! * once the status is terminal (finished, aborted, lost) the wheels stay
//!   at zero;
//! * a correction moves the estimate only inside its error bands (or to
//!   the one board notch inside the x band) and never widens a band.
//!
//! Sequencing (6.10): a line or curve ends when the distance remaining
//! reaches zero, or — with a stop next — when the ramp-down of 6.13 has
//! brought the vehicle to rest within [`END_TOLERANCE_M`] of the end. A
//! stop entered at speed keeps steering along the last path while the
//! base speed ramps to zero; its wait starts at rest.

mod datproc;
pub mod report;

pub use datproc::{LocalBands, NOTCH_X_HALF_WIDTH_M, local_bands};
pub use report::{
    CorrectionKind, CorrectionRefusal, DatprocReport, GuidanceEvent, Measurement, SensorReport,
    StepOutput,
};

use agv_types::calibration::SonarCharacterisation;
use agv_types::config::VehicleConfig;
use agv_types::frame::LocalFrame;
use agv_types::state::{PoseBands, Status, StepState};
use agv_types::{Command, ControlFrame, EncoderSample, LocalPose, Pose, SensorId, WheelOutput};

use crate::bands::ErrorBands;
use crate::control::{ControlInput, ControlOutput, Controller, SteeringScale};
use crate::local_frame::PathSegment;
use crate::odometry::counts_delta;
use crate::queue::{PreparedCommand, PreparedQueue};
use crate::sonar::ranging::Ranger;
use crate::sound::speed_of_sound_m_s;
use crate::speed::{ObstacleMonitor, SpeedInput, SpeedPhase, SpeedState};
use crate::wheels::{steps_per_metre, wheel_outputs};
use agv_types::calibration::GradientThresholdTable;

use datproc::{Interval, NotchMatch, Tracks};

/// Everything a run needs besides its frames.
#[derive(Debug, Clone)]
pub struct GuidanceSetup {
    pub config: VehicleConfig,
    /// Validated, `stpchk`ed and (for corrections) board-searched.
    pub queue: PreparedQueue,
    pub characterisation: SonarCharacterisation,
    pub thresholds: GradientThresholdTable,
    /// Odometric estimate at power-up and its error bands.
    pub initial_estimate: Pose,
    pub initial_bands: PoseBands,
}

/// Why a run cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("the queue is empty")]
    EmptyQueue,
    #[error("initial estimate or bands are not finite or inverted")]
    BadInitialPose,
    #[error("speed of sound: {0}")]
    SpeedOfSound(String),
}

/// A segment followed by a stop is done once the vehicle has come to rest
/// this close to its end (the ramp of 6.13 ends at zero speed, possibly a
/// little short of the end, since `r_d` has a lower limit).
pub const END_TOLERANCE_M: f64 = 0.02;

/// How far a WF command may travel on its last sonar measurement before
/// the control falls back to odometry (5.2, 6.12: notches are "filtered as
/// far as the control is concerned").
const WALL_FOLLOW_HOLD_M: f64 = 0.15;

/// The state of the executing command.
#[derive(Debug, Clone)]
struct Execution {
    index: usize,
    /// The path of the current (or, in a stop, the last moving) segment.
    path: Option<PathSegment>,
    /// Index of the command that path belongs to.
    path_command: usize,
    /// Curve swept-angle hint (local_frame::CurvePath::to_local).
    swept_hint_rad: f64,
    /// Time spent at rest in a stop command.
    stopped_for_s: f64,
    /// Sum of the local-x shifts of full corrections in this segment (see
    /// `datproc::Interval::track_offset_m`).
    track_offset_m: f64,
    /// The last position measurement of the segment and the local x where
    /// it was made (wall-follow feedback).
    last_measurement: Option<(Measurement, f64)>,
    /// The last measurement the error bands accepted, with the estimate's
    /// local y just after it (the lateral state of a full correction).
    last_accepted: Option<(Measurement, f64)>,
    /// `CorrectionRefused { Disabled }` reported for this segment.
    disabled_reported: bool,
}

impl Execution {
    fn new(index: usize, path: Option<PathSegment>) -> Self {
        Self {
            index,
            path,
            path_command: index,
            swept_hint_rad: 0.0,
            stopped_for_s: 0.0,
            track_offset_m: 0.0,
            last_measurement: None,
            last_accepted: None,
            disabled_reported: false,
        }
    }
}

/// The guidance core of one run.
#[derive(Debug, Clone)]
pub struct Guidance {
    cfg: VehicleConfig,
    queue: PreparedQueue,
    characterisation: SonarCharacterisation,
    ranger: Ranger,
    speed_of_sound_m_s: f64,
    interval_s: f64,
    estimate: ErrorBands,
    controller: Controller,
    speed: SpeedState,
    obstacle: ObstacleMonitor,
    tracks: Tracks,
    exec: Execution,
    status: Status,
    frame: u64,
    last: Option<(u64, EncoderSample)>,
    /// Local x at the previous tick (for the x association of datproc),
    /// in the current segment.
    prev_local_x_m: Option<f64>,
    /// Wheel outputs of the last interval.
    last_wheels: WheelOutput,
}

/// The straight local frame of a line segment (the frame datproc
/// measures in; `None` for a curve).
pub fn line_frame(path: &PathSegment) -> Option<LocalFrame> {
    match path {
        PathSegment::Line(l) => Some(LocalFrame {
            origin_x_m: l.start_x_m,
            origin_y_m: l.start_y_m,
            heading_rad: l.heading_rad,
        }),
        PathSegment::Curve(_) => None,
    }
}

/// What one interval produced, gathered for the output.
#[derive(Debug, Default)]
struct Tick {
    local: LocalPose,
    remaining_m: f64,
    speeds: Option<(f64, f64)>,
    control: Option<ControlOutput>,
    datproc: Option<DatprocReport>,
    events: Vec<GuidanceEvent>,
}

impl Guidance {
    pub fn new(setup: GuidanceSetup) -> Result<Self, SetupError> {
        let GuidanceSetup {
            config,
            queue,
            characterisation,
            thresholds,
            initial_estimate,
            initial_bands,
        } = setup;
        config.check("vehicle configuration").map_err(|e| SetupError::Config(e.to_string()))?;
        if queue.commands.is_empty() {
            return Err(SetupError::EmptyQueue);
        }
        let initial_bands = if config.bands.count_quantisation {
            crate::bands::widened_by(
                &initial_bands,
                crate::bands::quantisation_margin(&config.geometry),
            )
        } else {
            initial_bands
        };
        let estimate = ErrorBands::with_bands(initial_estimate, initial_bands)
            .map_err(|_| SetupError::BadInitialPose)?;
        let speed_of_sound_m_s = speed_of_sound_m_s(config.sonar.temperature_c)
            .map_err(|e| SetupError::SpeedOfSound(e.to_string()))?;
        let scale = SteeringScale {
            wheelbase_m: config.geometry.wheelbase_m,
            steps_per_metre: steps_per_metre(&config.geometry, &config.drive),
        };
        let first_path = queue.commands.first().and_then(PreparedCommand::path);
        Ok(Self {
            controller: Controller::new(config.control.clone(), scale),
            ranger: Ranger::from_config(&config.sonar),
            tracks: Tracks::new(&config, &thresholds),
            interval_s: config.timing.control_interval_s,
            speed: SpeedState::new(0.0),
            obstacle: ObstacleMonitor::default(),
            exec: Execution::new(0, first_path),
            status: Status::Running,
            frame: 0,
            last: None,
            prev_local_x_m: None,
            last_wheels: WheelOutput::default(),
            speed_of_sound_m_s,
            cfg: config,
            queue,
            characterisation,
            estimate,
        })
    }

    pub fn config(&self) -> &VehicleConfig {
        &self.cfg
    }

    pub fn queue(&self) -> &PreparedQueue {
        &self.queue
    }

    pub fn status(&self) -> &Status {
        &self.status
    }

    pub fn estimate(&self) -> Pose {
        self.estimate.pose()
    }

    fn command(&self) -> Option<&PreparedCommand> {
        self.queue.commands.get(self.exec.index)
    }

    /// Move to the next command (6.10 *execute*). A stop keeps the last
    /// moving path (and its curve hint) so that the vehicle can be steered
    /// to rest along it.
    fn advance(&mut self, events: &mut Vec<GuidanceEvent>) {
        let index = self.exec.index + 1;
        match self.queue.commands.get(index) {
            Some(cmd) => {
                match cmd.path() {
                    Some(p) => self.exec = Execution::new(index, Some(p)),
                    None => {
                        let kept = Execution { index, stopped_for_s: 0.0, ..self.exec.clone() };
                        self.exec =
                            Execution { last_measurement: None, last_accepted: None, ..kept };
                    }
                }
                events.push(GuidanceEvent::CommandStarted { index: cmd.index, text: cmd.text() });
            }
            None => {
                self.exec.index = index;
                self.status = Status::Finished;
                events.push(GuidanceEvent::Finished);
            }
        }
        self.tracks.reset();
        self.prev_local_x_m = None;
    }

    /// Local pose and signed remaining distance in the current path.
    fn localise(&mut self, events: &mut Vec<GuidanceEvent>) -> (LocalPose, f64) {
        let pose = self.estimate.pose();
        match self.exec.path.map(|p| p.to_local(pose, self.exec.swept_hint_rad)) {
            Some(Ok(seg)) => {
                self.exec.swept_hint_rad = seg.swept_rad;
                (seg.local, seg.remaining_m)
            }
            Some(Err(e)) => {
                events.push(GuidanceEvent::LocalisationFailed { detail: e.to_string() });
                (LocalPose::default(), 0.0)
            }
            None => (LocalPose::default(), 0.0),
        }
    }

    /// One control interval.
    pub fn step(&mut self, frame: &ControlFrame) -> StepOutput {
        let mut t = Tick::default();
        self.run(frame, &mut t);
        if self.status.is_terminal() {
            self.speed.halt();
            self.last_wheels = WheelOutput::default();
        }
        let (demand, base) = t.speeds.unwrap_or((0.0, self.speed.base_m_s()));
        let mut state = StepState {
            stamp_ns: frame.stamp_ns,
            frame: self.frame,
            status: self.status.clone(),
            command_index: self.exec.index.min(self.queue.commands.len().saturating_sub(1)),
            pose: self.estimate.pose(),
            bands: self.estimate.bands(),
            local: t.local,
            remaining_m: t.remaining_m,
            demand_speed_m_s: demand,
            base_speed_m_s: base,
            wheels: self.last_wheels,
            obstacle: self.obstacle.is_set(),
            ..StepState::default()
        };
        if let Some(c) = t.control {
            state.k_p = c.k_p;
            state.k_pd = c.k_pd;
            state.curvature = c.curvature;
        }
        self.frame += 1;
        StepOutput { state, datproc: t.datproc, events: t.events }
    }

    /// The body of [`Guidance::step`]; returns early where the interval
    /// ends (a fault, a stop, a terminal status).
    fn run(&mut self, frame: &ControlFrame, t: &mut Tick) {
        if let Some((prev_ns, _)) = self.last
            && frame.stamp_ns <= prev_ns
        {
            t.events.push(GuidanceEvent::TimeNotIncreasing {
                stamp_ns: frame.stamp_ns,
                previous_ns: prev_ns,
            });
            (t.local, t.remaining_m) = self.localise(&mut t.events);
            return;
        }
        let prev = self.last.replace((frame.stamp_ns, frame.encoders));
        let prev_ns = prev.map_or(frame.stamp_ns, |(p, _)| p);

        // odom (6.11): pose and error bands from the counts.
        if let Some((_, prev_enc)) = prev {
            let counts = counts_delta(&prev_enc, &frame.encoders, self.cfg.geometry.counter_bits);
            let expanded = counts.map_err(|e| e.to_string()).and_then(|(n1, n2)| {
                self.estimate
                    .expand(n1, n2, &self.cfg.geometry, &self.cfg.bands)
                    .map_err(|e| e.to_string())
            });
            if let Err(detail) = expanded {
                t.events.push(GuidanceEvent::EncoderFault { detail });
            }
        }

        // localpos (5.7) and the end of a segment (dmon, 6.10.2).
        (t.local, t.remaining_m) = self.localise(&mut t.events);
        if self.status.is_terminal() {
            return;
        }
        let moving = self.command().is_some_and(|c| c.geometry.is_some());
        if moving && t.remaining_m <= 0.0 {
            self.advance(&mut t.events);
            (t.local, t.remaining_m) = self.localise(&mut t.events);
            if self.status.is_terminal() {
                return;
            }
        }
        let Some(cmd) = self.command().cloned() else { return };

        // The obstacle sensor (6.17) looks forward: it guards forward travel.
        // The range taken is the second smallest of the interval's readings,
        // so that one spurious low reading (8.3) does not stop the vehicle;
        // a real obstacle echoes on every transmit (ten per interval).
        let mut obstacle_ranges: Vec<f64> = frame
            .echoes
            .iter()
            .filter(|e| e.sensor == SensorId::Obstacle)
            .filter_map(|e| self.ranger.range_m(e, self.speed_of_sound_m_s).ok())
            .collect();
        obstacle_ranges.sort_by(f64::total_cmp);
        let nearest_obstacle_m = obstacle_ranges.get(1).copied();
        let was_set = self.obstacle.is_set();
        let travelled_m = self.speed.base_m_s() * self.interval_s;
        // Silent below the reading floor or the standoff (with 5 cm for the
        // range offset, Table 4.1): an obstacle that close cannot be seen
        // to go, so the flag holds (6.17: the horn stays on until one
        // second after the object is removed).
        let blind_below_m =
            self.cfg.sonar.min_range_m.max(self.cfg.speed.obstacle_standoff_m) + 0.05;
        let obstacle_range = self.obstacle.update(
            nearest_obstacle_m,
            travelled_m,
            blind_below_m,
            &self.cfg.speed,
            self.interval_s,
        );
        if was_set != self.obstacle.is_set() {
            t.events.push(GuidanceEvent::Obstacle { set: !was_set, range_m: obstacle_range });
        }
        let obstacle_range = match cmd.direction {
            agv_types::Direction::Forward => obstacle_range,
            agv_types::Direction::Reverse => None,
        };

        // datproc / correct (6.12).
        let mut feedback = (t.local.y_m, t.local.heading_rad);
        if let Some((report, corrected)) = self.datproc(frame, prev_ns, t.local, &mut t.events) {
            if corrected {
                (t.local, t.remaining_m) = self.localise(&mut t.events);
                feedback = (t.local.y_m, t.local.heading_rad);
            }
            t.datproc = Some(report);
        }
        self.prev_local_x_m = Some(t.local.x_m);
        // Wall following takes (y, θ') from the sonar directly (5.2), held
        // over a notch for a short distance.
        if let (Command::WallFollow { .. }, Some((m, x))) =
            (&cmd.command, self.exec.last_measurement)
            && (t.local.x_m - x).abs() <= WALL_FOLLOW_HOLD_M
        {
            feedback = (m.y_m, m.heading_rad);
        }
        if self.status.is_terminal() {
            return;
        }

        // ramp (6.13).
        let next_demand_m_s =
            self.queue.commands.get(self.exec.index + 1).map_or(0.0, |c| c.speed_m_s);
        let speed_in = SpeedInput {
            demand_m_s: cmd.speed_m_s,
            next_demand_m_s: if moving_command(&cmd) { next_demand_m_s } else { 0.0 },
            remaining_m: t.remaining_m.max(0.0),
            obstacle_range_m: obstacle_range,
        };
        let speed = match self.speed.step(&speed_in, &self.cfg.speed, self.interval_s) {
            Ok(s) => s,
            Err(e) => return self.abort(format!("speed control: {e}"), &mut t.events),
        };
        t.speeds = Some((speed.demand_m_s, speed.base_m_s));
        // dmon with a stop ahead: at rest within the tolerance of the end.
        if moving_command(&cmd)
            && next_demand_m_s <= 0.0
            && speed.phase == SpeedPhase::EndRampDown
            && speed.base_m_s <= 0.0
            && t.remaining_m <= END_TOLERANCE_M
        {
            self.last_wheels = WheelOutput::default();
            return self.advance(&mut t.events);
        }
        if let Command::Stop { wait_s } = cmd.command
            && speed.base_m_s <= 0.0
        {
            // At rest: the wait of 6.10 (stopmon).
            self.last_wheels = WheelOutput::default();
            self.controller.reset();
            if self.exec.stopped_for_s + 1e-9 >= wait_s {
                self.advance(&mut t.events);
            } else {
                self.exec.stopped_for_s += self.interval_s;
            }
            return;
        }

        // controller (6.14, 7.1–7.6) and transform (6.15), along the
        // command's path — or, in a stop still rolling, the last path.
        let Some(path_cmd) = self.queue.commands.get(self.exec.path_command).cloned() else {
            return;
        };
        let y_offset_m = match path_cmd.command {
            Command::LineFollow { .. } => path_cmd.offset_m,
            _ => 0.0,
        };
        let control = self.controller.step(&ControlInput {
            y_m: feedback.0,
            heading_rad: feedback.1,
            y_offset_m,
            segment_curvature_per_m: path_cmd.curvature_per_m,
            speed_m_s: speed.base_m_s,
            direction: path_cmd.direction,
        });
        let control = match control {
            Ok(c) => c,
            Err(e) => return self.abort(format!("controller: {e}"), &mut t.events),
        };
        t.control = Some(control);
        if let Some(reason) = control.abort {
            return self.abort(format!("{reason:?}"), &mut t.events);
        }

        // wspout (5.8, 6.16).
        let signed_speed = path_cmd.direction.sign() * speed.base_m_s;
        match wheel_outputs(
            signed_speed,
            control.curvature.applied_per_m,
            &self.cfg.geometry,
            &self.cfg.drive,
        ) {
            Ok(w) => self.last_wheels = w.output,
            Err(e) => self.abort(format!("wheel speeds: {e}"), &mut t.events),
        }
    }

    fn abort(&mut self, reason: String, events: &mut Vec<GuidanceEvent>) {
        events.push(GuidanceEvent::Aborted { reason: reason.clone() });
        self.status = Status::Aborted { reason };
    }

    fn lose(&mut self, reason: String, events: &mut Vec<GuidanceEvent>) {
        events.push(GuidanceEvent::Lost { reason: reason.clone() });
        self.status = Status::Lost { reason };
    }

    /// *datproc* for line and wall follow commands beside a board;
    /// returns the report and whether the estimate was corrected.
    fn datproc(
        &mut self,
        frame: &ControlFrame,
        prev_ns: u64,
        local: LocalPose,
        events: &mut Vec<GuidanceEvent>,
    ) -> Option<(DatprocReport, bool)> {
        let cmd = self.command()?.clone();
        let board = cmd.board.as_ref()?;
        let lframe = line_frame(&cmd.path()?)?;
        let enabled = self.cfg.correction.enabled;
        // Lost (4.4.2 (2)): the band along the board spans two notches.
        if enabled
            && board.notch_x_m.len() >= 2
            && self.estimate.is_lost_along(lframe.heading_rad, &self.cfg.bands)
        {
            self.lose("odometric error band along the board reached ±0.5 m".into(), events);
            return None;
        }
        if local.x_m < board.x0_m || local.x_m > board.x1_m {
            return None;
        }
        let ctx = Interval {
            cfg: &self.cfg,
            characterisation: &self.characterisation,
            ranger: self.ranger,
            speed_of_sound_m_s: self.speed_of_sound_m_s,
            board,
            x_prev_m: self.prev_local_x_m.unwrap_or(local.x_m),
            x_now_m: local.x_m,
            t_prev_ns: prev_ns,
            t_now_ns: frame.stamp_ns,
            heading_local_rad: local.heading_rad,
            turn_per_m: commanded_turn_per_m(self.last_wheels, self.cfg.geometry.wheelbase_m),
            track_offset_m: self.exec.track_offset_m,
        };
        let (mut report, results) = datproc::process(&mut self.tracks, &ctx, &frame.echoes);
        let measurement = datproc::measure(&ctx, &results);
        let mut corrected = false;

        // (y, θ') from both lines, and the lateral correction (4.3, 6.12).
        match measurement {
            Ok(m) => {
                report.measurement = Some(m);
                self.exec.last_measurement = Some((m, local.x_m));
                if !enabled {
                    if !self.exec.disabled_reported {
                        self.exec.disabled_reported = true;
                        events.push(GuidanceEvent::CorrectionRefused {
                            refusal: CorrectionRefusal::Disabled,
                        });
                    }
                } else {
                    let est = self.estimate.pose();
                    match datproc::correct_lateral(&lframe, est, &self.estimate.bands(), &m) {
                        Ok(c) => {
                            if self.apply(est, c, events) {
                                let y_after = lframe.to_local(self.estimate.pose()).y_m;
                                self.exec.last_accepted = Some((m, y_after));
                                corrected = true;
                            }
                        }
                        Err(refusal) => events.push(GuidanceEvent::CorrectionRefused { refusal }),
                    }
                }
            }
            Err(refusal) => events.push(GuidanceEvent::CorrectionRefused { refusal }),
        }

        // A notch: local x from the board's notch list (8.7), then the full
        // correction of eq. 4.3. Both sensors' observations are matched.
        let offset_m = self.exec.track_offset_m;
        let observations: Vec<(SensorId, f64)> = results
            .iter()
            .zip(&report.sensors)
            .filter_map(|(r, s)| {
                r.as_ref().and_then(|r| r.notch).map(|o| (s.sensor, o.notch_x_m + offset_m))
            })
            .collect();
        for (sensor, measured_x_m) in observations {
            let before = self.estimate.pose();
            let bands = self.estimate.bands();
            let lb = datproc::local_bands(&lframe, before, &bands);
            let estimate_x_m = lframe.to_local(before).x_m;
            match datproc::match_notch(measured_x_m, estimate_x_m, &lb, &board.notch_x_m) {
                NotchMatch::Identified { true_x_m } => {
                    events.push(GuidanceEvent::NotchIdentified { sensor, measured_x_m, true_x_m });
                    if enabled {
                        let lateral = self.lateral(&lframe, before, &lb);
                        let dx_m = true_x_m - measured_x_m;
                        let c = datproc::correct_full(&lframe, before, &bands, dx_m, lateral);
                        if self.apply(before, c, events) {
                            self.exec.track_offset_m += dx_m;
                            corrected = true;
                        }
                    }
                }
                NotchMatch::Spurious => {
                    events.push(GuidanceEvent::SpuriousNotch { sensor, measured_x_m })
                }
                NotchMatch::Ambiguous { candidates } => {
                    events.push(GuidanceEvent::AmbiguousNotch { sensor, measured_x_m, candidates });
                    if enabled {
                        self.lose("notch ambiguous within the x error band".into(), events);
                        break;
                    }
                }
            }
        }
        Some((report, corrected))
    }

    /// The lateral state for a full correction (8.7: "y and θ' would have
    /// been corrected immediately before the notch"): θ' of the estimate
    /// (corrected at every accepted measurement) and y of the last accepted
    /// measurement carried forward by the odometric change in y since — on
    /// an axis-parallel path that is the estimate's own y, on an oblique one
    /// it puts the measured y into the global pose. Half-widths: the
    /// measurement's δy and the current heading band.
    fn lateral(&self, frame: &LocalFrame, estimate: Pose, lb: &LocalBands) -> datproc::Lateral {
        let local = frame.to_local(estimate);
        let half_heading_rad = 0.5 * (lb.heading.1 - lb.heading.0);
        match self.exec.last_accepted {
            Some((m, y_after)) => datproc::Lateral {
                y_m: m.y_m + (local.y_m - y_after),
                heading_rad: local.heading_rad,
                half_y_m: m.half_y_m,
                half_heading_rad,
            },
            None => datproc::Lateral {
                y_m: local.y_m,
                heading_rad: local.heading_rad,
                half_y_m: 0.5 * (lb.y.1 - lb.y.0),
                half_heading_rad,
            },
        }
    }

    /// Apply a correction unless it is implausibly large (lost, 6.12).
    fn apply(
        &mut self,
        before: Pose,
        c: datproc::Correction,
        events: &mut Vec<GuidanceEvent>,
    ) -> bool {
        let moved = (c.pose.x_m - before.x_m).hypot(c.pose.y_m - before.y_m);
        if moved > self.cfg.correction.max_correction_m {
            self.lose(format!("correction of {moved:.3} m exceeds the limit"), events);
            return false;
        }
        let bands = if self.cfg.bands.count_quantisation {
            let margin = crate::bands::quantisation_margin(&self.cfg.geometry);
            crate::bands::with_quantisation(&self.estimate.bands(), &c.bands, margin)
        } else {
            c.bands
        };
        match self.estimate.reset(c.pose, bands) {
            Ok(()) => {
                events.push(datproc::corrected_event(before, &c));
                true
            }
            Err(e) => {
                events.push(GuidanceEvent::CorrectionRefused {
                    refusal: CorrectionRefusal::Geometry { detail: e.to_string() },
                });
                false
            }
        }
    }
}

/// A line, curve or wall follow (not a stop).
fn moving_command(cmd: &PreparedCommand) -> bool {
    cmd.geometry.is_some()
}

/// Heading change per metre travelled that the wheel speeds applied over
/// the interval command: eq. 5.4 per unit of the mean travel, `2 (v₁ −
/// v₂) / (W_b (v₁ + v₂))` (left 1, right 2; the steps-to-metres factor of
/// the wheel speeds cancels). The stepper motors follow their step rates,
/// so this is the interval's turn rate without the encoders' quantisation
/// (§7.3.2: one count is 0.5° of heading), which over one interval
/// would swamp it (a 0.44 rad/m rate step at 2 cm of travel). 0 when the vehicle is (nearly) not moving.
fn commanded_turn_per_m(wheels: WheelOutput, wheelbase_m: f64) -> f64 {
    let (left, right) = (wheels.left_steps_per_s, wheels.right_steps_per_s);
    let mean = 0.5 * (left + right);
    let rate = (left - right) / (wheelbase_m * mean);
    if mean.abs() > 1e-9 && rate.is_finite() { rate } else { 0.0 }
}
