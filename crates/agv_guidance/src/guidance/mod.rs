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
//!   at zero.

mod datproc;
pub mod report;

pub use datproc::{LocalBands, NOTCH_X_HALF_WIDTH_M, local_bands, mount};
pub use report::{
    CorrectionKind, CorrectionRefusal, DatprocReport, GuidanceEvent, Measurement, SensorReport,
    StepOutput,
};

use agv_types::calibration::SonarCharacterisation;
use agv_types::config::VehicleConfig;
use agv_types::frame::LocalFrame;
use agv_types::state::{PoseBands, Status, StepState};
use agv_types::{Command, ControlFrame, EncoderSample, LocalPose, Pose, SensorId};

use crate::bands::ErrorBands;
use crate::control::{ControlInput, Controller, SteeringScale};
use crate::local_frame::PathSegment;
use crate::odometry::counts_delta;
use crate::queue::{PreparedCommand, PreparedQueue};
use crate::sonar::notch::GradientThresholdTable;
use crate::sonar::ranging::Ranger;
use crate::sound::speed_of_sound_m_s;
use crate::speed::{ObstacleMonitor, SpeedInput, SpeedPhase, SpeedState};
use crate::wheels::{steps_per_metre, wheel_outputs};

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

/// The state of the executing command.
#[derive(Debug, Clone)]
struct Execution {
    index: usize,
    /// The path of the current (or, in a stop, the last moving) segment.
    path: Option<PathSegment>,
    /// Curve swept-angle hint (local_frame::CurvePath::to_local).
    swept_hint_rad: f64,
    /// Time spent stopped in a stop command.
    stopped_for_s: f64,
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
    /// Curvature applied in the last interval (for the state record).
    last_wheels: agv_types::WheelOutput,
}

