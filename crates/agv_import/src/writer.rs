//! [`RawWriter`]: log records to a raw run directory — the other half of
//! the format [`crate::RawReader`] reads, so the format is defined once
//! (`agvtool simulate --raw DIR`).
//!
//! Invariants: the directory appears complete or not at all
//! (`agv_fs::AtomicDir`, files synced before the swap); what is written
//! reads back as the records given — the descriptions are parsed back and
//! compared before they are written (a board heading is written as the
//! degrees that read back to its exact radians), floats are written in
//! the shortest form that reads back bit for bit, times in nanoseconds
//! from origin 0; records the rig has no file for (`/agv/state`,
//! `/sim/echoes`, `/sim/notch_passages`) are counted and left out.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use agv_fs::AtomicDir;
use agv_log::{CommandQueue, LogRecord, RunRecord};
use agv_types::calibration::{Calibration, MEAN_FILE, STD_FILE, THRESHOLD_FILE};
use agv_types::{BoardMap, VehicleConfig};

use crate::error::RawWriteError;
use crate::run::{CalibrationSpec, RunToml};
use crate::{
    BOARDS_FILE, ENCODERS_FILE, QUEUE_FILE, RUN_FILE, SONAR_FILE, TRUTH_FILE, VEHICLE_FILE,
    WHEELS_FILE,
};

/// Subdirectory a non-shipped calibration is written to.
pub const CALIBRATION_DIR: &str = "calibration";

struct Csv {
    path: PathBuf,
    out: BufWriter<File>,
    rows: u64,
}

impl Csv {
    fn create(dir: &Path, file: &str, header: &str) -> Result<Self, RawWriteError> {
        let path = dir.join(file);
        let f = File::create(&path)
            .map_err(|source| RawWriteError::Io { path: path.clone(), source })?;
        let mut csv = Self { path, out: BufWriter::with_capacity(1 << 16, f), rows: 0 };
        csv.line(format_args!("{header}"))?;
        csv.rows = 0;
        Ok(csv)
    }

    fn line(&mut self, args: std::fmt::Arguments<'_>) -> Result<(), RawWriteError> {
        self.rows += 1;
        writeln!(self.out, "{args}")
            .map_err(|source| RawWriteError::Io { path: self.path.clone(), source })
    }

    fn finish(self) -> Result<u64, RawWriteError> {
        let Csv { path, out, rows } = self;
        let io = |source| RawWriteError::Io { path: path.clone(), source };
        let file = out.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        Ok(rows)
    }
}

/// What [`RawWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawWriteSummary {
    pub dir: PathBuf,
    pub encoder_rows: u64,
    pub sonar_rows: u64,
    pub wheel_rows: u64,
    pub truth_rows: u64,
    /// Records with no raw file (state, simulator echo truth, passages).
    pub left_out: u64,
}

/// Writes one run's raw directory; see the module docs.
pub struct RawWriter {
    dir: AtomicDir,
    encoders: Csv,
    sonar: Csv,
    wheels: Csv,
    truth: Csv,
    vehicle: bool,
    commands: bool,
    boards: bool,
    run: bool,
    left_out: u64,
}

impl std::fmt::Debug for RawWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawWriter").field("target", &self.dir.target()).finish_non_exhaustive()
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), RawWriteError> {
    let io = |source| RawWriteError::Io { path: path.to_path_buf(), source };
    let mut f = File::create(path).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)
}

/// The degrees that `BoardMap::from_toml_str` turns into exactly
/// `heading_rad` (its conversion is `wrap_two_pi(deg.to_radians())`):
/// `to_degrees()` and its neighbouring floats.
fn exact_degrees(heading_rad: f64) -> Option<f64> {
    let back = |d: f64| agv_types::angle::wrap_two_pi(d.to_radians());
    let d0 = heading_rad.to_degrees();
    let mut up = d0;
    let mut down = d0;
    for _ in 0..64 {
        if back(up) == heading_rad {
            return Some(up);
        }
        if back(down) == heading_rad {
            return Some(down);
        }
        up = up.next_up();
        down = down.next_down();
    }
    None
}

