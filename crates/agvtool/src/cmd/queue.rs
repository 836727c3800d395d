//! `agvtool queue`: check and print command queues.

use anyhow::Result;
use clap::Subcommand;

use crate::exit::Outcome;

#[derive(Debug, Subcommand)]
pub enum QueueCommand {}

pub fn run(cmd: QueueCommand) -> Result<Outcome> {
    match cmd {}
}
