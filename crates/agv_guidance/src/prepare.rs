//! The one setup path (DESIGN: "one `prepare` used by sim, replay and
//! import"): a command queue (thesis text or commands) + the path start +
//! the initial estimate and bands + the vehicle configuration + the board
//! map + the calibration → the [`GuidanceSetup`] the core runs.
//!
//! In the order of the rig's menu (§6.7–§6.10): the queue is parsed
//! (§6.2 text format), `stpchk`ed (§6.10: a stop is appended when the last
//! command is not one), validated against the vehicle's limits from the
//! path start (§6.7), checked for boards in the vehicle's way (our rule: a
//! board across the path is a broken set-up, corrections or not), and —
//! when corrections are wanted — board-searched (§6.9: without it the core
//! believes it sees no board, as in the uncorrected runs of §8.10.1).
//!
//! Invariants (tested in `tests/tests/experiments/determinism.rs`):
//! * a pure function of its request;
//! * idempotent on its own output: preparing the commands of a prepared
//!   setup (what a log stores in `/agv/commands`) with the same request
//!   gives the same setup, so replay runs exactly what the simulator ran.

use agv_types::calibration::Calibration;
use agv_types::command::{Queue, QueueError, parse_queue};
use agv_types::state::PoseBands;
use agv_types::{BoardMap, Command, Pose, VehicleConfig};

use crate::board_search::{BoardSearchError, BoardSearchReport, board_search};
use crate::clearance::{Obstruction, obstructions};
use crate::guidance::GuidanceSetup;
use crate::queue::{self, Stpchk, ValidationError};

/// Where the commands come from.
#[derive(Debug, Clone, Copy)]
pub enum QueueSource<'a> {
    /// Thesis text lines (§6.2), e.g. a scenario's or a rig's `queue.txt`.
    Text { text: &'a str },
    /// Commands already parsed, e.g. the `commands` a log stores.
    Commands { commands: &'a [Command] },
}

/// Everything [`prepare`] needs.
#[derive(Debug, Clone, Copy)]
pub struct SetupRequest<'a> {
    /// Names the queue in messages (a file path, `log.mcap: /agv/commands`).
    pub source_name: &'a str,
    pub queue: QueueSource<'a>,
    /// Start of the queue's first segment: the vehicle's belief at start
    /// (its estimate), from which the queue is validated (§6.7).
    pub path_start: Pose,
    /// The core's odometric estimate at power-up and its error bands
    /// (§4.4.2).
    pub initial_estimate: Pose,
    pub initial_bands: PoseBands,
    pub config: &'a VehicleConfig,
    pub boards: &'a BoardMap,
    /// Run board search (§6.9): the only way commands get boards to
    /// correct from.
    pub board_search: bool,
    pub calibration: &'a Calibration,
}

/// The prepared setup and what preparing did to the queue.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub setup: GuidanceSetup,
    /// What `stpchk` did (the user is told of an appended stop, §6.10).
    pub stpchk: Stpchk,
    /// Which commands found a board (`None` without board search).
    pub board_search: Option<BoardSearchReport>,
}

impl Prepared {
    /// Whether `stpchk` appended a stop.
    pub fn appended_stop(&self) -> bool {
        self.stpchk == Stpchk::AppendedStop
    }

    /// The commands the core runs, in order (what a log stores).
    pub fn commands(&self) -> Vec<Command> {
        self.setup.queue.commands.iter().map(|c| c.command.clone()).collect()
    }
}