/// The board map as a board file that reads back as `map`.
fn boards_toml(map: &BoardMap, path: &Path) -> Result<String, RawWriteError> {
    let not_exact = |what: String| RawWriteError::NotExact { path: path.to_path_buf(), what };
    let mut text = String::from("# Correction boards (agv_types::BoardMap format).\n");
    for b in &map.boards {
        let deg = exact_degrees(b.heading_rad)
            .ok_or_else(|| not_exact(format!("the heading of board {:?}", b.name)))?;
        let name = toml::Value::String(b.name.clone()).to_string();
        let list: Vec<String> = b.notch_centres_m.iter().map(|v| format!("{v:?}")).collect();
        text.push_str(&format!(
            "\n[[boards]]\nname = {name}\nstart_x_m = {:?}\nstart_y_m = {:?}\nheading_deg = {deg:?}\nlength_m = {:?}\nnotch_centres_m = [{}]\nnotch_length_m = {:?}\nnotch_depth_m = {:?}\n",
            b.start_x_m,
            b.start_y_m,
            b.length_m,
            list.join(", "),
            b.notch_length_m,
            b.notch_depth_m
        ));
    }
    match BoardMap::from_toml_str(&text, &path.display().to_string()) {
        Ok(back) if &back == map => Ok(text),
        _ => Err(not_exact("the board map".into())),
    }
}

impl RawWriter {
    /// Start the directory `target` (its parent must exist; an existing
    /// directory is replaced on [`finish`](Self::finish)).
    pub fn create(target: impl Into<PathBuf>) -> Result<Self, RawWriteError> {
        let dir = AtomicDir::create(target)?;
        let p = dir.path().to_path_buf();
        Ok(Self {
            encoders: Csv::create(&p, ENCODERS_FILE, "time,left_counter,right_counter")?,
            sonar: Csv::create(&p, SONAR_FILE, "time,sensor,tof_ticks")?,
            wheels: Csv::create(&p, WHEELS_FILE, "time,left_steps_per_s,right_steps_per_s")?,
            truth: Csv::create(
                &p,
                TRUTH_FILE,
                "time,x_m,y_m,heading_rad,left_wheel_distance_m,right_wheel_distance_m",
            )?,
            dir,
            vehicle: false,
            commands: false,
            boards: false,
            run: false,
            left_out: 0,
        })
    }

    fn twice(&self, what: &str) -> RawWriteError {
        RawWriteError::Records {
            path: self.dir.target().to_path_buf(),
            problem: format!("a second {what} record"),
        }
    }