/// The straight local frame of a line segment.
fn line_frame(path: &PathSegment) -> Option<LocalFrame> {
    match path {
        PathSegment::Line(l) => Some(LocalFrame {
            origin_x_m: l.start_x_m,
            origin_y_m: l.start_y_m,
            heading_rad: l.heading_rad,
        }),
        PathSegment::Curve(_) => None,
    }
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
            exec: Execution { index: 0, path: first_path, swept_hint_rad: 0.0, stopped_for_s: 0.0 },
            status: Status::Running,
            frame: 0,
            last: None,
            prev_local_x_m: None,
            last_wheels: agv_types::WheelOutput::default(),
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

    /// Move to the next command (6.10 *execute*).
    fn advance(&mut self, events: &mut Vec<GuidanceEvent>) {
        self.exec.index += 1;
        self.exec.swept_hint_rad = 0.0;
        self.exec.stopped_for_s = 0.0;
        self.tracks.reset();
        self.prev_local_x_m = None;
        match self.queue.commands.get(self.exec.index) {
            Some(cmd) => {
                if let Some(p) = cmd.path() {
                    self.exec.path = Some(p);
                }
                events.push(GuidanceEvent::CommandStarted { index: cmd.index, text: cmd.text() });
            }
            None => {
                self.status = Status::Finished;
                events.push(GuidanceEvent::Finished);
            }
        }
    }

    /// Local pose and signed remaining distance in the current path.
    fn localise(&mut self) -> (LocalPose, f64) {
        let pose = self.estimate.pose();
        match self.exec.path.map(|p| p.to_local(pose, self.exec.swept_hint_rad)) {
            Some(Ok(seg)) => {
                self.exec.swept_hint_rad = seg.swept_rad;
                (seg.local, seg.remaining_m)
            }
            _ => (LocalPose::default(), 0.0),
        }
    }

    /// One control interval.
    pub fn step(&mut self, frame: &ControlFrame) -> StepOutput {
        let mut events = Vec::new();
        if let Some((prev_ns, _)) = self.last
            && frame.stamp_ns <= prev_ns
        {
            events.push(GuidanceEvent::TimeNotIncreasing {
                stamp_ns: frame.stamp_ns,
                previous_ns: prev_ns,
            });
            return self.output(frame.stamp_ns, LocalPose::default(), 0.0, None, events, None);
        }
        let prev = self.last.replace((frame.stamp_ns, frame.encoders));
        let prev_ns = prev.map_or(frame.stamp_ns, |(t, _)| t);

        // odom (6.11): pose and error bands from the counts.
        if let Some((_, prev_enc)) = prev {
            match counts_delta(&prev_enc, &frame.encoders, self.cfg.geometry.counter_bits) {
                Ok((n1, n2)) => {
                    if let Err(e) =
                        self.estimate.expand(n1, n2, &self.cfg.geometry, &self.cfg.bands)
                    {
                        events.push(GuidanceEvent::EncoderFault { detail: e.to_string() });
                    }
                }
                Err(e) => events.push(GuidanceEvent::EncoderFault { detail: e.to_string() }),
            }
        }

        if self.status.is_terminal() {
            self.last_wheels = agv_types::WheelOutput::default();
            let (local, remaining) = self.localise();
            return self.output(frame.stamp_ns, local, remaining, None, events, None);
        }

        // localpos (5.7) and the end of segment (dmon, 6.10.2).
        let (mut local, mut remaining) = self.localise();
        let moving = self.command().is_some_and(|c| c.geometry.is_some());
        if moving && remaining <= 0.0 {
            self.advance(&mut events);
            (local, remaining) = self.localise();
        }

        // The obstacle sensor (6.17).
        let nearest_obstacle_m = frame
            .echoes
            .iter()
            .filter(|e| e.sensor == SensorId::Obstacle)
            .filter_map(|e| self.ranger.range_m(e, self.speed_of_sound_m_s).ok())
            .reduce(f64::min);
        let was_set = self.obstacle.is_set();
        let travelled_m = self.speed.base_m_s() * self.interval_s;
        let obstacle_range =
            self.obstacle.update(nearest_obstacle_m, travelled_m, &self.cfg.speed, self.interval_s);
        if was_set != self.obstacle.is_set() {
            events.push(GuidanceEvent::Obstacle { set: !was_set, range_m: obstacle_range });
        }

        // datproc / correct (6.12).
        let mut feedback = (local.y_m, local.heading_rad);
        let datproc = self.datproc(frame, prev_ns, local, &mut events);
        if let Some((report, corrected)) = &datproc {
            if *corrected {
                (local, remaining) = self.localise();
                feedback = (local.y_m, local.heading_rad);
            }
            // Wall following takes (y, θ') from the sonar directly (5.2).
            if let (Some(m), Some(Command::WallFollow { .. })) =
                (&report.measurement, self.command().map(|c| &c.command))
            {
                feedback = (m.y_m, m.heading_rad);
            }
        }
        self.prev_local_x_m = Some(local.x_m);
        if self.status.is_terminal() {
            self.speed.halt();
            self.last_wheels = agv_types::WheelOutput::default();
            return self.output(
                frame.stamp_ns,
                local,
                remaining,
                None,
                events,
                datproc.map(|d| d.0),
            );
        }

        // ramp (6.13), with the stop-command wait of 6.10.
        let Some(cmd) = self.command().cloned() else {
            return self.output(frame.stamp_ns, local, remaining, None, events, None);
        };
        let next_demand_m_s =
            self.queue.commands.get(self.exec.index + 1).map_or(0.0, |c| c.speed_m_s);
        let speed_in = SpeedInput {
            demand_m_s: cmd.speed_m_s,
            next_demand_m_s: if cmd.geometry.is_some() { next_demand_m_s } else { 0.0 },
            remaining_m: remaining.max(0.0),
            obstacle_range_m: obstacle_range,
        };
        let speed = match self.speed.step(&speed_in, &self.cfg.speed, self.interval_s) {
            Ok(s) => s,
            Err(e) => {
                self.abort(format!("speed control: {e}"), &mut events);
                return self.output(
                    frame.stamp_ns,
                    local,
                    remaining,
                    None,
                    events,
                    datproc.map(|d| d.0),
                );
            }
        };
        // dmon (6.10.2) with a stop ahead: the ramp-down of 6.13 ends at
        // zero speed, possibly a few millimetres short of the end (r_d has
        // a lower limit); the segment is then done.
        if cmd.geometry.is_some()
            && next_demand_m_s <= 0.0
            && speed.phase == SpeedPhase::EndRampDown
            && speed.base_m_s <= 0.0
        {
            self.advance(&mut events);
            self.last_wheels = agv_types::WheelOutput::default();
            return self.output(
                frame.stamp_ns,
                local,
                remaining,
                Some((speed.demand_m_s, speed.base_m_s)),
                events,
                datproc.map(|d| d.0),
            );
        }
        if let Command::Stop { wait_s } = cmd.command {
            if self.speed.base_m_s() <= 0.0 {
                if self.exec.stopped_for_s + 1e-9 >= wait_s {
                    self.advance(&mut events);
                } else {
                    self.exec.stopped_for_s += self.interval_s;
                }
            }
            self.last_wheels = agv_types::WheelOutput::default();
            self.controller.reset();
            let demand = Some((speed.demand_m_s, speed.base_m_s));
            return self.output(
                frame.stamp_ns,
                local,
                remaining,
                demand,
                events,
                datproc.map(|d| d.0),
            );
        }

        // controller (6.14, 7.1–7.6) and transform (6.15).
        let y_offset_m = match cmd.command {
            Command::LineFollow { .. } => cmd.offset_m,
            _ => 0.0,
        };
        let control = self.controller.step(&ControlInput {
            y_m: feedback.0,
            heading_rad: feedback.1,
            y_offset_m,
            segment_curvature_per_m: cmd.curvature_per_m,
            speed_m_s: speed.base_m_s,
            direction: cmd.direction,
        });
        let control = match control {
            Ok(c) => c,
            Err(e) => {
                self.abort(format!("controller: {e}"), &mut events);
                return self.output(
                    frame.stamp_ns,
                    local,
                    remaining,
                    None,
                    events,
                    datproc.map(|d| d.0),
                );
            }
        };
        if let Some(reason) = control.abort {
            self.abort(format!("{reason:?}"), &mut events);
            return self.output(
                frame.stamp_ns,
                local,
                remaining,
                None,
                events,
                datproc.map(|d| d.0),
            );
        }

        // wspout (5.8, 6.16).
        let signed_speed = cmd.direction.sign() * speed.base_m_s;
        match wheel_outputs(
            signed_speed,
            control.curvature.applied_per_m,
            &self.cfg.geometry,
            &self.cfg.drive,
        ) {
            Ok(w) => self.last_wheels = w.output,
            Err(e) => {
                self.abort(format!("wheel speeds: {e}"), &mut events);
                return self.output(
                    frame.stamp_ns,
                    local,
                    remaining,
                    None,
                    events,
                    datproc.map(|d| d.0),
                );
            }
        }
        let mut out = self.output(
            frame.stamp_ns,
            local,
            remaining,
            Some((speed.demand_m_s, speed.base_m_s)),
            events,
            datproc.map(|d| d.0),
        );
        out.state.k_p = control.k_p;
        out.state.k_pd = control.k_pd;
        out.state.curvature = control.curvature;
        out
    }

    fn abort(&mut self, reason: String, events: &mut Vec<GuidanceEvent>) {
        self.speed.halt();
        self.last_wheels = agv_types::WheelOutput::default();
        events.push(GuidanceEvent::Aborted { reason: reason.clone() });
        self.status = Status::Aborted { reason };
    }

    fn lose(&mut self, reason: String, events: &mut Vec<GuidanceEvent>) {
        self.speed.halt();
        self.last_wheels = agv_types::WheelOutput::default();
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
        let path = self.exec.path?;
        let lframe = line_frame(&path)?;
        // Lost (4.4.2 (2)): the band along the board spans two notches.
        if self.estimate.is_lost_along(lframe.heading_rad, &self.cfg.bands) {
            self.lose("odometric error band along the board reached ±0.5 m".into(), events);
            return None;
        }
        if local.x_m < board.x0_m || local.x_m > board.x1_m {
            return None;
        }
        let x_prev_m = self.prev_local_x_m.unwrap_or(local.x_m);
        let ctx = Interval {
            cfg: &self.cfg,
            characterisation: &self.characterisation,
            ranger: self.ranger,
            speed_of_sound_m_s: self.speed_of_sound_m_s,
            board,
            x_prev_m,
            x_now_m: local.x_m,
            t_prev_ns: prev_ns,
            t_now_ns: frame.stamp_ns,
            heading_local_rad: local.heading_rad,
        };
        let (mut report, results) = datproc::process(&mut self.tracks, &ctx, &frame.echoes);
        let measurement = datproc::measure(&ctx, &results);
        let before = self.estimate.pose();
        let bands = self.estimate.bands();
        let mut corrected = false;

        // A notch: full correction from the board's notch list (8.7).
        let notch = results
            .iter()
            .zip(&report.sensors)
            .find_map(|(r, s)| r.as_ref().and_then(|r| r.notch).map(|obs| (obs, s.sensor)));
        if let Some((obs, sensor)) = notch {
            let lb = datproc::local_bands(&lframe, before, &bands);
            match datproc::match_notch(&obs, local.x_m, &lb, &board.notch_x_m) {
                NotchMatch::Identified { true_x_m } => {
                    events.push(GuidanceEvent::NotchIdentified {
                        sensor,
                        measured_x_m: obs.notch_x_m,
                        true_x_m,
                    });
                    if self.cfg.correction.enabled {
                        let c = datproc::correct_full(
                            &lframe,
                            before,
                            &bands,
                            true_x_m - obs.notch_x_m,
                        );
                        corrected |= self.apply(before, c, events);
                    }
                }
                NotchMatch::Spurious => events
                    .push(GuidanceEvent::SpuriousNotch { sensor, measured_x_m: obs.notch_x_m }),
                NotchMatch::Ambiguous { candidates } => {
                    events.push(GuidanceEvent::AmbiguousNotch {
                        sensor,
                        measured_x_m: obs.notch_x_m,
                        candidates,
                    });
                    self.lose("notch ambiguous within the x error band".into(), events);
                    return Some((report, corrected));
                }
            }
        }

        // (y, θ') from both lines, and the lateral correction (4.3, 6.12).
        match measurement {
            Ok(m) => {
                report.measurement = Some(m);
                if !self.cfg.correction.enabled {
                    events.push(GuidanceEvent::CorrectionRefused {
                        refusal: CorrectionRefusal::Disabled,
                    });
                } else if !corrected {
                    let est = self.estimate.pose();
                    let bands = self.estimate.bands();
                    match datproc::correct_lateral(&lframe, est, &bands, &m) {
                        Ok(c) => corrected |= self.apply(est, c, events),
                        Err(refusal) => events.push(GuidanceEvent::CorrectionRefused { refusal }),
                    }
                }
            }
            Err(refusal) => events.push(GuidanceEvent::CorrectionRefused { refusal }),
        }
        Some((report, corrected))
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
        match self.estimate.reset(c.pose, c.bands) {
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

    fn output(
        &mut self,
        stamp_ns: u64,
        local: LocalPose,
        remaining_m: f64,
        speeds: Option<(f64, f64)>,
        events: Vec<GuidanceEvent>,
        datproc: Option<DatprocReport>,
    ) -> StepOutput {
        let (demand, base) = speeds.unwrap_or((0.0, self.speed.base_m_s()));
        let state = StepState {
            stamp_ns,
            frame: self.frame,
            status: self.status.clone(),
            command_index: self.exec.index.min(self.queue.commands.len().saturating_sub(1)),
            pose: self.estimate.pose(),
            bands: self.estimate.bands(),
            local,
            remaining_m,
            demand_speed_m_s: demand,
            base_speed_m_s: base,
            k_p: 0.0,
            k_pd: 0.0,
            curvature: Default::default(),
            wheels: self.last_wheels,
            obstacle: self.obstacle.is_set(),
        };
        self.frame += 1;
        StepOutput { state, datproc, events }
    }
}
