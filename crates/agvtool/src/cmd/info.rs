//! `agvtool info`: what a log holds — channels and counts, time span,
//! queue, boards, run record, the provenance of an imported log (its
//! `agvtool.import` metadata), and any damage the reader recovered from.

use std::collections::BTreeMap;
use std::path::PathBuf;

use agv_log::{LogReader, LogRecord};
use anyhow::Result;
use clap::Args;

use crate::exit::Outcome;

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The log (MCAP).
    pub log: PathBuf,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: InfoArgs) -> Result<Outcome> {
    let name = args.log.display().to_string();
    // Streamed: counts and spans need no record kept.
    let mut stream = LogReader::default().open_path(&args.log)?;
    let mut counts: BTreeMap<&'static str, usize> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let mut queue = Vec::new();
    let mut boards = Vec::new();
    let mut run = None;
    let mut records = 0usize;
    for r in stream.by_ref() {
        let r = r?;
        records += 1;
        *counts.entry(r.record.topic().name()).or_default() += 1;
        if r.record.stamp_ns().is_some() {
            first = first.min(r.log_time_ns);
            last = last.max(r.log_time_ns);
        }
        match r.record {
            LogRecord::Commands(q) => queue = q.lines,
            LogRecord::Boards(b) => boards = b.boards.into_iter().map(|b| b.name).collect(),
            LogRecord::Run(x) => run = Some(x),
            _ => {}
        }
    }
    let contents = stream.finish()?;
    let span_s = if first <= last { (last - first) as f64 * 1e-9 } else { 0.0 };
    let issues: Vec<String> = contents.report.issues.iter().map(|i| i.to_string()).collect();
    let import = contents.metadata.get(agv_import::METADATA_IMPORT);
    let import_report = import.and_then(agv_import::report_from_metadata);
    if args.json {
        let v = serde_json::json!({
            "file": name,
            "format_version": contents.report.format_version,
            "read_path": format!("{:?}", contents.report.read_path),
            "records": records,
            "channels": counts,
            "span_s": span_s,
            "queue": queue,
            "boards": boards,
            "board_search": run.as_ref().map(|r| r.board_search),
            "calibration": run.as_ref().map(|r| r.calibration.name.clone()),
            "issues": issues,
            "import": import_report,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(Outcome::Ok);
    }
    println!(
        "{name}: format version {}, {} records over {span_s:.1} s (read via the {:?} path)",
        contents.report.format_version.map_or("?".into(), |v| v.to_string()),
        records,
        contents.report.read_path
    );
    for (topic, n) in &counts {
        println!("  {topic:16} {n:8}");
    }
    if !queue.is_empty() {
        println!("  queue: {}", queue.join("  "));
    }
    if !boards.is_empty() {
        println!("  boards: {}", boards.join(", "));
    }
    if let Some(r) = &run {
        println!(
            "  board search: {}; calibration: {}",
            if r.board_search { "on" } else { "off (uncorrected run)" },
            r.calibration.name
        );
    }
    if let Some(m) = import {
        let get = |k: &str| m.get(k).map_or("?", String::as_str);
        println!(
            "  imported from {}: {}",
            get(agv_import::KEY_RAW_DIR),
            get(agv_import::KEY_SUMMARY)
        );
        if let Some(r) = &import_report {
            for f in r.files.iter().filter(|f| !f.is_clean()) {
                println!(
                    "    {}: {} reordered, {} duplicates dropped, {} malformed and {} invalid lines skipped",
                    f.file, f.reordered, f.duplicates_dropped, f.malformed.count, f.invalid.count
                );
            }
            for g in &r.encoders.gaps.first {
                println!(
                    "    encoder gap after {:.3} s: {:.3} s ({} ticks lost)",
                    g.after_ns as f64 * 1e-9,
                    g.length_ns as f64 * 1e-9,
                    g.ticks_lost
                );
            }
        }
    }
    for i in &issues {
        println!("  issue: {i}");
    }
    Ok(Outcome::Ok)
}
