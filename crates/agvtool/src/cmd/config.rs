//! `agvtool config`: print the default configuration, or check a file.

use std::path::PathBuf;

use agv_types::VehicleConfig;
use anyhow::Result;
use clap::Subcommand;

use crate::exit::Outcome;
use crate::io::read_text;

#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Print a configuration as TOML: the thesis defaults, or FILE validated.
    Show { file: Option<PathBuf> },
    /// Validate a configuration file; exit 3 with every problem when invalid.
    Check { file: PathBuf },
}

/// Load and validate a vehicle configuration file.
pub fn load(path: &std::path::Path) -> Result<VehicleConfig> {
    let text = read_text(path)?;
    Ok(VehicleConfig::from_toml_str(&text, &path.display().to_string())?)
}

pub fn run(cmd: ConfigCommand) -> Result<Outcome> {
    match cmd {
        ConfigCommand::Show { file } => {
            let cfg = match file {
                Some(path) => load(&path)?,
                None => VehicleConfig::default(),
            };
            print!("{}", cfg.to_toml_string());
            Ok(Outcome::Ok)
        }
        ConfigCommand::Check { file } => {
            load(&file)?;
            println!("{}: valid", file.display());
            Ok(Outcome::Ok)
        }
    }
}