/// Why a set-up cannot be prepared.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrepareError {
    /// The queue text does not parse (the error names the line).
    #[error(transparent)]
    Parse(#[from] QueueError),
    /// The queue breaks a rule of §6.7 (the error names command and rule).
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// A board lies across or on the path.
    #[error("{source_name}: {obstruction}")]
    Obstructed { source_name: String, obstruction: Obstruction },
    /// A wall-follow command has no board, or board search disagrees (§6.9).
    #[error(transparent)]
    BoardSearch(#[from] BoardSearchError),
}

/// Prepare a run (see the module docs for the steps).
pub fn prepare(request: &SetupRequest<'_>) -> Result<Prepared, PrepareError> {
    let mut parsed = match request.queue {
        QueueSource::Text { text } => parse_queue(text, request.source_name)?,
        QueueSource::Commands { commands } => {
            Queue::from_commands(request.source_name, commands.to_vec())
        }
    };
    let stpchk = queue::stpchk(&mut parsed);
    let mut prepared = queue::validate(&parsed, request.path_start, request.config)?;
    if let Some(o) = obstructions(&prepared, request.boards, &request.config.geometry).first() {
        return Err(PrepareError::Obstructed {
            source_name: request.source_name.to_string(),
            obstruction: o.clone(),
        });
    }
    let board_search = if request.board_search {
        Some(board_search(&mut prepared, request.boards, &request.config.geometry)?)
    } else {
        None
    };
    Ok(Prepared {
        setup: GuidanceSetup {
            config: request.config.clone(),
            queue: prepared,
            characterisation: request.calibration.characterisation.clone(),
            thresholds: request.calibration.thresholds.clone(),
            initial_estimate: request.initial_estimate,
            initial_bands: request.initial_bands,
        },
        stpchk,
        board_search,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::Board;

    fn request<'a>(
        queue: QueueSource<'a>,
        config: &'a VehicleConfig,
        boards: &'a BoardMap,
        calibration: &'a Calibration,
    ) -> SetupRequest<'a> {
        SetupRequest {
            source_name: "test",
            queue,
            path_start: Pose::new(0.0, 0.0, 0.0),
            initial_estimate: Pose::new(0.0, 0.0, 0.0),
            initial_bands: PoseBands::at(Pose::new(0.0, 0.0, 0.0)),
            config,
            boards,
            board_search: true,
            calibration,
        }
    }

    #[test]
    fn stpchk_appends_a_stop_and_preparing_the_result_again_changes_nothing() {
        let cfg = VehicleConfig::default();
        let boards = BoardMap::default();
        let cal = Calibration::shipped().unwrap();
        let text = "LF,F,0.2,0.0,2.0,0.0";
        let first = prepare(&request(QueueSource::Text { text }, &cfg, &boards, &cal)).unwrap();
        assert!(first.appended_stop());
        assert!(first.setup.queue.ends_with_stop());
        let commands = first.commands();
        let again =
            prepare(&request(QueueSource::Commands { commands: &commands }, &cfg, &boards, &cal))
                .unwrap();
        assert_eq!(again.stpchk, Stpchk::AlreadyStops);
        // The same rows; only the text line numbers are gone.
        let unlined = |q: &crate::queue::PreparedQueue| {
            q.commands
                .iter()
                .map(|c| crate::queue::PreparedCommand { line: None, ..c.clone() })
                .collect::<Vec<_>>()
        };
        assert_eq!(unlined(&again.setup.queue), unlined(&first.setup.queue));
    }

    #[test]
    fn a_board_across_the_path_is_refused_by_name() {
        let cfg = VehicleConfig::default();
        // A board crossing the line 1 m ahead, from 0.5 m left to 0.5 m right.
        let board = Board {
            name: "wall".into(),
            start_x_m: 1.0,
            start_y_m: -0.5,
            heading_rad: std::f64::consts::FRAC_PI_2,
            length_m: 1.0,
            notch_centres_m: vec![],
            notch_length_m: 0.1,
            notch_depth_m: 0.04,
        };
        let boards = BoardMap { boards: vec![board] };
        let cal = Calibration::shipped().unwrap();
        let text = "LF,F,0.2,0.0,2.0,0.0\nST,0";
        let e = prepare(&request(QueueSource::Text { text }, &cfg, &boards, &cal)).unwrap_err();
        assert!(matches!(e, PrepareError::Obstructed { .. }), "{e}");
        assert!(e.to_string().contains("wall"), "{e}");
    }
}
