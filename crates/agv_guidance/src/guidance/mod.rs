//! The guidance step API: one call per control interval, in the order of
//! the rig's control interrupt *cisr* (§6.2): *odom* (§5.6, §4.4.2) →
//! *localpos* (§5.7) → *datproc* (§6.12, chapter 8) → *correct* (§6.12,
//! §4.3, §8.7) → *ramp* (§6.13) → *controller* (§6.14, §7.1–§7.6,
//! with *transform* of §6.15) → *wspout* (§5.8, §6.16); plus the command
//! sequencing of *execute*, *cprep* and *dmon* (§6.10) and the obstacle
//! monitor (§6.17). [`Guidance::step`] reads as that list.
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
//!   the one board notch inside the x band) and never widens a band;
//! * the setup ([`Plan`]) is never changed by a step; the current command
//!   is borrowed from it, not copied.
//!
//! Sequencing (§6.10): a line or curve ends when the distance remaining
//! reaches zero, or — with a stop next — when the ramp-down of §6.13 has
//! brought the vehicle to rest within [`END_TOLERANCE_M`] of the end. A
//! stop entered at speed keeps steering along the last path while the
//! base speed ramps to zero; its wait starts at rest.
//!
//! The estimate is localised after odometry, and again only when the
//! interval changed it or its path (a new segment, a correction).

pub mod adapt;
mod correct;
mod datproc;
pub mod report;

pub use correct::{Feedback, LocalBands, NOTCH_X_HALF_WIDTH_M, local_bands};
pub use report::{
    CorrectionKind, CorrectionRefusal, DatprocReport, GuidanceEvent, Measurement, RangeSample,
    SensorReport, StepOutput,
};

use agv_types::calibration::{GradientThresholdTable, SonarCharacterisation};
use agv_types::config::VehicleConfig;
use agv_types::frame::LocalFrame;
use agv_types::state::{AbortReason, FaultStage, LostReason, PoseBands, Status, StepState};
use agv_types::{Command, ControlFrame, EncoderSample, LocalPose, Pose, SensorId, WheelOutput};

use crate::bands::ErrorBands;
use crate::control::{ControlInput, ControlOutput, Controller, SteeringScale};
use crate::local_frame::PathSegment;
use crate::odometry::counts_delta;
use crate::queue::{BoardView, PreparedCommand, PreparedQueue};
use crate::sonar::ranging::Ranger;
use crate::sound::speed_of_sound_m_s;
use crate::speed::{ObstacleMonitor, SpeedInput, SpeedPhase, SpeedState, SpeedStep};
use crate::wheels::{steps_per_metre, wheel_outputs};
use adapt::OdometryFilter;

use correct::{CorrectInput, Corrector};
use datproc::{Interval, Sensed, Tracks};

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
/// this close to its end (the ramp of §6.13 ends at zero speed, possibly a
/// little short of the end, since `r_d` has a lower limit).
pub const END_TOLERANCE_M: f64 = 0.02;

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

/// The fixed part of a run: the prepared setup and what the
/// configuration derives. A step never changes it.
#[derive(Debug, Clone)]
struct Plan {
    cfg: VehicleConfig,
    queue: PreparedQueue,
    characterisation: SonarCharacterisation,
    ranger: Ranger,
    speed_of_sound_m_s: f64,
    interval_s: f64,
}

impl Plan {
    fn command(&self, index: usize) -> Option<&PreparedCommand> {
        self.queue.commands.get(index)
    }
}

/// The state of the executing command (§6.10).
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
}

impl Execution {
    fn new(index: usize, path: Option<PathSegment>) -> Self {
        Self { index, path, path_command: index, swept_hint_rad: 0.0, stopped_for_s: 0.0 }
    }
}

/// The previous frame's stamp and counters.
#[derive(Debug, Clone, Copy)]
struct LastFrame {
    stamp_ns: u64,
    encoders: EncoderSample,
}

/// The interval a frame closes: the previous frame (none for the first)
/// and the interval's start (the frame's own stamp for the first).
#[derive(Debug, Clone, Copy)]
struct Since {
    previous: Option<LastFrame>,
    start_ns: u64,
}

/// The estimate in the current segment's frame (§5.7).
#[derive(Debug, Clone, Copy, Default)]
struct Localised {
    local: LocalPose,
    /// Signed distance remaining, L (eq. 5.22).
    remaining_m: f64,
}

