//! `agvtool queue`: check and print command queues (thesis §5.2, §6.7, §6.9,
//! §6.10).

use std::path::PathBuf;

use agv_guidance::board_search::board_search;
use agv_guidance::clearance::obstructions;
use agv_guidance::queue::{self, Stpchk};
use agv_types::angle::rad_to_deg;
use agv_types::command::parse_queue;
use agv_types::{Pose, VehicleConfig};
use anyhow::{Context, Result};
use clap::Subcommand;

use crate::exit::{ArgError, Outcome};
use crate::io::read_text;
use crate::load;

#[derive(Debug, Subcommand)]
pub enum QueueCommand {
    /// Validate a queue file (§6.7), append the final stop if missing
    /// (stpchk, §6.10) and print it in the thesis' format; with --boards,
    /// also the board search (§6.9): y_lw, x0, x1 and observable notches.
    Check {
        /// Queue file: one command per line (`LF,F,0.2,0.0,5.0,0.0`), `#` comments.
        file: PathBuf,
        /// Board map (TOML) for the board search.
        #[arg(long)]
        boards: Option<PathBuf>,
        /// Vehicle configuration (TOML); the thesis defaults otherwise.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Start of the path as X,Y,HEADING_DEG.
        #[arg(long, default_value = "0,0,0", value_parser = parse_start)]
        start: Pose,
        /// Print the prepared queue as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn parse_start(text: &str) -> Result<Pose, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, h] = parts.as_slice() else {
        return Err(format!("expected X,Y,HEADING_DEG, got {text:?}"));
    };
    let num = |s: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{s:?} is not a finite number"))
    };
    Ok(Pose::new(num(x)?, num(y)?, agv_types::angle::wrap_two_pi(num(h)?.to_radians())))
}

/// A queue text checked as `queue check` checks it: parsed, `stpchk`ed
/// (§6.10), validated (§6.7) from `start`, and with a board map cleared
/// and board-searched (§6.9). Returns the prepared queue and what stpchk
/// did.
pub fn check_text(
    text: &str,
    name: &str,
    cfg: &VehicleConfig,
    start: Pose,
    boards: Option<&std::path::Path>,
) -> Result<(queue::PreparedQueue, Stpchk)> {
    let mut q = parse_queue(text, name)?;
    let appended = queue::stpchk(&mut q);
    if appended == Stpchk::Empty {
        return Err(ArgError::EmptyQueue { queue: name.to_string() }.into());
    }
    let mut prepared = queue::validate(&q, start, cfg)?;
    if let Some(b) = boards {
        let map = load::boards(b)?;
        if let Some(o) = obstructions(&prepared, &map, &cfg.geometry).first() {
            let obstruction = o.clone();
            return Err(ArgError::Obstructed {
                queue: name.to_string(),
                boards: b.to_path_buf(),
                obstruction,
            }
            .into());
        }
        board_search(&mut prepared, &map, &cfg.geometry)
            .with_context(|| b.display().to_string())?;
    }
    Ok((prepared, appended))
}

pub fn run(cmd: QueueCommand) -> Result<Outcome> {
    let QueueCommand::Check { file, boards, config, start, json } = cmd;
    let cfg = match &config {
        Some(p) => load::vehicle(p)?,
        None => VehicleConfig::default(),
    };
    let name = file.display().to_string();
    let text = read_text(&file)?;
    let (prepared, appended) = check_text(&text, &name, &cfg, start, boards.as_deref())?;
    if json {
        println!("{}", serde_json::to_string_pretty(&prepared)?);
        return Ok(Outcome::Ok);
    }
    if appended == Stpchk::AppendedStop {
        eprintln!("note: {name}: the last command was not a stop; appended ST,0 (stpchk, 6.10)");
    }
    print_prepared(&prepared);
    let end = prepared.commands.last().map_or(start, |c| c.end);
    println!(
        "{name}: valid, {} commands, ends at ({:.3}, {:.3}) heading {:.1}°",
        prepared.commands.len(),
        end.x_m,
        end.y_m,
        rad_to_deg(end.heading_rad)
    );
    Ok(Outcome::Ok)
}

/// The prepared rows, one per line, with their board-search columns.
pub fn print_prepared(prepared: &queue::PreparedQueue) {
    for c in &prepared.commands {
        let line = c.line.map_or("  -".to_string(), |l| format!("{l:3}"));
        let mut text = format!("{line}  {}", c.text());
        if let Some(v) = &c.board {
            text.push_str(&format!(
                "    board {} ({:?}): y_lw {:.3} m, x0 {:.3} m, x1 {:.3} m, notches at x = [{}]",
                v.board_name,
                v.side,
                v.y_lw_m,
                v.x0_m,
                v.x1_m,
                v.notch_x_m.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ")
            ));
        }
        println!("{text}");
    }
}
