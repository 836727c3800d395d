//! Lines per second of the raw importer (`cargo bench -p agv_import`;
//! `-- --lines N` to size it). A synthetic run directory — one encoder
//! tick per 100 ms with wrapping counters and ten sonar transmits per tick
//! — is read twice: parsing, reordering and checking only
//! (`RawReader`), then the whole `import` into an MCAP log; the log writer
//! alone on the same records gives the breakdown.
//!
//! Invariant: the directory is a pure function of the line count, so
//! figures from different builds compare the same work.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use agv_import::{ImportOptions, RawReader, import};

fn write_run(dir: &Path, sonar_lines: u64) -> u64 {
    std::fs::write(dir.join("queue.txt"), "LF,F,0.2,0.0,5.0,0.0\nST,0\n").unwrap();
    let ticks = sonar_lines / 10;
    let mut enc = std::io::BufWriter::new(std::fs::File::create(dir.join("encoders.csv")).unwrap());
    let mut sonar = std::io::BufWriter::new(std::fs::File::create(dir.join("sonar.csv")).unwrap());
    writeln!(enc, "time,left_counter,right_counter").unwrap();
    writeln!(sonar, "time,sensor,tof_ticks").unwrap();
    let sensors = ["rear_left", "front_left", "rear_right", "front_right", "obstacle"];
    for k in 0..ticks {
        let t = k * 100_000_000;
        writeln!(enc, "{t},{},{}", (3 * k) % 65_536, (3 * k + 7) % 65_536).unwrap();
        for j in 0..10u64 {
            let s = sensors[((k * 10 + j) % 5) as usize];
            if (k + j) % 7 == 0 {
                writeln!(sonar, "{},{s},", t + j * 10_000_000).unwrap();
            } else {
                writeln!(sonar, "{},{s},{}", t + j * 10_000_000, 2000 + (k * 31 + j * 17) % 3000)
                    .unwrap();
            }
        }
    }
    ticks + ticks * 10
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let lines = args
        .iter()
        .position(|a| a == "--lines")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_100_000u64);
    let dir = tempfile::tempdir().unwrap();
    let total = write_run(dir.path(), lines * 10 / 11);
    let options = ImportOptions::default();

    let start = Instant::now();
    let mut reader = RawReader::open(dir.path(), &options).unwrap();
    let mut records = Vec::with_capacity(total as usize);
    while let Some(r) = reader.next_record().unwrap() {
        records.push(r);
    }
    let read_s = start.elapsed().as_secs_f64();
    assert_eq!(records.len() as u64, total, "{}", reader.report());

    // The log writer alone on the same records, for the breakdown.
    let start = Instant::now();
    let mut writer = agv_log::LogWriter::create(dir.path().join("write-only.mcap")).unwrap();
    for r in reader.header_records().iter().chain(&records) {
        writer.write_at(r.log_time_ns, &r.record).unwrap();
    }
    writer.finish().unwrap();
    let write_s = start.elapsed().as_secs_f64();
    drop(records);

    let start = Instant::now();
    let out = dir.path().join("run.mcap");
    let imported = import(dir.path(), &out, &options).unwrap();
    let import_s = start.elapsed().as_secs_f64();
    assert!(imported.report.is_clean(), "{}", imported.report);
    println!(
        "agv_import: {total} lines; read+check {:.2} M lines/s ({read_s:.2} s); LogWriter alone {:.2} M records/s ({write_s:.2} s); import to MCAP {:.2} M lines/s ({import_s:.2} s, {} MB)",
        total as f64 / read_s * 1e-6,
        total as f64 / write_s * 1e-6,
        total as f64 / import_s * 1e-6,
        std::fs::metadata(&out).unwrap().len() / 1_000_000
    );
}