/// A board beside a straight segment: where datproc and correct work.
#[derive(Debug, Clone, Copy)]
struct Beside<'a> {
    board: &'a BoardView,
    frame: LocalFrame,
}

impl<'a> Beside<'a> {
    fn of(cmd: &'a PreparedCommand) -> Option<Self> {
        let board = cmd.board.as_ref()?;
        let frame = line_frame(&cmd.path()?)?;
        Some(Self { board, frame })
    }
}

/// What one interval produced, gathered for the output.
#[derive(Debug, Default)]
struct Tick {
    here: Localised,
    speed: Option<SpeedStep>,
    control: Option<ControlOutput>,
    datproc: Option<DatprocReport>,
    events: Vec<GuidanceEvent>,
}

/// The mutable state of a run.
#[derive(Debug, Clone)]
struct Run {
    estimate: ErrorBands,
    controller: Controller,
    speed: SpeedState,
    obstacle: ObstacleMonitor,
    tracks: Tracks,
    corrector: Corrector,
    exec: Execution,
    status: Status,
    frame: u64,
    last: Option<LastFrame>,
    /// Local x at the previous tick (for the x association of datproc),
    /// in the current segment.
    prev_local_x_m: Option<f64>,
    /// Wheel outputs of the last interval.
    last_wheels: WheelOutput,
    /// The on-line odometric calibration, when `adaptation.enabled`.
    adaptation: Option<OdometryFilter>,
}

/// The guidance core of one run.
#[derive(Debug, Clone)]
pub struct Guidance {
    plan: Plan,
    run: Run,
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
            wheelbase_m: config.geometry.effective_wheelbase_m(),
            steps_per_metre: steps_per_metre(&config.geometry, &config.drive),
        };
        let first_path = queue.commands.first().and_then(PreparedCommand::path);
        let run = Run {
            estimate,
            controller: Controller::new(config.control.clone(), scale),
            speed: SpeedState::new(0.0),
            obstacle: ObstacleMonitor::default(),
            tracks: Tracks::new(&config, &thresholds),
            corrector: Corrector::default(),
            exec: Execution::new(0, first_path),
            status: Status::Running,
            frame: 0,
            last: None,
            prev_local_x_m: None,
            last_wheels: WheelOutput::default(),
            adaptation: config
                .adaptation
                .enabled
                .then(|| OdometryFilter::new(&config.adaptation, &config.geometry)),
        };
        let plan = Plan {
            ranger: Ranger::from_config(&config.sonar),
            interval_s: config.timing.control_interval_s,
            speed_of_sound_m_s,
            cfg: config,
            queue,
            characterisation,
        };
        Ok(Self { plan, run })
    }

    pub fn config(&self) -> &VehicleConfig {
        &self.plan.cfg
    }

    pub fn queue(&self) -> &PreparedQueue {
        &self.plan.queue
    }

    pub fn status(&self) -> &Status {
        &self.run.status
    }

    pub fn estimate(&self) -> Pose {
        self.run.estimate.pose()
    }

    /// One control interval (§6.2 *cisr*).
    pub fn step(&mut self, frame: &ControlFrame) -> StepOutput {
        let Guidance { plan, run } = self;
        let mut t = Tick::default();
        run.interrupt(plan, frame, &mut t);
        if run.status.is_terminal() {
            run.speed.halt();
            run.last_wheels = WheelOutput::default();
        }
        let (demand_speed_m_s, base_speed_m_s) =
            t.speed.map_or((0.0, run.speed.base_m_s()), |s| (s.demand_m_s, s.base_m_s));
        let mut state = StepState {
            stamp_ns: frame.stamp_ns,
            frame: run.frame,
            status: run.status.clone(),
            command_index: run.exec.index.min(plan.queue.commands.len().saturating_sub(1)),
            pose: run.estimate.pose(),
            bands: run.estimate.bands(),
            local: t.here.local,
            remaining_m: t.here.remaining_m,
            demand_speed_m_s,
            base_speed_m_s,
            wheels: run.last_wheels,
            obstacle: run.obstacle.is_set(),
            adaptation: run.adaptation.as_ref().map(OdometryFilter::state),
            ..StepState::default()
        };
        if let Some(c) = t.control {
            state.k_p = c.k_p;
            state.k_pd = c.k_pd;
            state.curvature = c.curvature;
        }
        run.frame += 1;
        StepOutput { state, datproc: t.datproc, events: t.events }
    }
}