    /// Write one record (its own time stamp is the time written).
    pub fn write(&mut self, record: &LogRecord) -> Result<(), RawWriteError> {
        let p = self.dir.path().to_path_buf();
        let finite = |path: &Path, what: &'static str, stamp_ns: u64, values: &[f64]| {
            if values.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(RawWriteError::NotFinite { path: path.to_path_buf(), what, stamp_ns })
            }
        };
        match record {
            LogRecord::Vehicle(v) => {
                if std::mem::replace(&mut self.vehicle, true) {
                    return Err(self.twice("vehicle"));
                }
                let path = p.join(VEHICLE_FILE);
                let text = v.config.to_toml_string();
                match VehicleConfig::from_toml_str(&text, VEHICLE_FILE) {
                    Ok(back) if back == v.config => write_file(&path, &text)?,
                    _ => {
                        return Err(RawWriteError::NotExact {
                            path,
                            what: "the vehicle configuration".into(),
                        });
                    }
                }
            }
            LogRecord::Commands(CommandQueue { lines, commands }) => {
                if std::mem::replace(&mut self.commands, true) {
                    return Err(self.twice("commands"));
                }
                let mut text: String = if lines.is_empty() {
                    commands
                        .iter()
                        .map(agv_types::command::format_command)
                        .collect::<Vec<_>>()
                        .join("\n")
                } else {
                    lines.join("\n")
                };
                text.push('\n');
                write_file(&p.join(QUEUE_FILE), &text)?;
            }
            LogRecord::Boards(map) => {
                if std::mem::replace(&mut self.boards, true) {
                    return Err(self.twice("boards"));
                }
                let path = p.join(BOARDS_FILE);
                let text = boards_toml(map, &path)?;
                write_file(&path, &text)?;
            }
            LogRecord::Run(run) => {
                if std::mem::replace(&mut self.run, true) {
                    return Err(self.twice("run"));
                }
                self.write_run(run, &p)?;
            }
            LogRecord::Encoders(e) => {
                self.encoders
                    .line(format_args!("{},{},{}", e.stamp_ns, e.left_counter, e.right_counter))?;
            }
            LogRecord::Sonar(s) => {
                let tof = s.tof_ticks.map(|t| t.to_string()).unwrap_or_default();
                self.sonar.line(format_args!("{},{},{tof}", s.stamp_ns, s.sensor.name()))?;
            }
            LogRecord::Wheels(w) => {
                let (l, r) = (w.wheels.left_steps_per_s, w.wheels.right_steps_per_s);
                finite(&self.wheels.path, "a wheel rate", w.stamp_ns, &[l, r])?;
                self.wheels.line(format_args!("{},{l:?},{r:?}", w.stamp_ns))?;
            }
            LogRecord::Truth(t) => {
                let (x, y, h) = (t.pose.x_m, t.pose.y_m, t.pose.heading_rad);
                let opt = |v: Option<f64>| v.map(|v| format!("{v:?}")).unwrap_or_default();
                let extra: Vec<f64> =
                    t.left_wheel_distance_m.into_iter().chain(t.right_wheel_distance_m).collect();
                finite(&self.truth.path, "a truth value", t.stamp_ns, &[x, y, h])?;
                finite(&self.truth.path, "a truth value", t.stamp_ns, &extra)?;
                self.truth.line(format_args!(
                    "{},{x:?},{y:?},{h:?},{},{}",
                    t.stamp_ns,
                    opt(t.left_wheel_distance_m),
                    opt(t.right_wheel_distance_m)
                ))?;
            }
            LogRecord::State(_)
            | LogRecord::Echo(_)
            | LogRecord::Passage(_)
            | LogRecord::Rig(_) => {
                self.left_out += 1;
            }
        }
        Ok(())
    }

    fn write_run(&mut self, run: &RunRecord, p: &Path) -> Result<(), RawWriteError> {
        let path = p.join(RUN_FILE);
        let shipped = Calibration::shipped().ok().map(|c| c.record);
        let calibration = if shipped.as_ref() == Some(&run.calibration) {
            None
        } else {
            let dir = p.join(CALIBRATION_DIR);
            std::fs::create_dir(&dir)
                .map_err(|source| RawWriteError::Io { path: dir.clone(), source })?;
            let c = &run.calibration;
            write_file(&dir.join(MEAN_FILE), &c.mean_range_cm_csv)?;
            write_file(&dir.join(STD_FILE), &c.std_range_cm_csv)?;
            write_file(&dir.join(THRESHOLD_FILE), &c.notch_threshold_csv)?;
            Some(CalibrationSpec { dir: CALIBRATION_DIR.into(), name: Some(c.name.clone()) })
        };
        let toml_run = RunToml {
            path_start: Some(run.path_start),
            initial_estimate: Some(run.initial_estimate),
            board_search: Some(run.board_search),
            initial_bands: Some(run.initial_bands),
            calibration,
            ..RunToml::default()
        };
        let not_exact = || RawWriteError::NotExact { path: path.clone(), what: "run.toml".into() };
        let body = toml::to_string(&toml_run).map_err(|_| not_exact())?;
        let text = format!(
            "# Written by agvtool (docs/raw-format.md): the log's /agv/run record; times in ns.\n{body}"
        );
        match RunToml::from_toml_str(&text, &path) {
            Ok(back) if back == toml_run => write_file(&path, &text),
            _ => Err(not_exact()),
        }
    }

    /// Close the files, sync them and swap the directory into place.
    pub fn finish(self) -> Result<RawWriteSummary, RawWriteError> {
        let target = self.dir.target().to_path_buf();
        let missing: Vec<&str> = [
            ("vehicle", self.vehicle),
            ("commands", self.commands),
            ("boards", self.boards),
            ("run", self.run),
        ]
        .into_iter()
        .filter(|(_, seen)| !seen)
        .map(|(what, _)| what)
        .collect();
        if !missing.is_empty() {
            return Err(RawWriteError::Records {
                path: target,
                problem: format!("no {} record", missing.join(", ")),
            });
        }
        let summary = RawWriteSummary {
            dir: target,
            encoder_rows: self.encoders.finish()?,
            sonar_rows: self.sonar.finish()?,
            wheel_rows: self.wheels.finish()?,
            truth_rows: self.truth.finish()?,
            left_out: self.left_out,
        };
        self.dir.commit()?;
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_headings_find_degrees_that_read_back_exactly() {
        for rad in [0.0, std::f64::consts::FRAC_PI_2, 1.0, 3.0, 6.2] {
            let d = exact_degrees(rad).unwrap();
            assert_eq!(agv_types::angle::wrap_two_pi(d.to_radians()), rad);
        }
    }
}
