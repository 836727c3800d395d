//! `agvtool plan ROUTE.toml`: a route of right-angled corners planned
//! into a command queue in the thesis' text format — the rig's planner
//! (menu option 7, §6.8, appendix 3) corner after corner, with S-bend lane
//! changes where a curve starts beside the line (`agv_guidance::route`) —
//! then checked as `queue check` checks a queue (§6.7, §6.10, and with
//! `--boards` clearance and board search, §6.9).

use std::path::PathBuf;

use agv_guidance::planner::{Body, NewtonLimits, Turn};
use agv_guidance::route::{Route, RouteCorner, plan_route};
use agv_types::angle::rad_to_deg;
use agv_types::command::format_command;
use agv_types::config::parse_toml;
use agv_types::{Pose, VehicleConfig};
use anyhow::{Context, Result};
use clap::Args;
use serde::Deserialize;

use crate::cmd::queue::{check_text, print_prepared};
use crate::exit::Outcome;
use crate::io::{read_text, write_atomic};
use crate::load;

const EXAMPLES: &str = "\
Examples:
  agvtool plan data/routes/two-corners.toml
  agvtool plan data/routes/two-corners.toml -o route.txt --boards data/boards/section-8.10.3.toml
  agvtool queue check route.txt

The route file (TOML):
  speed_m_s = 0.2          clearance_m = 0.1 (c, figure 6.4)
  lane_change_m = 2.0      final_line_m = 2.0
  [start]  x_m = 0.0  y_m = 0.0  heading_rad = 0.0
  [[corners]]  x_m = 6.0  y_m = 0.9  turn = \"right\"  aisle_m = 2.0
  (x_m, y_m: the inside corner of the junction; aisle_m: the aisle entered)

Exit codes: 0 planned and valid, 1 unreadable input or unwritable output,
2 usage, 3 an invalid route (a corner no curve fits, a curve behind the
vehicle, no room for a lane change) or a queue that fails the checks.";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub struct PlanArgs {
    /// The route (TOML): start, speed, clearance and the corners in order.
    pub route: PathBuf,
    /// Write the queue (thesis text format, with the plan as comments).
    #[arg(short, long, value_name = "QUEUE.txt")]
    pub output: Option<PathBuf>,
    /// Board map (TOML): check clearance and run the board search.
    #[arg(long)]
    pub boards: Option<PathBuf>,
    /// Vehicle configuration (TOML): body size and limits; the thesis
    /// defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The route file; the start takes the keys of a scenario's
/// `[initial_pose]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RouteFile {
    speed_m_s: f64,
    clearance_m: f64,
    #[serde(default = "default_lane_change_m")]
    lane_change_m: f64,
    final_line_m: f64,
    start: StartFile,
    corners: Vec<CornerFile>,
}

fn default_lane_change_m() -> f64 {
    2.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartFile {
    x_m: f64,
    y_m: f64,
    heading_rad: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CornerFile {
    x_m: f64,
    y_m: f64,
    turn: TurnFile,
    aisle_m: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum TurnFile {
    Right,
    Left,
}

impl RouteFile {
    fn route(&self) -> Route {
        Route {
            start: Pose::new(self.start.x_m, self.start.y_m, self.start.heading_rad),
            speed_m_s: self.speed_m_s,
            clearance_m: self.clearance_m,
            lane_change_m: self.lane_change_m,
            final_line_m: self.final_line_m,
            corners: self
                .corners
                .iter()
                .map(|c| RouteCorner {
                    corner_x_m: c.x_m,
                    corner_y_m: c.y_m,
                    turn: match c.turn {
                        TurnFile::Right => Turn::Right,
                        TurnFile::Left => Turn::Left,
                    },
                    aisle_m: c.aisle_m,
                })
                .collect(),
        }
    }
}

pub fn run(args: PlanArgs) -> Result<Outcome> {
    let cfg = match &args.config {
        Some(p) => load::vehicle(p)?,
        None => VehicleConfig::default(),
    };
    let name = args.route.display().to_string();
    let file: RouteFile = parse_toml(&read_text(&args.route)?, &name)?;
    let route = file.route();
    let planned = plan_route(&route, &Body::from(&cfg.geometry), &NewtonLimits::default())
        .with_context(|| name.clone())?;
    let mut text = format!(
        "# Planned by `agvtool plan {name}` (§6.8, appendix 3): path start ({}, {}) heading {}°.\n",
        route.start.x_m,
        route.start.y_m,
        rad_to_deg(route.start.heading_rad)
    );
    for (i, (plan, shift)) in planned.corners.iter().zip(&planned.lane_changes_m).enumerate() {
        text.push_str(&format!(
            "# corner {i}: radius {:.3} m, curve from ({:.3}, {:.3}) to ({:.3}, {:.3}), \
             {:.3} m before the corner, lane {:.3} m from the inside wall{}\n",
            plan.radius_m,
            plan.start_m.0,
            plan.start_m.1,
            plan.end_m.0,
            plan.end_m.1,
            plan.start_before_corner_m,
            plan.lane_from_inside_wall_m,
            if *shift == 0.0 {
                String::new()
            } else {
                format!("; lane change {shift:+.3} m before it")
            }
        ));
    }
    for c in &planned.commands {
        text.push_str(&format_command(c));
        text.push('\n');
    }
    text.push_str("ST,0\n");
    let queue_name =
        args.output.as_ref().map_or("planned queue".to_string(), |p| p.display().to_string());
    let (prepared, _) = check_text(&text, &queue_name, &cfg, route.start, args.boards.as_deref())?;
    match &args.output {
        Some(path) => {
            write_atomic(path, text.as_bytes())?;
            print_prepared(&prepared);
            println!("{}: {} commands written", path.display(), prepared.commands.len());
        }
        None => print!("{text}"),
    }
    Ok(Outcome::Ok)
}