impl Run {
    /// The control interrupt: the calls of §6.2 in order; returns early
    /// where the interval ends (a fault, a stop, a terminal status).
    fn interrupt(&mut self, plan: &Plan, frame: &ControlFrame, t: &mut Tick) {
        let Some(since) = self.accept(frame, t) else {
            t.here = self.localpos(plan, &mut t.events);
            return;
        };
        if let Some(previous) = since.previous {
            self.odom(plan, frame, previous, &mut t.events);
        }
        t.here = self.localpos(plan, &mut t.events);
        let Some(cmd) = self.dmon(plan, t) else { return };
        let obstacle_range_m = self.obstacle_monitor(plan, frame, cmd, &mut t.events);
        let beside = Beside::of(cmd);
        let sensed = beside.and_then(|b| self.datproc(plan, frame, since, b, t));
        let feedback = self.correct(plan, cmd, beside.zip(sensed), t);
        if self.status.is_terminal() {
            return;
        }
        let Some(speed) = self.ramp(plan, cmd, obstacle_range_m, t) else { return };
        if self.at_rest(plan, cmd, speed, t) {
            return;
        }
        let Some(control) = self.controller(plan, feedback, speed, t) else { return };
        self.wspout(plan, control, speed, &mut t.events);
    }

    /// The frame's stamp must increase (else the frame is ignored and
    /// `None` returned); remembers this frame for the next.
    fn accept(&mut self, frame: &ControlFrame, t: &mut Tick) -> Option<Since> {
        if let Some(prev) = self.last
            && frame.stamp_ns <= prev.stamp_ns
        {
            t.events.push(GuidanceEvent::TimeNotIncreasing {
                stamp_ns: frame.stamp_ns,
                previous_ns: prev.stamp_ns,
            });
            return None;
        }
        let now = LastFrame { stamp_ns: frame.stamp_ns, encoders: frame.encoders };
        let previous = self.last.replace(now);
        Some(Since { start_ns: previous.map_or(frame.stamp_ns, |p| p.stamp_ns), previous })
    }

    /// *odom* (§5.6, §4.4.2): pose and error bands from the counts since
    /// the previous frame.
    fn odom(
        &mut self,
        plan: &Plan,
        frame: &ControlFrame,
        prev: LastFrame,
        events: &mut Vec<GuidanceEvent>,
    ) {
        // With the on-line calibration, odometry uses its factors.
        let adapted = self.adaptation.as_ref().map(|a| a.geometry(&plan.cfg.geometry));
        let geometry = adapted.as_ref().unwrap_or(&plan.cfg.geometry);
        let expanded = counts_delta(&prev.encoders, &frame.encoders, geometry.counter_bits)
            .map_err(|e| e.to_string())
            .and_then(|(n1, n2)| {
                // With `adaptation.bands`, α/β from the calibration's σ.
                let adapted_bands =
                    self.adaptation.as_ref().filter(|_| plan.cfg.adaptation.bands).map(|a| {
                        let d1_m = f64::from(n1) * geometry.left_metres_per_count();
                        let d2_m = f64::from(n2) * geometry.right_metres_per_count();
                        a.band_constants(d1_m, d2_m, &plan.cfg.bands)
                    });
                let bands = adapted_bands.as_ref().unwrap_or(&plan.cfg.bands);
                self.estimate
                    .expand(n1, n2, geometry, bands)
                    .map(|()| (n1, n2))
                    .map_err(|e| e.to_string())
            });
        match expanded {
            Ok((n1, n2)) => {
                if let Some(a) = self.adaptation.as_mut() {
                    let d1_m = f64::from(n1) * geometry.left_metres_per_count();
                    let d2_m = f64::from(n2) * geometry.right_metres_per_count();
                    a.accumulate(d1_m, d2_m, geometry.wheelbase_m);
                }
            }
            Err(detail) => events.push(GuidanceEvent::EncoderFault { detail }),
        }
    }

