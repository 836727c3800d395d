//! The CLI end to end: exit codes, messages that name the file and the
//! problem, and the simulate → replay round trip.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use agv_log::{LogReader, LogRecord, LogWriter};

fn agvtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_agvtool"))
        .args(args)
        .current_dir(root())
        .env("AGVTOOL_NO_PROGRESS", "1")
        .output()
        .expect("run agvtool")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

const SCENARIO: &str = r#"
seed = 3
duration_s = 40.0
corrections = true
boards_file = "BOARDS"
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
[initial_pose]
x_m = 0.0
y_m = -0.02
heading_rad = 0.0
[initial_estimate_error]
y_m = 0.02
"#;

fn scenario(dir: &Path) -> PathBuf {
    let boards = root().join("data/boards/section-8.10.1.toml");
    let path = dir.join("s.toml");
    std::fs::write(&path, SCENARIO.replace("BOARDS", &boards.display().to_string())).unwrap();
    path
}

#[test]
fn help_lists_examples_and_exit_codes() {
    let o = agvtool(&["--help"]);
    let (out, _) = text(&o);
    assert_eq!(code(&o), 0);
    assert!(out.contains("Examples:") && out.contains("Exit codes:") && out.contains("replay"));
}

#[test]
fn queue_check_prints_the_thesis_format_and_board_search() {
    let o = agvtool(&[
        "queue",
        "check",
        "data/queues/section-8.10.3-complex.txt",
        "--boards",
        "data/boards/section-8.10.3.toml",
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("CF,F,0.1,0.9,90.0,2.9,0.9"), "{out}");
    assert!(out.contains("board first-line"), "{out}");
    assert!(out.contains("valid, 4 commands"), "{out}");
}

#[test]
fn invalid_queue_names_line_and_rule_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("bad.txt");
    std::fs::write(&q, "LF,F,0.2,0.0,2.0,0.0\nLF,R,0.2,0.0,1.0,0.0\nST,0\n").unwrap();
    let o = agvtool(&["queue", "check", q.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("bad.txt") && err.contains("line 2"), "{err}");
    assert!(err.to_lowercase().contains("direction"), "{err}");
}

#[test]
fn unknown_config_key_exits_3_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("v.toml");
    std::fs::write(&c, "[geometry]\nwheelbase_mm = 723.6\n").unwrap();
    let o = agvtool(&["config", "check", c.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3);
    assert!(err.contains("v.toml") && err.contains("wheelbase_mm"), "{err}");
}

#[test]
fn missing_log_exits_1_naming_the_path() {
    let o = agvtool(&["replay", "no/such/log.mcap"]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 1);
    assert!(err.contains("no/such/log.mcap"), "{err}");
}

#[test]
fn simulate_then_replay_is_identical_and_overrides_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let o =
        agvtool(&["simulate", scenario(dir.path()).to_str().unwrap(), "-o", log.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = agvtool(&["replay", log.to_str().unwrap(), "--json", "-"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("identical to the log's on-board state"), "{out}");
    assert!(out.contains("\"result\": \"identical\""), "{out}");

    let o = agvtool(&["replay", log.to_str().unwrap(), "--set", "correction.enabled=false"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(
        out.contains("not checked") && out.contains("against the log's configuration"),
        "{out}"
    );

    let o = agvtool(&["replay", log.to_str().unwrap(), "--set", "sonar.filter_alfa=0.3"]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("filter_alfa") && err.contains("filter_alpha"), "{err}");
}

/// `--seeds`: one log per seed, in parallel, each byte for byte the log of
/// the single run with that seed; bad seed lists are usage errors.
#[test]
fn simulate_seeds_writes_one_log_per_seed_identical_to_single_runs() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path());
    let out = dir.path().join("batch");
    let o =
        agvtool(&["simulate", s.to_str().unwrap(), "--seeds", "4..6", "-o", out.to_str().unwrap()]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(stdout.contains("3 logs in"), "{stdout}");
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["s-seed4.mcap", "s-seed5.mcap", "s-seed6.mcap"], "no temp files left");
    let single = dir.path().join("single.mcap");
    let o =
        agvtool(&["simulate", s.to_str().unwrap(), "--seed", "5", "-o", single.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert_eq!(std::fs::read(&single).unwrap(), std::fs::read(out.join("s-seed5.mcap")).unwrap());
    assert_ne!(std::fs::read(out.join("s-seed4.mcap")).unwrap(), std::fs::read(&single).unwrap());
    for bad in ["6..4", "x", "1,1"] {
        let o = agvtool(&[
            "simulate",
            s.to_str().unwrap(),
            "--seeds",
            bad,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 2, "{bad}: {:?}", text(&o));
    }
}

#[test]
fn a_log_whose_state_disagrees_exits_4_naming_frame_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let o =
        agvtool(&["simulate", scenario(dir.path()).to_str().unwrap(), "-o", log.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    // Rewrite the log with a different recorded configuration: the on-board
    // state no longer follows from it.
    let contents = LogReader::default().read_path(&log).unwrap();
    let tampered = dir.path().join("tampered.mcap");
    let mut w = LogWriter::create(&tampered).unwrap();
    for r in &contents.records {
        let mut rec = r.record.clone();
        if let LogRecord::Vehicle(v) = &mut rec {
            v.config.sonar.filter_alpha = 0.3;
        }
        w.write_at(r.log_time_ns, &rec).unwrap();
    }
    w.finish().unwrap();
    let o = agvtool(&["replay", tampered.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 4, "{out}{err}");
    assert!(out.contains("DIFFERS") && out.contains("field `"), "{out}");
}

#[test]
fn truncated_log_is_replayed_as_far_as_it_goes() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let o =
        agvtool(&["simulate", scenario(dir.path()).to_str().unwrap(), "-o", log.to_str().unwrap()]);
    assert_eq!(code(&o), 0);
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = agvtool(&["replay", cut.to_str().unwrap()]);
    let (out, err) = text(&o);
    // Recoverable: a warning names the file, the rest is replayed.
    assert!(code(&o) == 0 || code(&o) == 4, "{out}{err}");
    assert!(err.contains("cut.mcap") && err.contains("warning"), "{err}");
    assert!(out.contains("frames"), "{out}");
}

#[test]
fn sample_logs_replay_bit_for_bit() {
    let o = agvtool(&["replay", "data/sample-8.10.3.mcap"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("identical to the log's on-board state"), "{out}");
    assert!(out.contains("final status Finished"), "{out}");
}

#[test]
fn sample_logs_are_regenerated_byte_for_byte_by_data_generate_sh() {
    // data/generate.sh runs exactly this; a difference means the core or
    // the simulator changed and the samples must be regenerated.
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("sample.mcap");
    let o = agvtool(&[
        "simulate",
        "data/scenarios/section-8.10.3-complex.toml",
        "-o",
        log.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let fresh = std::fs::read(&log).unwrap();
    let committed = std::fs::read(root().join("data/sample-8.10.3.mcap")).unwrap();
    assert!(fresh == committed, "data/sample-8.10.3.mcap is stale: run data/generate.sh");
}

#[test]
fn replay_writes_frame_tables_and_a_rerun_recording() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("frames.csv");
    let parquet = dir.path().join("frames.parquet");
    let rrd = dir.path().join("run.rrd");
    let o = agvtool(&[
        "replay",
        "data/sample-8.10.3.mcap",
        "--out",
        csv.to_str().unwrap(),
        "--save",
        rrd.to_str().unwrap(),
        "--json",
        "-",
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    let frames: usize = out
        .lines()
        .find_map(|l| l.trim().strip_prefix("\"frames\": "))
        .and_then(|v| v.trim_end_matches(',').parse().ok())
        .expect("frames in the JSON summary");
    let table = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(table.lines().count(), frames + 1, "one row per frame plus the header");
    assert!(table.lines().next().unwrap().starts_with("frame,stamp_ns,status"));
    let rrd_bytes = std::fs::read(&rrd).unwrap();
    assert!(rrd_bytes.len() > 10_000 && rrd_bytes.starts_with(b"RRF2"));
    let o = agvtool(&["replay", "data/sample-8.10.3.mcap", "--out", parquet.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(std::fs::read(&parquet).unwrap().starts_with(b"PAR1"));
    // An unknown extension is refused and writes nothing.
    let bad = dir.path().join("frames.xlsx");
    let o = agvtool(&["replay", "data/sample-8.10.3.mcap", "--out", bad.to_str().unwrap()]);
    assert_ne!(code(&o), 0);
    assert!(text(&o).1.contains("frames.xlsx") && !bad.exists());
}

/// A/B replay (issue 15): the baseline and two variants in one pass, side
/// by side in the summary, one `variant` column in --out, all in --json;
/// a bad variant is refused naming it.
#[test]
fn replay_variants_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rrd) = (dir.path().join("ab.csv"), dir.path().join("ab.rrd"));
    let json = dir.path().join("ab.json");
    let o = agvtool(&[
        "replay",
        "data/sample-8.10.3.mcap",
        "--variant",
        "a3:sonar.filter_alpha=0.3",
        "--variant",
        "sound:bands.rule=sound",
        "--out",
        csv.to_str().unwrap(),
        "--save",
        rrd.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}\n{err}");
    let header = out.lines().find(|l| l.contains("baseline") && l.contains("a3")).unwrap();
    assert!(header.contains("sound"), "{out}");
    assert!(out.contains("corrections h / h+l / full") && out.contains("final estimate − truth"));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let frames = report["summary"]["frames"].as_u64().unwrap() as usize;
    let names: Vec<&str> = report["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["a3", "sound"]);
    let table = std::fs::read_to_string(&csv).unwrap();
    assert!(table.starts_with("variant,frame,"), "{}", &table[..40]);
    for name in ["baseline", "a3", "sound"] {
        let rows = table.lines().filter(|l| l.starts_with(&format!("{name},"))).count();
        assert_eq!(rows, frames, "{name}");
    }
    assert!(std::fs::read(&rrd).unwrap().starts_with(b"RRF2"));
    // The baseline's determinism check still decides the exit code, and a
    // variant key that does not exist is an invalid input, named.
    let o = agvtool(&["replay", "data/sample-8.10.3.mcap", "--variant", "x:sonar.nope=1"]);
    assert_eq!(code(&o), 3);
    assert!(text(&o).1.contains("sonar.nope"), "{:?}", text(&o));
    let o =
        agvtool(&["replay", "data/sample-8.10.3.mcap", "--variant", "baseline:bands.rule=sound"]);
    assert_eq!(code(&o), 3, "{:?}", text(&o));
}

/// `tune --fixes` (issue 11): E_d from the corrections' headings alone,
/// no truth read; its 95 % interval holds the simulated rig's E_d
/// (left wheel 0.3 % small: 1/0.997); straight runs say nothing of E_b,
/// which is left out with a note; runs without corrections are refused.
#[test]
fn tune_from_fixes_finds_the_diameter_ratio_without_truth() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    let sim = |scenario: &str, out: &Path| {
        let o = agvtool(&["simulate", scenario, "--seeds", "1..5", "-o", out.to_str().unwrap()]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
    };
    sim("data/scenarios/section-8.10.1-corrected.toml", &runs);
    let (patch, json) = (dir.path().join("fixes.toml"), dir.path().join("fixes.json"));
    let o = agvtool(&[
        "tune",
        runs.to_str().unwrap(),
        "-o",
        patch.to_str().unwrap(),
        "--fixes",
        "--json",
        json.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}\n{err}");
    assert!(
        out.contains("wheelbase_scale  not estimated") && out.contains("turn between two boards")
    );
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let d = &report["fixes"]["diameter_ratio"];
    let (lo, hi) = (d["lo"].as_f64().unwrap(), d["hi"].as_f64().unwrap());
    assert!((lo..=hi).contains(&(1.0 / 0.997)), "{d}");
    let text_patch = std::fs::read_to_string(&patch).unwrap();
    assert!(text_patch.contains("diameter_ratio") && !text_patch.contains("wheelbase_scale"));
    // Without corrections there are no fixes: refused, nothing written.
    let bare = dir.path().join("bare");
    sim("data/scenarios/section-8.10.1-uncorrected.toml", &bare);
    let none = dir.path().join("none.toml");
    let o = agvtool(&["tune", bare.to_str().unwrap(), "-o", none.to_str().unwrap(), "--fixes"]);
    assert_eq!(code(&o), 3, "{:?}", text(&o));
    assert!(text(&o).1.contains("beside a correction board") && !none.exists());
}

#[test]
fn realtime_without_a_viewer_is_a_usage_error_naming_the_flags() {
    let o = agvtool(&["replay", "data/sample-8.10.3.mcap", "--realtime"]);
    assert_eq!(code(&o), 3);
    assert!(text(&o).1.contains("--realtime needs"));
}

/// Seeds 1..=5 of the two shipped scenarios the validation gate is set
/// for, simulated into `dir`.
fn seeded_runs(dir: &Path) -> PathBuf {
    let runs = dir.join("runs");
    for scenario in [
        "data/scenarios/section-8.10.1-corrected.toml",
        "data/scenarios/section-8.10.3-complex.toml",
    ] {
        let o = agvtool(&["simulate", scenario, "--seeds", "1..5", "-o", runs.to_str().unwrap()]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
    }
    runs
}

/// The shipped gate judges each scenario alone (issue 24). §8.10.1 meets
/// every gate. §8.10.3 meets every gate but notch recall (0.575 on these
/// seeds): at §8.7's constant heading, the default detector, the passages
/// while the vehicle steers out of the start's misalignment and out of the
/// curve are lost (since every passage while turning counts; recall was
/// 0.80 while an eligibility rule dropped them). The detector in the
/// sensor's frame (`sonar.notch_turn_compensation = true`) reaches 0.90 on
/// the same logs and is not the default yet (docs/validation.md). The
/// pooled verdict used to hide such a miss; when the default detector
/// handles it this test fails and the exit code becomes 0.
#[test]
fn validate_judges_the_shipped_gate_per_scenario_and_reports_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    let runs = seeded_runs(dir.path());
    let (a, b) = (dir.path().join("a.json"), dir.path().join("b.json"));
    let events = dir.path().join("events");
    for json in [&a, &b] {
        let o = agvtool(&[
            "validate",
            runs.to_str().unwrap(),
            "--variant",
            "residual:correction.interval_sigma=residual",
            "--gate",
            "data/validation/gate.toml",
            "--json",
            json.to_str().unwrap(),
            "--events",
            events.to_str().unwrap(),
            "--csv",
            "--report",
            dir.path().join("report").to_str().unwrap(),
        ]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 5, "{out}\n{err}");
        assert!(
            out.contains("validation of 10 log(s)") && out.contains("residual against baseline")
        );
        let fails: Vec<&str> = out.lines().filter(|l| l.contains("FAIL")).collect();
        assert_eq!(fails.len(), 1, "{out}");
        assert!(fails[0].contains("[baseline] section-8.10.3-complex: notch.recall.rate"), "{out}");
        assert!(
            out.contains("pass [baseline] section-8.10.1-corrected: notch.recall.rate"),
            "{out}"
        );
        assert!(err.contains("1 gate(s) failed"), "{err}");
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "reports differ");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&a).unwrap()).unwrap();
    let base = &report["variants"][0]["aggregate"];
    assert_eq!(base["logs_with_truth"], 10);
    // The residual σ of eq. 8.22 as printed covers far less than it claims.
    let residual =
        report["variants"][1]["aggregate"]["intervals"]["end_points"]["rate"].as_f64().unwrap();
    let default = base["intervals"]["end_points"]["rate"].as_f64().unwrap();
    assert!(residual < 0.8 && default > residual, "{residual} {default}");
    // --baseline: the same report again passes; one whose recall was
    // better makes the metric a regression (exit 5, named); a file that
    // is not a report is invalid input.
    let o = agvtool(&["validate", runs.to_str().unwrap(), "--baseline", a.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let mut better = report.clone();
    better["variants"][0]["aggregate"]["notch"]["recall"]["rate"] = serde_json::json!(1.0);
    let better_path = dir.path().join("better.json");
    std::fs::write(&better_path, serde_json::to_vec(&better).unwrap()).unwrap();
    let o =
        agvtool(&["validate", runs.to_str().unwrap(), "--baseline", better_path.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 5, "{out}\n{err}");
    assert!(err.contains("[baseline] notch_recall regressed from 1.0"), "{err}");
    let o =
        agvtool(&["validate", runs.to_str().unwrap(), "--baseline", "data/validation/gate.toml"]);
    assert_eq!(code(&o), 3, "{:?}", text(&o));
    assert!(text(&o).1.contains("not a validate --json report"));
    for file in ["report.md", "coverage.png", "notch_errors.png", "pr_curve.png", "bands.png"] {
        let bytes = std::fs::read(dir.path().join("report").join(file)).unwrap();
        assert!(bytes.len() > 1000, "{file}");
    }
    // One partition per log (hive layout), as CSV with --csv.
    for kind in ["passages", "fixes", "bands"] {
        let parts: Vec<_> =
            std::fs::read_dir(events.join(kind)).unwrap().map(|e| e.unwrap().path()).collect();
        assert_eq!(parts.len(), 10, "{kind}: {parts:?}");
        assert!(parts.iter().all(|p| p.file_name().unwrap().to_string_lossy().starts_with("log=")));
        let rows: usize = parts
            .iter()
            .map(|p| {
                std::fs::read_to_string(p.join(format!("{kind}.csv"))).unwrap().lines().count() - 1
            })
            .sum();
        assert!(rows > 10, "{kind}");
    }
}

/// `agvtool simulate SCENARIO --seeds SEEDS -o OUT`, asserted to succeed.
fn simulate_seeds(scenario: &str, seeds: &str, out: &Path) -> PathBuf {
    let o = agvtool(&["simulate", scenario, "--seeds", seeds, "-o", out.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{scenario} {seeds}: {:?}", text(&o));
    out.to_path_buf()
}

/// A shipped scenario with its rig changed: `edits` replace text of it
/// (`(from, to)`), `extra` is appended; its files are made absolute and
/// it is written to `dir/name.toml`.
fn rig_scenario(
    dir: &Path,
    base: &str,
    name: &str,
    edits: &[(&str, &str)],
    extra: &str,
) -> PathBuf {
    let mut text = std::fs::read_to_string(root().join(base)).unwrap();
    let boards = root().join("data/boards");
    text = text.replace("\"../boards/", &format!("\"{}/", boards.display()));
    for (from, to) in edits {
        assert!(text.contains(from), "{base} has no {from}");
        text = text.replace(from, to);
    }
    text.push_str(extra);
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// issue 24: the shipped gate fails on rigs the core mis-believes — one
/// sonar, one odometric and one geometric mis-belief — naming the gate,
/// and passes on the matched rig, ten logs each (seeds 101..110, not
/// those of docs/validation.md).
#[test]
fn validate_fails_mis_believed_rigs_and_passes_the_matched_one() {
    let dir = tempfile::tempdir().unwrap();
    let base = "data/scenarios/section-8.10.1-corrected.toml";
    let rigs = [
        ("matched", rig_scenario(dir.path(), base, "matched", &[], ""), None),
        (
            "noise-x1.5",
            rig_scenario(
                dir.path(),
                base,
                "noise",
                &[],
                "\n[sonar]\nraw_to_filtered_sigma = 4.5\n",
            ),
            Some("intervals."),
        ),
        (
            "wheel-1.5%-slip",
            rig_scenario(
                dir.path(),
                base,
                "wheel",
                &[(
                    "left_diameter_scale = 0.997",
                    "left_diameter_scale = 0.985\nslip_per_curvature_m = 0.02",
                )],
                "",
            ),
            Some("consistency.wheel_error_over_band"),
        ),
        (
            "board-1cm",
            rig_scenario(
                dir.path(),
                base,
                "board",
                &[],
                "\n[rig]\nboards = [{ name = \"x-axis\", dy_m = 0.01 }]\n",
            ),
            Some("intervals."),
        ),
    ];
    for (label, scenario, fails) in &rigs {
        let runs = dir.path().join(label);
        simulate_seeds(scenario.to_str().unwrap(), "101..110", &runs);
        let o =
            agvtool(&["validate", runs.to_str().unwrap(), "--gate", "data/validation/gate.toml"]);
        let (out, err) = text(&o);
        match fails {
            None => assert_eq!(code(&o), 0, "{label}\n{out}\n{err}"),
            Some(gate) => {
                assert_eq!(code(&o), 5, "{label}\n{out}\n{err}");
                let scenario_name = scenario.file_stem().unwrap().to_str().unwrap();
                assert!(
                    err.contains(&format!("[baseline] {scenario_name}: {gate}")),
                    "{label}: {err}"
                );
            }
        }
    }
    // The loop closed (issue 24 §4), for the odometric mis-belief and
    // without truth: `tune --fixes` on the mis-believed rig's runs gives a
    // patch; the same rig under it passes the gate again, its intervals
    // within their tolerance.
    let tuned = dir.path().join("tuned.toml");
    let wheel_runs = dir.path().join("wheel-1.5%-slip");
    let o =
        agvtool(&["tune", wheel_runs.to_str().unwrap(), "--fixes", "-o", tuned.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let after = dir.path().join("wheel-after");
    let o = agvtool(&[
        "simulate",
        rigs[2].1.to_str().unwrap(),
        "--seeds",
        "121..130",
        "--patch",
        tuned.to_str().unwrap(),
        "-o",
        after.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = agvtool(&["validate", after.to_str().unwrap(), "--gate", "data/validation/gate.toml"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "after tune --fixes\n{out}\n{err}");
    assert!(out.contains("pass [baseline] wheel: consistency.wheel_error_over_band"), "{out}");
    assert!(out.contains("pass [baseline] wheel: intervals.end_points_off"), "{out}");
}

/// `dir`'s logs again without any `/sim` channel, as a rig records them.
fn without_truth(dir: &Path, out: &Path) -> PathBuf {
    std::fs::create_dir_all(out).unwrap();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        strip_truth(&path, &out.join(path.file_name().unwrap()));
    }
    out.to_path_buf()
}

/// Copy the log at `from` to `to` without its `/sim` channels.
fn strip_truth(from: &Path, to: &Path) {
    let contents = LogReader::default().read_path(from).unwrap();
    let mut w = LogWriter::create(to).unwrap();
    for r in &contents.records {
        if !matches!(
            r.record,
            LogRecord::Truth(_) | LogRecord::Echo(_) | LogRecord::Passage(_) | LogRecord::Rig(_)
        ) {
            w.write_at(r.log_time_ns, &r.record).unwrap();
        }
    }
    w.finish().unwrap();
}

/// issue 24 §3: without truth the shipped gate judges what it can — the
/// raw scatter against the characterisation's σ — and fails on a rig
/// whose sonar is noisier than the core believes, passes on the matched
/// rig, and does not fail for want of truth.
#[test]
fn validate_without_truth_fails_a_noisy_rig_and_passes_the_matched_one() {
    let dir = tempfile::tempdir().unwrap();
    let base = "data/scenarios/section-8.10.1-corrected.toml";
    for (label, extra, fails) in
        [("matched", "", false), ("noisy", "\n[sonar]\nraw_to_filtered_sigma = 4.5\n", true)]
    {
        let scenario = rig_scenario(dir.path(), base, label, &[], extra);
        let runs = dir.path().join(label);
        simulate_seeds(scenario.to_str().unwrap(), "111..120", &runs);
        let bare = without_truth(&runs, &dir.path().join(format!("{label}-bare")));
        let o =
            agvtool(&["validate", bare.to_str().unwrap(), "--gate", "data/validation/gate.toml"]);
        let (out, err) = text(&o);
        assert!(out.contains("not judged, needs ground truth"), "{label}: {out}");
        assert!(out.contains("consistency.raw_scatter_off"), "{label}: {out}");
        if fails {
            assert_eq!(code(&o), 5, "{label}\n{out}\n{err}");
            assert!(err.contains("consistency.raw_scatter_off"), "{label}: {err}");
            assert!(!err.contains("notch.") && !err.contains("intervals."), "{label}: {err}");
        } else {
            assert_eq!(code(&o), 0, "{label}\n{out}\n{err}");
        }
    }
}

/// §8.3's case in the CI set (issue 24 §5): with spurious low readings on,
/// the spike metric measures the rule against readings that are spikes
/// (more than 3 cm from the noise-free reading, offset included), the
/// notches still meet their gates, and the truth-free scatter check sees
/// the spurious readings the rule lets through (the core's σ does not
/// model them).
#[test]
fn validate_scores_the_spike_rule_on_spurious_readings() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("spurious");
    simulate_seeds("data/scenarios/section-8.3-spurious.toml", "1..10", &runs);
    let json = dir.path().join("r.json");
    let o = agvtool(&[
        "validate",
        runs.to_str().unwrap(),
        "--gate",
        "data/validation/gate.toml",
        "--json",
        json.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let a = &report["variants"][0]["aggregate"];
    let spikes = &a["spikes"];
    let (through, n) = (
        spikes["spikes_accepted"]["rate"].as_f64().unwrap(),
        spikes["spikes_accepted"]["trials"].as_u64().unwrap(),
    );
    assert!(n > 500, "{spikes}");
    // Measured on these seeds: 0.24 of 1471 spikes let through, 258
    // readings dropped by the ranger (below 10 cm) counted apart. Before
    // format version 6 every split echo counted as a spike and the
    // dropped ones as let through. Why the rule passes a quarter of the
    // spurious readings is open (docs/validation.md).
    assert!(through > 0.0 && through < 0.5, "the rule lets {through} of {n} spikes through\n{out}");
    assert!(spikes["readings_dropped"].as_u64().unwrap() > 0, "{spikes}");
    assert!(spikes["genuine_rejected"]["rate"].as_f64().unwrap() < 0.001, "{spikes}");
    // What fails, exactly: the truth-free scatter and tails (the core's σ
    // does not model the spurious readings the rule lets through) and,
    // with truth, the end points' calibration (96.4 % on these seeds, the
    // nominal 97.5 % outside its interval; within the 0.015 tolerance).
    let failed: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("FAIL"))
        .filter_map(|l| l.split(": ").nth(1)?.split(' ').next())
        .collect();
    assert_eq!(
        failed,
        [
            "consistency.raw_scatter_off",
            "consistency.raw_tail_over_gaussian",
            "intervals.nominal_inside"
        ],
        "{out}\n{err}"
    );
}

#[test]
fn validate_refuses_bad_input_naming_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let runs = seeded_runs(dir.path());
    let runs = runs.to_str().unwrap();
    let json = dir.path().join("r.json");
    let json_s = json.to_str().unwrap();
    let not_mcap = dir.path().join("queue.mcap");
    std::fs::write(&not_mcap, "LF,F,0.2,0.0,5.0,0.0\n").unwrap();
    let bad_gate = dir.path().join("gate.toml");
    std::fs::write(&bad_gate, "[baseline]\n\"notch.recall.rate\" = \"~ 0.9\"\n").unwrap();
    let strict_gate = dir.path().join("strict.toml");
    std::fs::write(&strict_gate, "[baseline]\n\"notch.precision.rate\" = \">= 1.01\"\n").unwrap();
    let cases: [(&[&str], i32, &str); 7] = [
        (&["validate", "no/such/dir", "--json", json_s], 3, "no/such/dir"),
        (&["validate", not_mcap.to_str().unwrap(), "--json", json_s], 1, "queue.mcap"),
        (
            &["validate", runs, "--variant", "x:sonar.no_such_key=1", "--json", json_s],
            3,
            "no_such_key",
        ),
        (
            &["validate", runs, "--variant", "x:sonar.filter_alpha=7", "--json", json_s],
            3,
            "filter_alpha",
        ),
        (&["validate", runs, "--variant", "no-assignment", "--json", json_s], 3, "NAME:KEY=VALUE"),
        (
            &["validate", runs, "--gate", bad_gate.to_str().unwrap(), "--json", json_s],
            3,
            "notch.recall.rate",
        ),
        (&["validate", runs, "--tolerance=-1", "--json", json_s], 3, "--tolerance"),
    ];
    for (args, expected, named) in cases {
        let o = agvtool(args);
        let (_, err) = text(&o);
        assert_eq!(code(&o), expected, "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
        assert!(!json.exists(), "{args:?} left a report behind");
    }
    // A failing gate is its own exit code, naming the gate; the report is
    // still written (it is the evidence).
    let o = agvtool(&["validate", runs, "--gate", strict_gate.to_str().unwrap(), "--json", json_s]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 5, "{out}\n{err}");
    assert!(err.contains("notch.precision.rate >= 1.01") && out.contains("FAIL"), "{err}");
    assert!(json.exists());
}

#[test]
fn validate_scores_a_log_without_truth_on_truth_free_metrics_only() {
    let dir = tempfile::tempdir().unwrap();
    let contents = LogReader::default().read_path(root().join("data/sample-8.10.3.mcap")).unwrap();
    let rig = dir.path().join("rig.mcap");
    let mut w = LogWriter::create(&rig).unwrap();
    for r in &contents.records {
        if !matches!(
            r.record,
            LogRecord::Truth(_) | LogRecord::Echo(_) | LogRecord::Passage(_) | LogRecord::Rig(_)
        ) {
            w.write_at(r.log_time_ns, &r.record).unwrap();
        }
    }
    w.finish().unwrap();
    let json = dir.path().join("r.json");
    let o = agvtool(&["validate", rig.to_str().unwrap(), "--json", json.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(
        out.contains("logs (with truth)") && out.contains("1 (0)") && out.contains("n/a"),
        "{out}"
    );
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let agg = &report["variants"][0]["aggregate"];
    for key in ["notch", "intervals", "fixes", "bands"] {
        assert!(agg[key].is_null(), "{key} should be not available: {}", agg[key]);
    }
    assert!(agg["outcomes"]["corrections"]["heading_and_lateral"].as_u64().unwrap() > 0);
}

#[test]
fn analyze_prints_the_design_figures_and_the_thesis_tables_beside_ours() {
    let o = agvtool(&["analyze", "--k-l", "0.2", "--k-pd", "0.823", "--tables", "--json", "-"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let design = &json["design"];
    // §7.6's final design sits near the limited loop's critical gain.
    let limited = design["critical_k_pd_limited"].as_f64().unwrap();
    assert!((limited - 0.812).abs() < 0.0005, "{limited}");
    assert_eq!(design["curve_offset_with_feedforward_m"].as_f64(), Some(0.0));
    let t71 = json["table_7_1"].as_array().unwrap();
    assert_eq!(t71.len(), 6);
    assert_eq!(t71[1]["rise_time_s"]["printed"].as_f64(), Some(13.99));
    let ours = t71[1]["rise_time_s"]["ours"].as_f64().unwrap();
    assert!((ours - 13.99).abs() <= 0.005, "{ours}");
    assert_eq!(json["table_7_2"].as_array().unwrap().len(), 4);

    let o = agvtool(&["analyze", "--tables"]);
    let (out, _) = text(&o);
    assert!(
        out.contains("Table 7.1") && out.contains("Table 7.2") && out.contains("11.86"),
        "{out}"
    );

    let dir = tempfile::tempdir().unwrap();
    let plots = dir.path().join("design");
    let o = agvtool(&["analyze", "--k-l", "0.2", "--plot", plots.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    for png in ["step.png", "locus.png", "curve_offset.png"] {
        let bytes = std::fs::read(plots.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "{png}");
    }

    let o = agvtool(&["analyze", "--speed=-1"]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("--speed"), "{err}");
}

#[test]
fn plan_turns_a_route_into_a_queue_that_checks_and_the_simulator_drives() {
    let dir = tempfile::tempdir().unwrap();
    let queue = dir.path().join("route.txt");
    let route = root().join("data/routes/two-corners.toml");
    let o = agvtool(&["plan", route.to_str().unwrap(), "-o", queue.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = agvtool(&["queue", "check", queue.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("valid, 10 commands"), "{out}");
    // Driven on the simulated rig, by odometry, to the end of the queue.
    let lines: Vec<String> = std::fs::read_to_string(&queue)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| format!("{l:?}"))
        .collect();
    let scenario = dir.path().join("route.toml");
    std::fs::write(
        &scenario,
        format!(
            "seed = 1\nduration_s = 150.0\ncorrections = false\nqueue = [{}]\n\n\
             [initial_pose]\nx_m = 0.0\ny_m = 0.0\nheading_rad = 0.0\n",
            lines.join(", ")
        ),
    )
    .unwrap();
    let log = dir.path().join("route.mcap");
    let o = agvtool(&["simulate", scenario.to_str().unwrap(), "-o", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(out.contains("status Finished"), "{out}");

    // A corner behind the start and an unknown key are refused, naming them.
    let bad = dir.path().join("bad.toml");
    let text_of = std::fs::read_to_string(&route).unwrap();
    std::fs::write(&bad, text_of.replace("x_m = 6.0", "x_m = -6.0")).unwrap();
    let o = agvtool(&[
        "plan",
        bad.to_str().unwrap(),
        "-o",
        dir.path().join("no.txt").to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("bad.toml") && err.contains("corner 0"), "{err}");
    assert!(!dir.path().join("no.txt").exists());
    std::fs::write(&bad, text_of.replace("aisle_m = 2.0", "aisle_width = 2.0")).unwrap();
    let o = agvtool(&["plan", bad.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("aisle_width"), "{err}");
}

/// `agvtool tune` (issue 11): UMBmark and ground-truth calibration, the
/// patch it writes loaded by `replay --patch`, `simulate --patch` and
/// `validate --variant NAME:@FILE`, and bad input refused.
mod tune {
    use super::*;

    /// Seed 1 of both UMBmark squares into `dir` (with `--patch` if given).
    fn squares(dir: &Path, patch: Option<&Path>) {
        for d in ["cw", "ccw"] {
            let scenario = format!("data/scenarios/umbmark-{d}.toml");
            let mut args = vec!["simulate", &scenario, "--seeds", "1", "-o", dir.to_str().unwrap()];
            if let Some(p) = patch {
                args.extend(["--patch", p.to_str().unwrap()]);
            }
            let o = agvtool(&args);
            assert_eq!(code(&o), 0, "{:?}", text(&o));
        }
    }

    fn e_max(out: &str) -> f64 {
        let line = out.lines().find(|l| l.contains("E_max,syst")).unwrap();
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    }

    #[test]
    fn umbmark_patch_shrinks_the_systematic_error_and_loads_everywhere() {
        let dir = tempfile::tempdir().unwrap();
        let before = dir.path().join("before");
        squares(&before, None);
        let tuned = dir.path().join("tuned.toml");
        let json = dir.path().join("tune.json");
        let o = agvtool(&[
            "tune",
            before.to_str().unwrap(),
            "--umbmark",
            "-o",
            tuned.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        let e_before = e_max(&out);
        // The scenarios' known error: E_d = 1.002/0.998, E_b = 1 + 7 mm / W_b.
        let cfg = agv_types::VehicleConfig::from_toml_str(
            &std::fs::read_to_string(&tuned).unwrap(),
            "tuned.toml",
        )
        .unwrap();
        assert!((cfg.geometry.diameter_ratio - 1.002 / 0.998).abs() < 2e-4, "{out}");
        let e_b = 1.0 + 0.007 / agv_types::config::Geometry::default().wheelbase_m;
        assert!((cfg.geometry.wheelbase_scale - e_b).abs() < 2e-3, "{out}");
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        assert_eq!(report["method"], "umbmark");

        // simulate --patch: the core calibrated, the rig unchanged.
        let after = dir.path().join("after");
        squares(&after, Some(&tuned));
        let again = dir.path().join("again.toml");
        let o =
            agvtool(&["tune", after.to_str().unwrap(), "--umbmark", "-o", again.to_str().unwrap()]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        assert!(e_max(&out) * 10.0 < e_before, "before {e_before}, after: {out}");
        // The calibrated log replays identically; replay --patch loads.
        let log = after.join("umbmark-cw-seed1.mcap");
        let o = agvtool(&["replay", log.to_str().unwrap()]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let log = before.join("umbmark-cw-seed1.mcap");
        let o = agvtool(&["replay", log.to_str().unwrap(), "--patch", tuned.to_str().unwrap()]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        assert!(out.contains("against the log's configuration"), "{out}");
        // validate --variant NAME:@FILE loads it as a variant.
        let variant = format!("tuned:@{}", tuned.display());
        let o = agvtool(&["validate", before.to_str().unwrap(), "--variant", &variant]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        assert!(out.contains("tuned"), "{out}");

        // Against the ground truth of the same logs: all three constants.
        let truth = dir.path().join("truth.toml");
        let report = dir.path().join("report");
        let o = agvtool(&[
            "tune",
            before.to_str().unwrap(),
            "-o",
            truth.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        assert!(out.contains("95 %") && out.contains("metres_per_count"), "{out}");
        // Two noise-free squares cannot tell the wheel noise from none: said.
        assert!(out.contains("restricted likelihood over 2 log(s)"), "{out}");
        assert!(out.contains("warning: these logs hardly determine the wheel noise"), "{out}");
        // The wheel noise given: in the JSON as given, with no interval; a
        // noise that is not a σ is a usage error, and nothing is written.
        let json = dir.path().join("given.json");
        let given = dir.path().join("given.toml");
        let o = agvtool(&[
            "tune",
            before.to_str().unwrap(),
            "-o",
            given.to_str().unwrap(),
            "--wheel-noise",
            "1.3e-4",
            "--json",
            json.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let noise = &v["truth"]["wheel_noise"];
        assert_eq!(noise["sd_m_per_sqrt_m"], 1.3e-4, "{noise}");
        assert_eq!(noise["given"], true, "{noise}");
        // The logs' own interval is reported beside it; 1.3e-4 lies inside.
        assert!(noise["interval_m_per_sqrt_m"][1].as_f64().unwrap() > 1.3e-4, "{noise}");
        let (out, _) = text(&o);
        assert!(
            out.contains("given; the 2 log(s) alone allow 95 %") && !out.contains("warning"),
            "{out}"
        );
        let bad = dir.path().join("bad.toml");
        let o = agvtool(&[
            "tune",
            before.to_str().unwrap(),
            "-o",
            bad.to_str().unwrap(),
            "--wheel-noise=-1",
        ]);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 2, "{err}");
        assert!(err.contains("wheel noise is a finite σ ≥ 0"), "{err}");
        assert!(!bad.exists());
        let text_out = std::fs::read_to_string(&truth).unwrap();
        assert!(text_out.contains("metres_per_count = "), "{text_out}");
        // The report: the patch, the drift before and after, the plots.
        let md = std::fs::read_to_string(report.join("report.md")).unwrap();
        assert!(md.contains("`geometry.diameter_ratio`") && md.contains("| tuned (mm) |"), "{md}");
        for png in ["drift.png", "online.png"] {
            let bytes = std::fs::read(report.join(png)).unwrap();
            assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "{png}");
        }
    }

    #[test]
    fn bands_are_chosen_on_fit_runs_and_quoted_on_held_out_runs() {
        let dir = tempfile::tempdir().unwrap();
        let runs = dir.path().join("runs");
        simulate_seeds("data/scenarios/section-8.10.3-complex.toml", "1..4", &runs);
        let tuned = dir.path().join("tuned.toml");
        let json = dir.path().join("tune.json");
        let o = agvtool(&[
            "tune",
            runs.to_str().unwrap(),
            "-o",
            tuned.to_str().unwrap(),
            "--bands",
            "--json",
            json.to_str().unwrap(),
        ]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{out}{err}");
        assert!(out.contains("chosen on 2 fit logs, quoted on 2 held-out logs"), "{out}");
        assert!(out.contains("rule thesis") && out.contains("rule sound"), "{out}");
        // Four short runs cannot establish 99 % at 95 % confidence: said.
        // (Three on this tiled floor do not determine E_d to 0.1 %: refused.)
        assert!(out.contains("do not establish 99.0 %"), "{out}");
        let patch: toml::Table = toml::from_str(&std::fs::read_to_string(&tuned).unwrap()).unwrap();
        let alpha = patch["bands"]["alpha"].as_float().unwrap();
        let beta = patch["bands"]["beta"].as_float().unwrap();
        assert!((1.0..=1.01).contains(&alpha) && (0.99..=1.0).contains(&beta), "{alpha} {beta}");
        assert!((alpha - 1.0 - (1.0 - beta)).abs() < 1e-12);
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let rules = report["bands"]["rules"].as_array().unwrap();
        assert_eq!(rules.len(), 2);
        assert!(rules[0]["thesis_held_out"]["stretches"]["trials"].as_u64().unwrap() > 0);
        // The patch loads where every other patch loads.
        let variant = format!("tuned:@{}", tuned.display());
        let o = agvtool(&["validate", runs.to_str().unwrap(), "--variant", &variant]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        // A target outside (0, 1) is refused and nothing is written.
        let again = dir.path().join("again.toml");
        let o = agvtool(&[
            "tune",
            runs.to_str().unwrap(),
            "-o",
            again.to_str().unwrap(),
            "--bands",
            "--band-target",
            "1.5",
        ]);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 3, "{err}");
        assert!(err.contains("--band-target"), "{err}");
        assert!(!again.exists());
    }

    /// `--hold-wheelbase`: straight runs give k and E_d (the §8.10.1
    /// vehicle: left wheel 0.3 % small, so E_d = 1/0.997 and k = 0.9985 of
    /// the nominal 6.31 mm), E_b stays out of the patch.
    #[test]
    fn straight_runs_calibrate_k_and_e_d_with_the_wheelbase_held() {
        let dir = tempfile::tempdir().unwrap();
        let src =
            std::fs::read_to_string(root().join("data/scenarios/section-8.10.1-uncorrected.toml"))
                .unwrap()
                .replace("\"../boards/", &format!("\"{}/", root().join("data/boards").display()))
                .replace("\"LF,F,0.2,0.0,5.0,0.0\"", "\"LF,F,0.2,0.0,20.0,0.0\"")
                .replace("duration_s = 40.0", "duration_s = 110.0")
                .replace("amplitude = 0.01", "amplitude = 0.0");
        let scenario = dir.path().join("straight-20m.toml");
        std::fs::write(&scenario, src).unwrap();
        let runs = dir.path().join("runs");
        let o = agvtool(&[
            "simulate",
            scenario.to_str().unwrap(),
            "--seeds",
            "1..2",
            "-o",
            &format!("{}/", runs.display()),
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let patch = dir.path().join("k.toml");
        let json = dir.path().join("k.json");
        let o = agvtool(&[
            "tune",
            runs.to_str().unwrap(),
            "--hold-wheelbase",
            "-o",
            patch.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{out}{err}");
        assert!(out.contains("held at the logs'"), "{out}");
        let text = std::fs::read_to_string(&patch).unwrap();
        assert!(text.contains("metres_per_count") && text.contains("diameter_ratio"), "{text}");
        assert!(!text.contains("wheelbase_scale"), "{text}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let t = &v["truth"];
        assert_eq!(t["wheelbase_held"], true, "{t}");
        let value = |key: &str| t[key]["value"].as_f64().unwrap();
        assert!((value("diameter_ratio") * 0.997 - 1.0).abs() < 3e-4, "{t}");
        assert!((value("metres_per_count") / (0.00631 * 0.9985) - 1.0).abs() < 1e-3, "{t}");
    }

    #[test]
    fn bad_input_is_refused_naming_it_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let out_file = dir.path().join("tuned.toml");
        let refused = |args: &[&str], needles: &[&str]| {
            let mut all = vec!["tune"];
            all.extend_from_slice(args);
            all.extend(["-o", out_file.to_str().unwrap()]);
            let o = agvtool(&all);
            let (_, err) = text(&o);
            assert_eq!(code(&o), 3, "{err}");
            for n in needles {
                assert!(err.contains(n), "missing {n:?} in {err}");
            }
            assert!(!out_file.exists());
        };
        // A rig log: no truth (and no fixes-based estimation yet).
        let rig = dir.path().join("rig.mcap");
        strip_truth(&root().join("data/sample-8.10.3.mcap"), &rig);
        refused(&[rig.to_str().unwrap()], &["rig.mcap", "no ground truth"]);
        // A single straight run: nothing about the wheelbase.
        let straight = dir.path().join("straight.mcap");
        let o = agvtool(&[
            "simulate",
            "data/scenarios/section-8.10.1-uncorrected.toml",
            "-o",
            straight.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        refused(
            &[straight.to_str().unwrap()],
            &["wheelbase is not identifiable", "drive a curve", "--hold-wheelbase"],
        );
        // Holding E_b, the 5 m run is still too short to say E_d and k.
        refused(
            &[straight.to_str().unwrap(), "--hold-wheelbase"],
            &["too little motion", "m more"],
        );
        // Logs of two vehicles.
        let patch = dir.path().join("p.toml");
        std::fs::write(&patch, "[geometry]\nwheelbase_scale = 1.01\n").unwrap();
        let other = dir.path().join("other.mcap");
        let o = agvtool(&[
            "simulate",
            "data/scenarios/section-8.10.1-uncorrected.toml",
            "--patch",
            patch.to_str().unwrap(),
            "-o",
            other.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        refused(
            &[straight.to_str().unwrap(), other.to_str().unwrap()],
            &["straight.mcap", "other.mcap", "different vehicles", "wheelbase_scale"],
        );
        // A patch with a bad key fails naming the file and the key.
        std::fs::write(&patch, "[geometry]\nwheelbase_scal = 1.01\n").unwrap();
        let o =
            agvtool(&["replay", straight.to_str().unwrap(), "--patch", patch.to_str().unwrap()]);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 3, "{err}");
        assert!(err.contains("p.toml") && err.contains("wheelbase_scal"), "{err}");
    }
}

// ---- import (docs/raw-format.md) ----

fn summary_without_provenance(json: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap();
    let s = v["summary"].as_object_mut().unwrap();
    for key in ["source", "determinism", "read_issues"] {
        s.remove(key);
    }
    v
}

/// simulate → raw → import → replay gives the replay (summary and every
/// frame row) of simulate → MCAP → replay; info shows the provenance.
#[test]
fn simulate_raw_then_import_replays_as_the_simulated_log() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let s = scenario(dir.path());
    let o = agvtool(&["simulate", s.to_str().unwrap(), "-o", &p("sim.mcap"), "--raw", &p("raw")]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = agvtool(&["import", &p("raw"), "-o", &p("imp.mcap"), "--json", &p("report.json")]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("encoder gaps: none") && out.contains("wrote"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("report.json")).unwrap()).unwrap();
    assert_eq!(report["encoders"]["gaps"]["count"], 0);

    let mut replays = Vec::new();
    for log in ["sim.mcap", "imp.mcap"] {
        let frames = p(&format!("{log}.csv"));
        let o =
            agvtool(&["replay", &p(log), "--json", &p(&format!("{log}.json")), "--out", &frames]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{err}");
        let json = std::fs::read_to_string(p(&format!("{log}.json"))).unwrap();
        replays.push((out, summary_without_provenance(&json), std::fs::read(frames).unwrap()));
    }
    assert!(replays[0].0.contains("identical to the log's on-board state"), "{}", replays[0].0);
    assert!(replays[1].0.contains("no on-board state in the log"), "{}", replays[1].0);
    assert_eq!(replays[0].1, replays[1].1);
    assert!(replays[0].2 == replays[1].2, "frame tables differ");

    let o = agvtool(&["info", &p("imp.mcap")]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains(&format!("imported from {}", p("raw"))), "{out}");
    assert!(out.contains("0 gaps (0 ticks lost)"), "{out}");
    let o = agvtool(&["info", &p("imp.mcap"), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["import"], report);
}

#[test]
fn import_refuses_bad_input_naming_file_and_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw");
    std::fs::create_dir(&raw).unwrap();
    let out = dir.path().join("out.mcap");
    let run = |extra: &[&str]| {
        let mut args = vec!["import", raw.to_str().unwrap(), "-o", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        agvtool(&args)
    };
    std::fs::write(raw.join("queue.txt"), "LF,F,0.2,0.0,5.0,0.0\nST,0\n").unwrap();
    // A missing file: exit 1, named.
    let o = run(&[]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 1, "{err}");
    assert!(err.contains("encoders.csv: missing"), "{err}");
    // A malformed line: exit 3, file and line named; --lenient skips it.
    let mut csv = String::from("time,left_counter,right_counter\n");
    for k in 1..=30u64 {
        csv.push_str(&format!("{},{k},{k}\n", k * 100_000_000));
    }
    std::fs::write(raw.join("encoders.csv"), format!("{csv}3100000000,x,31\n")).unwrap();
    let o = run(&[]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("encoders.csv:32 column left_counter: malformed"), "{err}");
    assert!(!out.exists());
    let o = run(&["--lenient"]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(stdout.contains("malformed lines skipped: 1"), "{stdout}");
    std::fs::remove_file(&out).unwrap();
    // Disorder beyond the window: exit 3, named.
    std::fs::write(raw.join("encoders.csv"), format!("{csv}500000000,5,5\n")).unwrap();
    let o = run(&["--reorder-window", "0.5"]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("encoders.csv:32 column time: out of the reordering window"), "{err}");
    assert!(!out.exists());
    // A bad run.toml: exit 3, line and key named.
    std::fs::write(raw.join("run.toml"), "[time]\nunit = \"s\"\n").unwrap();
    let o = run(&[]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 3, "{err}");
    assert!(err.contains("run.toml:2"), "{err}");
    assert!(!out.exists());
}

#[test]
fn the_raw_sample_imports_and_is_regenerated_by_data_generate_sh() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("rig.mcap");
    let o = agvtool(&["import", "data/raw/section-8.10.1", "-o", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("encoder gaps: none"), "{out}");
    let o = agvtool(&["replay", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("final status Finished") && out.contains("no on-board state"), "{out}");
    // It validates on its pose truth; with no sonar truth the notches are
    // not scored (rather than scored as all false).
    let o = agvtool(&["validate", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("logs (with truth)               1 (1)"), "{out}");
    assert!(out.contains("notch precision                 n/a"), "{out}");
    assert!(out.contains("end-point interval coverage"), "{out}");
    // data/generate.sh writes it exactly so.
    let fresh = dir.path().join("raw");
    let o = agvtool(&[
        "simulate",
        "data/scenarios/section-8.10.1-corrected.toml",
        "--raw",
        fresh.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    for f in [
        "encoders.csv",
        "sonar.csv",
        "wheels.csv",
        "truth.csv",
        "queue.txt",
        "vehicle.toml",
        "boards.toml",
        "run.toml",
    ] {
        let committed = std::fs::read(root().join("data/raw/section-8.10.1").join(f)).unwrap();
        assert!(
            std::fs::read(fresh.join(f)).unwrap() == committed,
            "data/raw/section-8.10.1/{f} is stale: run data/generate.sh"
        );
    }
}

/// A 2 s gap cut into the raw sample's encoder ticks: import reports it
/// exactly, and replay names the frame that spans it.
#[test]
fn an_encoder_gap_is_reported_by_import_and_marked_by_replay() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw");
    std::fs::create_dir(&raw).unwrap();
    let sample = root().join("data/raw/section-8.10.1");
    for entry in std::fs::read_dir(&sample).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), raw.join(entry.file_name())).unwrap();
    }
    let encoders = std::fs::read_to_string(sample.join("encoders.csv")).unwrap();
    let cut: String = encoders
        .lines()
        .filter(|l| match l.split(',').next().unwrap().parse::<u64>() {
            Ok(t) => !(2_000_000_001..4_000_000_000).contains(&t),
            Err(_) => true,
        })
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(raw.join("encoders.csv"), cut).unwrap();
    let log = dir.path().join("gap.mcap");
    let o = agvtool(&["import", raw.to_str().unwrap(), "-o", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("encoder gaps: 1 (19 ticks lost, longest 2.000 s)"), "{out}");
    assert!(out.contains("after 2.000 s: 2.000 s (19 ticks lost; encoders.csv:23)"), "{out}");
    let o = agvtool(&["replay", log.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(out.contains("import: 1 encoder gap(s), 19 ticks lost"), "{out}");
    assert!(out.contains("frame 21 at 4.000 s spans 2.000 s (19 ticks lost)"), "{out}");
}

#[test]
fn an_imported_characterisation_run_calibrates_as_the_simulated_log_does() {
    // simulate → raw → import → calibrate gives the cells of simulate →
    // MCAP → calibrate (issue 12: imported logs calibrate).
    let dir = tempfile::tempdir().unwrap();
    let scenario = "data/scenarios/characterisation/cell-060cm-20deg.toml";
    let raw = dir.path().join("raw");
    let simulated = dir.path().join("simulated.mcap");
    let imported = dir.path().join("imported.mcap");
    for args in [
        vec!["simulate", scenario, "--raw", raw.to_str().unwrap()],
        vec!["simulate", scenario, "-o", simulated.to_str().unwrap()],
        vec!["import", raw.to_str().unwrap(), "-o", imported.to_str().unwrap()],
    ] {
        let o = agvtool(&args);
        assert_eq!(code(&o), 0, "{args:?}: {:?}", text(&o));
    }
    let cells = |log: &Path, name: &str| {
        let out = dir.path().join(name);
        let o = agvtool(&["calibrate", log.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        let (stdout, stderr) = text(&o);
        assert_eq!(code(&o), 0, "{stdout}{stderr}");
        assert!(format!("{stdout}{stderr}").contains("1 cells"), "{stdout}{stderr}");
        std::fs::read_to_string(out.join("cells.csv")).unwrap()
    };
    assert_eq!(cells(&imported, "from-import"), cells(&simulated, "from-simulation"));
}

/// Python with `duckdb`, or `None` (the test is skipped unless
/// `AGVTOOL_REQUIRE_DUCKDB=1`, as CI sets).
fn duckdb_python() -> Option<&'static str> {
    let ok = Command::new("python3")
        .args(["-c", "import duckdb"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some("python3");
    }
    assert!(
        std::env::var("AGVTOOL_REQUIRE_DUCKDB").as_deref() != Ok("1"),
        "AGVTOOL_REQUIRE_DUCKDB=1 but python3 cannot import duckdb (pip install duckdb)"
    );
    eprintln!("skipped: python3 cannot import duckdb (pip install duckdb)");
    None
}

#[test]
fn many_logs_replay_into_one_hive_dataset_that_duckdb_reads_per_log() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.mcap");
    std::fs::copy(root().join("data/sample-8.10.3.mcap"), &a).unwrap();
    let b = dir.path().join("b.mcap");
    let o =
        agvtool(&["simulate", scenario(dir.path()).to_str().unwrap(), "-o", b.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let out = dir.path().join("frames");
    let json = dir.path().join("summaries.json");
    let o = agvtool(&[
        "replay",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        &format!("{}/", out.display()),
        "--json",
        json.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}{err}");
    assert!(
        out.join("log=a/frames.parquet").is_file() && out.join("log=b/frames.parquet").is_file()
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let frames: Vec<(String, u64)> = v["logs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            (l["partition"].as_str().unwrap().to_string(), l["summary"]["frames"].as_u64().unwrap())
        })
        .collect();
    assert_eq!(frames.iter().map(|f| f.0.as_str()).collect::<Vec<_>>(), ["a", "b"]);
    assert_ne!(frames[0].1, frames[1].1, "two different logs");
    if let Some(python) = duckdb_python() {
        let query = format!(
            "import duckdb; print(duckdb.sql(\"select log, count(*) from read_parquet('{}/*/*.parquet', hive_partitioning=true) group by log order by log\").fetchall())",
            out.display()
        );
        let o = Command::new(python).args(["-c", &query]).output().unwrap();
        let (got, err) = text(&o);
        assert!(o.status.success(), "{err}");
        let want = format!("[('a', {}), ('b', {})]", frames[0].1, frames[1].1);
        assert_eq!(got.trim(), want);
    }
    // validate's event tables: the same layout, one band row per frame.
    let events = dir.path().join("events");
    let o = agvtool(&[
        "validate",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--events",
        events.to_str().unwrap(),
    ]);
    assert!(code(&o) == 0 || code(&o) == 5, "{:?}", text(&o));
    for kind in ["passages", "fixes", "bands"] {
        for log in ["a", "b"] {
            let f = events.join(format!("{kind}/log={log}/{kind}.parquet"));
            assert!(f.is_file(), "{}", f.display());
        }
    }
    if let Some(python) = duckdb_python() {
        let query = format!(
            "import duckdb; print(duckdb.sql(\"select log, count(*) from read_parquet('{}/bands/*/*.parquet', hive_partitioning=true) group by log order by log\").fetchall())",
            events.display()
        );
        let o = Command::new(python).args(["-c", &query]).output().unwrap();
        let (got, err) = text(&o);
        assert!(o.status.success(), "{err}");
        assert_eq!(got.trim(), format!("[('a', {}), ('b', {})]", frames[0].1, frames[1].1));
    }
    // A directory holding something else is not replaced.
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("keep.txt"), "mine").unwrap();
    let o = agvtool(&["replay", a.to_str().unwrap(), "--out", &format!("{}/", other.display())]);
    assert_ne!(code(&o), 0);
    assert!(text(&o).1.contains("keep.txt"), "{:?}", text(&o));
    assert_eq!(std::fs::read_to_string(other.join("keep.txt")).unwrap(), "mine");

    // One log that cannot be replayed: named, non-zero exit, no dataset.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not a log").unwrap();
    let out2 = dir.path().join("frames2");
    let o = agvtool(&[
        "replay",
        a.to_str().unwrap(),
        bad.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 1, "{stdout}{err}");
    assert!(err.contains("bad.mcap") && err.contains("nothing written"), "{err}");
    assert!(!out2.exists());
    // Several logs and a single-log flag: a usage error naming it.
    let o = agvtool(&["replay", a.to_str().unwrap(), b.to_str().unwrap(), "--save", "x.rrd"]);
    assert_ne!(code(&o), 0);
    assert!(text(&o).1.contains("--save takes one log"), "{:?}", text(&o));
}

/// `simulate SCENARIO --seeds SEEDS`, then `validate` of the logs with
/// each `--variant`; the validation's JSON.
fn simulate_and_validate(scenario: &str, seeds: &str, variants: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("runs");
    let logs_dir = format!("{}/", logs.display());
    let o = agvtool(&["simulate", scenario, "--seeds", seeds, "-o", &logs_dir]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let json = dir.path().join("v.json");
    let mut args = vec!["validate", logs.to_str().unwrap(), "--json", json.to_str().unwrap()];
    for v in variants {
        args.extend(["--variant", v]);
    }
    let o = agvtool(&args);
    assert!(code(&o) == 0, "{:?}", text(&o));
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

/// Issue 11: the on-line calibration follows a tyre change. Twenty seeded
/// runs of data/scenarios/adaptation-step.toml (the circuit five times,
/// the left wheel 0.5 % larger from 120 s: true E_d 1.00401 → 0.99902),
/// validated against the wheel-travel truth at the last frame, 3½ laps
/// after the step: the E_d estimate is on the new value (mean error under
/// a fifth of the step, rms under half of it), and the NEES of E_d and of
/// E_b (in the core's terms, which the step moves too) lie within the
/// χ²₂₀ 95 % bounds. (E_b's NEES was 1.85 over 50 seeds while the seeds
/// shared one quantisation draw; with a random encoder phase per seed,
/// 1.23: scripts/adaptation-experiment.sh.)
#[test]
fn the_on_line_calibration_follows_a_half_percent_tyre_change() {
    let v = simulate_and_validate("data/scenarios/adaptation-step.toml", "1..20", &[]);
    let a = &v["variants"][0]["aggregate"]["adaptation"];
    assert_eq!(a["logs"], 20, "{a}");
    assert_eq!(a["diameter_ratio_nees"]["consistent"], true, "{a}");
    assert_eq!(a["wheelbase_scale_nees"]["consistent"], true, "{a}");
    let error = &a["diameter_ratio_error"];
    assert!(error["mean"].as_f64().unwrap().abs() < 0.001, "{a}");
    assert!(error["rms"].as_f64().unwrap() < 0.0025, "{a}");
}

/// Issue 11: the on-line calibration's σ is honest in closed loop. Fifty
/// seeded runs of data/scenarios/adaptation-circuit.toml (known E_d, E_b;
/// boards on both long sides of a circuit), validated against the
/// simulator's wheel-travel truth: the mean NEES of E_d and of E_b lies
/// within the χ²₅₀ 95 % bounds, and the calibrated runs end nearer their
/// goal than with the adaptation off. (Before the innovation was wrapped
/// as a whole, E_d's NEES here was 133 and E_b sat in its clamp.)
#[test]
fn the_on_line_calibration_sigma_is_consistent_over_fifty_closed_loop_seeds() {
    let v = simulate_and_validate(
        "data/scenarios/adaptation-circuit.toml",
        "1..50",
        &["off:adaptation.enabled=false", "bands:adaptation.bands=true"],
    );
    let agg = |i: usize| &v["variants"][i]["aggregate"];
    let a = &agg(0)["adaptation"];
    assert_eq!(a["logs"], 50, "{a}");
    for key in ["diameter_ratio_nees", "wheelbase_scale_nees"] {
        let n = &a[key];
        assert_eq!(n["n"], 50, "{key}: {n}");
        assert_eq!(n["consistent"], true, "{key}: {n}");
    }
    // Errors within 0.5 % (E_d) and 1 % (E_b) on every run.
    assert!(a["diameter_ratio_error"]["worst"].as_f64().unwrap().abs() < 0.005, "{a}");
    assert!(a["wheelbase_scale_error"]["worst"].as_f64().unwrap().abs() < 0.01, "{a}");
    assert!(agg(1)["adaptation"].is_null());
    let final_x = |i: usize| agg(i)["outcomes"]["final_error_x_m"]["rms"].as_f64().unwrap();
    assert!(final_x(0) < 0.5 * final_x(1), "adapted {} vs off {}", final_x(0), final_x(1));
    // The band constants on line (`adaptation.bands`): tighter bands that
    // still hold the truth at ≥ 99 % of frames (Clopper–Pearson lower bound).
    let bands = |i: usize| &agg(i)["bands"];
    assert!(bands(2)["inside"]["ci_low"].as_f64().unwrap() >= 0.99, "{}", bands(2));
    let tight = |i: usize| bands(i)["tightness_x"].as_f64().unwrap();
    assert!(tight(2) < 0.8 * tight(0), "adaptive {} vs fixed {}", tight(2), tight(0));
}

/// `correction.notch_guard` and `correction.pair_gradient_check`
/// (docs/validation.md, "A first measurement on a notch edge"): seed 13 of
/// the tyre-change circuit is lost along the north board with the thesis'
/// guard at the estimated x — after the long stretch the estimate is 4 cm
/// behind, the rear sensor truly on a notch's edge, and that measurement
/// (45 mrad wrong) is taken inside the wide bands — and finishes with the
/// guard widened by the bands (never refusing a measurement as outside
/// them), and with the check that the two lines agree in gradient.
#[test]
fn the_notch_guard_within_the_bands_keeps_the_tyre_change_run_on_track() {
    let dir = tempfile::tempdir().unwrap();
    let summary = |patch: Option<&str>| {
        let log = dir.path().join("run.mcap");
        let patch_path = dir.path().join("patch.toml");
        let mut args = vec![
            "simulate".to_string(),
            "data/scenarios/adaptation-step.toml".into(),
            "--seed".into(),
            "13".into(),
            "-o".into(),
            log.display().to_string(),
        ];
        if let Some(text) = patch {
            std::fs::write(&patch_path, text).unwrap();
            args.extend(["--patch".into(), patch_path.display().to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = agvtool(&args);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let json = dir.path().join("replay.json");
        let o = agvtool(&["replay", log.to_str().unwrap(), "--json", json.to_str().unwrap()]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        v["summary"].clone()
    };
    let estimate = summary(None);
    assert_eq!(estimate["final_status"]["kind"], "lost", "{estimate}");
    let bands = summary(Some("[correction]\nnotch_guard = \"bands\"\n"));
    assert_eq!(bands["final_status"]["kind"], "finished", "{bands}");
    assert_eq!(bands["corrections"]["refused_by"]["outside_bands"], 0, "{bands}");
    let pair = summary(Some("[correction]\npair_gradient_check = true\n"));
    assert_eq!(pair["final_status"]["kind"], "finished", "{pair}");
    assert!(pair["corrections"]["refused_by"]["bad_fit"].as_u64().unwrap() > 0, "{pair}");
}