    /// *localpos* (§5.7): the estimate in the current path's frame.
    fn localpos(&mut self, _plan: &Plan, events: &mut Vec<GuidanceEvent>) -> Localised {
        let pose = self.estimate.pose();
        match self.exec.path.map(|p| p.to_local(pose, self.exec.swept_hint_rad)) {
            Some(Ok(seg)) => {
                self.exec.swept_hint_rad = seg.swept_rad;
                Localised { local: seg.local, remaining_m: seg.remaining_m }
            }
            Some(Err(e)) => {
                events.push(GuidanceEvent::LocalisationFailed { detail: e.to_string() });
                Localised::default()
            }
            None => Localised::default(),
        }
    }

    /// *dmon* (§6.10.2): a moving segment with no distance left ends; the
    /// command to execute this interval, `None` once the run is over.
    fn dmon<'p>(&mut self, plan: &'p Plan, t: &mut Tick) -> Option<&'p PreparedCommand> {
        if self.status.is_terminal() {
            return None;
        }
        let moving = plan.command(self.exec.index).is_some_and(moving_command);
        if moving && t.here.remaining_m <= 0.0 {
            self.advance(plan, &mut t.events);
            t.here = self.localpos(plan, &mut t.events);
            if self.status.is_terminal() {
                return None;
            }
        }
        plan.command(self.exec.index)
    }

    /// Move to the next command (§6.10 *execute*). A stop keeps the last
    /// moving path (and its curve hint) so that the vehicle can be steered
    /// to rest along it.
    fn advance(&mut self, plan: &Plan, events: &mut Vec<GuidanceEvent>) {
        let index = self.exec.index + 1;
        match plan.command(index) {
            Some(cmd) => {
                match cmd.path() {
                    Some(p) => {
                        self.exec = Execution::new(index, Some(p));
                        self.corrector.new_segment();
                    }
                    None => {
                        self.exec = Execution { index, stopped_for_s: 0.0, ..self.exec.clone() };
                        self.corrector.enter_stop();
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

    /// The obstacle sensor (§6.17) looks forward: it guards forward travel.
    /// The range taken is the second smallest of the interval's readings,
    /// so that one spurious low reading (§8.3) does not stop the vehicle;
    /// a real obstacle echoes on every transmit (ten per interval).
    /// Returns the range the speed control must respect.
    fn obstacle_monitor(
        &mut self,
        plan: &Plan,
        frame: &ControlFrame,
        cmd: &PreparedCommand,
        events: &mut Vec<GuidanceEvent>,
    ) -> Option<f64> {
        let mut obstacle_ranges: Vec<f64> = frame
            .echoes
            .iter()
            .filter(|e| e.sensor == SensorId::Obstacle)
            .filter_map(|e| plan.ranger.range_m(e, plan.speed_of_sound_m_s).ok())
            .collect();
        obstacle_ranges.sort_by(f64::total_cmp);
        let nearest_obstacle_m = obstacle_ranges.get(1).copied();
        let was_set = self.obstacle.is_set();
        let travelled_m = self.speed.base_m_s() * plan.interval_s;
        // Silent below the reading floor or the standoff (with 5 cm for the
        // range offset, Table 4.1): an obstacle that close cannot be seen
        // to go, so the flag holds (§6.17: the horn stays on until one
        // second after the object is removed).
        let blind_below_m =
            plan.cfg.sonar.min_range_m.max(plan.cfg.speed.obstacle_standoff_m) + 0.05;
        let range_m = self.obstacle.update(
            nearest_obstacle_m,
            travelled_m,
            blind_below_m,
            &plan.cfg.speed,
            plan.interval_s,
        );
        if was_set != self.obstacle.is_set() {
            events.push(GuidanceEvent::Obstacle { set: !was_set, range_m });
        }
        match cmd.direction {
            agv_types::Direction::Forward => range_m,
            agv_types::Direction::Reverse => None,
        }
    }

    /// *datproc* (§6.12) beside a board: lines, notches and a position
    /// measurement from the interval's echoes, once the reference point is
    /// inside the board window. First the lost check of §4.4.2 (2).
    fn datproc(
        &mut self,
        plan: &Plan,
        frame: &ControlFrame,
        since: Since,
        beside: Beside<'_>,
        t: &mut Tick,
    ) -> Option<Sensed> {
        if correct::lost_along_board(&plan.cfg, &self.estimate, &beside.frame, beside.board) {
            self.lose(LostReason::BandAlongBoard, &mut t.events);
            return None;
        }
        let local = t.here.local;
        let board = beside.board;
        if local.x_m < board.x0_m || local.x_m > board.x1_m {
            return None;
        }
        let ctx = Interval {
            cfg: &plan.cfg,
            characterisation: &plan.characterisation,
            ranger: plan.ranger,
            speed_of_sound_m_s: plan.speed_of_sound_m_s,
            board,
            x_prev_m: self.prev_local_x_m.unwrap_or(local.x_m),
            x_now_m: local.x_m,
            t_prev_ns: since.start_ns,
            t_now_ns: frame.stamp_ns,
            heading_local_rad: local.heading_rad,
            turn_per_m: commanded_turn_per_m(self.last_wheels, &plan.cfg.geometry),
            track_offset_m: self.corrector.track_offset_m(),
            along_half_width_m: crate::bands::half_width_along_m(
                &self.estimate.bands(),
                beside.frame.heading_rad,
            ),
        };
        Some(datproc::datproc(&mut self.tracks, &ctx, &frame.echoes))
    }

    /// *correct* (§6.12, §4.3, §8.7) and the feedback the controller
    /// steers on: the local pose (relocalised after a correction) or, in
    /// wall following, the sonar's own (y, θ') (§5.2).
    fn correct(
        &mut self,
        plan: &Plan,
        cmd: &PreparedCommand,
        sensed: Option<(Beside<'_>, Sensed)>,
        t: &mut Tick,
    ) -> Feedback {
        if let Some((beside, sensed)) = sensed {
            let input = CorrectInput {
                cfg: &plan.cfg,
                frame: &beside.frame,
                board: beside.board,
                sensed: &sensed,
                local_x_m: t.here.local.x_m,
            };
            let outcome = self.corrector.correct(&input, &mut self.estimate, &mut t.events);
            if let (Some(a), Some(fix)) = (self.adaptation.as_mut(), outcome.heading_fix) {
                a.fix(fix);
            }
            if let Some(reason) = outcome.lost {
                self.status = Status::Lost { reason };
            }
            if outcome.corrected {
                t.here = self.localpos(plan, &mut t.events);
            }
            t.datproc = Some(sensed.report);
        }
        self.prev_local_x_m = Some(t.here.local.x_m);
        let local = t.here.local;
        let odometric = Feedback { y_m: local.y_m, heading_rad: local.heading_rad };
        match cmd.command {
            Command::WallFollow { .. } => {
                self.corrector.wall_follow_feedback(local.x_m).unwrap_or(odometric)
            }
            _ => odometric,
        }
    }

    /// *ramp* (§6.13): the base speed of the interval.
    fn ramp(
        &mut self,
        plan: &Plan,
        cmd: &PreparedCommand,
        obstacle_range_m: Option<f64>,
        t: &mut Tick,
    ) -> Option<SpeedStep> {
        let next_demand_m_s = plan.command(self.exec.index + 1).map_or(0.0, |c| c.speed_m_s);
        let speed_in = SpeedInput {
            demand_m_s: cmd.speed_m_s,
            next_demand_m_s: if moving_command(cmd) { next_demand_m_s } else { 0.0 },
            remaining_m: t.here.remaining_m.max(0.0),
            obstacle_range_m,
        };
        match self.speed.step(&speed_in, &plan.cfg.speed, plan.interval_s) {
            Ok(s) => {
                t.speed = Some(s);
                Some(s)
            }
            Err(e) => {
                let reason =
                    AbortReason::Fault { stage: FaultStage::SpeedControl, detail: e.to_string() };
                self.abort(reason, &mut t.events);
                None
            }
        }
    }

    /// *dmon* at rest (§6.10): a segment with a stop next ends once the
    /// ramp-down has brought the vehicle to rest near its end; a stop
    /// waits at rest (*stopmon*). True when the interval ends here.
    fn at_rest(
        &mut self,
        plan: &Plan,
        cmd: &PreparedCommand,
        speed: SpeedStep,
        t: &mut Tick,
    ) -> bool {
        let next_demand_m_s = plan.command(self.exec.index + 1).map_or(0.0, |c| c.speed_m_s);
        if moving_command(cmd)
            && next_demand_m_s <= 0.0
            && speed.phase == SpeedPhase::EndRampDown
            && speed.base_m_s <= 0.0
            && t.here.remaining_m <= END_TOLERANCE_M
        {
            self.last_wheels = WheelOutput::default();
            self.advance(plan, &mut t.events);
            return true;
        }
        if let Command::Stop { wait_s } = cmd.command
            && speed.base_m_s <= 0.0
        {
            self.last_wheels = WheelOutput::default();
            self.controller.reset();
            if self.exec.stopped_for_s + 1e-9 >= wait_s {
                self.advance(plan, &mut t.events);
            } else {
                self.exec.stopped_for_s += plan.interval_s;
            }
            return true;
        }
        false
    }

    /// *controller* (§6.14, §7.1–§7.6) with *transform* (§6.15), along the
    /// command's path — or, in a stop still rolling, the last path.
    fn controller(
        &mut self,
        plan: &Plan,
        feedback: Feedback,
        speed: SpeedStep,
        t: &mut Tick,
    ) -> Option<ControlOutput> {
        let path_cmd = plan.command(self.exec.path_command)?;
        let y_offset_m = match path_cmd.command {
            Command::LineFollow { .. } => path_cmd.offset_m,
            _ => 0.0,
        };
        let control = self.controller.step(&ControlInput {
            y_m: feedback.y_m,
            heading_rad: feedback.heading_rad,
            y_offset_m,
            segment_curvature_per_m: path_cmd.curvature_per_m,
            speed_m_s: speed.base_m_s,
            direction: path_cmd.direction,
        });
        let control = match control {
            Ok(c) => c,
            Err(e) => {
                let reason =
                    AbortReason::Fault { stage: FaultStage::Controller, detail: e.to_string() };
                self.abort(reason, &mut t.events);
                return None;
            }
        };
        t.control = Some(control);
        if let Some(rule) = control.abort {
            self.abort(AbortReason::Rule(rule), &mut t.events);
            return None;
        }
        Some(control)
    }

    /// *wspout* (§5.8, §6.16): the wheel step rates of the interval.
    fn wspout(
        &mut self,
        plan: &Plan,
        control: ControlOutput,
        speed: SpeedStep,
        events: &mut Vec<GuidanceEvent>,
    ) {
        let Some(path_cmd) = plan.command(self.exec.path_command) else { return };
        let signed_speed = path_cmd.direction.sign() * speed.base_m_s;
        let geometry = &plan.cfg.geometry;
        match wheel_outputs(
            signed_speed,
            control.curvature.applied_per_m,
            geometry,
            &plan.cfg.drive,
        ) {
            Ok(w) => self.last_wheels = w.output,
            Err(e) => {
                let reason =
                    AbortReason::Fault { stage: FaultStage::WheelSpeeds, detail: e.to_string() };
                self.abort(reason, events);
            }
        }
    }

    fn abort(&mut self, reason: AbortReason, events: &mut Vec<GuidanceEvent>) {
        events.push(GuidanceEvent::Aborted { reason: reason.clone() });
        self.status = Status::Aborted { reason };
    }

    fn lose(&mut self, reason: LostReason, events: &mut Vec<GuidanceEvent>) {
        events.push(GuidanceEvent::Lost { reason: reason.clone() });
        self.status = Status::Lost { reason };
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
/// would swamp it (a 0.44 rad/m rate step at 2 cm of travel). 0 when the
/// vehicle is (nearly) not moving. With calibrated wheels each step rate
/// is weighted by its wheel's distance per count over the mean (`k₁/k_dr`,
/// `k₂/k_dr`: exactly 1 at `E_d = 1`) and `W_b` is the effective wheelbase.
fn commanded_turn_per_m(wheels: WheelOutput, geometry: &agv_types::config::Geometry) -> f64 {
    let k = geometry.metres_per_count;
    let left = wheels.left_steps_per_s * (geometry.left_metres_per_count() / k);
    let right = wheels.right_steps_per_s * (geometry.right_metres_per_count() / k);
    let mean = 0.5 * (left + right);
    let rate = (left - right) / (geometry.effective_wheelbase_m() * mean);
    if mean.abs() > 1e-9 && rate.is_finite() { rate } else { 0.0 }
}
