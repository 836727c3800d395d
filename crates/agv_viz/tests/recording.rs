//! The Rerun sink on a real closed-loop run (agv_sim, the §8.10.1 five-metre
//! run beside the x-axis board): an `.rrd` is written, the Rerun CLI of the
//! matching version loads it, and connecting to a port where no viewer
//! listens fails with a clear error instead of hanging.

mod common;

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use agv_guidance::guidance::GuidanceEvent;
use agv_viz::{ConnectError, RerunOptions, RerunSink, VizError};

/// `rerun` CLI version the SDK is pinned to (Cargo.toml).
const RERUN_VERSION: &str = "0.36.3";

fn temp_rrd(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("agv_viz_{name}_{}.rrd", std::process::id()))
}

fn save_run(path: &Path) -> common::Run {
    let run = common::five_metre_run();
    let mut sink = RerunSink::save(path, RerunOptions::default()).unwrap();
    run.replay_into(&mut sink).unwrap();
    drop(sink);
    run
}

#[test]
fn saves_a_closed_loop_run_to_a_non_empty_rrd() {
    let path = temp_rrd("save");
    let run = save_run(&path);
    // The run exercises what the map draws: datproc beside the board
    // (rays, fitted lines) and corrections.
    assert!(run.outputs.len() > 100, "{} frames", run.outputs.len());
    assert!(
        run.outputs.iter().any(|o| o
            .datproc
            .as_ref()
            .is_some_and(|d| d.sensors().iter().any(|s| s.line.is_some())))
    );
    assert!(
        run.outputs
            .iter()
            .flat_map(|o| &o.events)
            .any(|e| matches!(e, GuidanceEvent::Corrected { .. }))
    );
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    assert_eq!(&bytes[..4], b"RRF2", "not an rrd stream header");
    std::fs::remove_file(&path).ok();
}

/// The `rerun` executable, or `None` (with a notice) when it is not on
/// PATH and `AGVTOOL_REQUIRE_RERUN=1` is not set.
fn rerun_cli() -> Option<&'static str> {
    let found = Command::new("rerun").arg("--version").output().ok().filter(|o| o.status.success());
    let required = std::env::var("AGVTOOL_REQUIRE_RERUN").is_ok_and(|v| v == "1");
    match found {
        Some(out) => {
            let version = String::from_utf8_lossy(&out.stdout);
            assert!(
                version.contains(RERUN_VERSION),
                "rerun on PATH is `{}`, need {RERUN_VERSION} (pip install rerun-sdk=={RERUN_VERSION})",
                version.trim()
            );
            Some("rerun")
        }
        None if required => {
            panic!(
                "AGVTOOL_REQUIRE_RERUN=1 but no `rerun` on PATH (pip install rerun-sdk=={RERUN_VERSION})"
            )
        }
        None => {
            // Written to the real stderr, not `eprintln!`, which libtest
            // captures for passing tests: the skip must be visible.
            use std::io::Write as _;
            writeln!(
                std::io::stderr(),
                "NOTICE: skipping the Rerun CLI check: no `rerun` on PATH \
                 (pip install rerun-sdk=={RERUN_VERSION}; set AGVTOOL_REQUIRE_RERUN=1 to make this fail)"
            )
            .ok();
            None
        }
    }
}

#[test]
fn rerun_cli_verifies_and_prints_the_saved_file() {
    let Some(cli) = rerun_cli() else { return };
    let path = temp_rrd("verify");
    save_run(&path);
    let verify = Command::new(cli)
        .args(["rrd", "verify"])
        .arg(&path)
        .env("RERUN_ANALYTICS", "0")
        .output()
        .unwrap();
    assert!(
        verify.status.success(),
        "rerun rrd verify failed:\n{}\n{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    let print = Command::new(cli)
        .args(["rrd", "print"])
        .arg(&path)
        .env("RERUN_ANALYTICS", "0")
        .output()
        .unwrap();
    assert!(print.status.success(), "{}", String::from_utf8_lossy(&print.stderr));
    let listing = String::from_utf8_lossy(&print.stdout);
    for entity in [
        "/map/boards",
        "/map/demand_path",
        "/map/estimate/outline",
        "/map/estimate/band",
        "/map/truth/outline",
        "/map/sensors/rays",
        "/map/corrections/all",
        "/series/lateral/estimate",
        "/series/curvature/applied",
        "/series/speed/base",
        "/series/range/rear_left/raw",
        "/series/range/front_left/fit",
        "/series/gradient/front_left",
        "/series/in_notch/rear_left",
        "/events",
    ] {
        assert!(listing.contains(entity), "{entity} missing from `rerun rrd print`:\n{listing}");
    }
    std::fs::remove_file(&path).ok();
}

/// A/B (issue 15): the baseline and a variant streamed into one
/// recording, the variant under its own paths; the Rerun CLI verifies the
/// file and lists both, and the variant's differing frames are marked.
#[test]
fn a_baseline_and_a_variant_share_one_recording() {
    let path = temp_rrd("ab");
    let run = common::five_metre_run();
    let mut sink = RerunSink::save(&path, RerunOptions::default()).unwrap();
    sink.hold_open(true);
    run.replay_into(&mut sink).unwrap();
    sink.begin_variant("a3", 0);
    sink.hold_open(false);
    let variant =
        agv_replay::Overrides { set: vec!["sonar.filter_alpha=0.3".into()], ..Default::default() };
    run.replay_with(&mut sink, &variant).unwrap();
    drop(sink);
    let Some(cli) = rerun_cli() else { return };
    let verify = Command::new(cli).args(["rrd", "verify"]).arg(&path).output().unwrap();
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stderr));
    let print = Command::new(cli).args(["rrd", "print"]).arg(&path).output().unwrap();
    let listing = String::from_utf8_lossy(&print.stdout);
    for entity in [
        "/map/estimate/outline",
        "/map/estimate/a3/outline",
        "/map/estimate/a3/track/recent/00",
        "/series/lateral/a3/estimate",
        "/series/range/rear_left/a3/raw",
        "/events/a3/differs",
    ] {
        assert!(listing.contains(entity), "{entity} missing from `rerun rrd print`:\n{listing}");
    }
    // The true pose is drawn once, for the baseline.
    assert!(!listing.contains("/map/truth/a3"), "{listing}");
    std::fs::remove_file(&path).ok();
}

#[test]
fn connect_to_a_port_without_viewer_fails_fast_with_a_clear_error() {
    // A port nobody listens on: bind, note it, release it.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let (tx, rx) = mpsc::channel();
    let u = url.clone();
    std::thread::spawn(move || {
        let opts =
            RerunOptions { connect_timeout: Duration::from_millis(300), ..RerunOptions::default() };
        let result = RerunSink::connect(Some(&u), opts).map(|_| ());
        tx.send(result).ok();
    });
    // A hang guard, not a timing assertion: a hang would block forever.
    let result = rx.recv_timeout(Duration::from_secs(60)).expect("connect hung");
    match result {
        Err(VizError::Connect(ConnectError::NotConnected { url: u, .. })) => assert_eq!(u, url),
        other => panic!("expected NotConnected, got {other:?}"),
    }
    let message =
        VizError::Connect(ConnectError::NotConnected { url: url.clone(), timeout_s: 0.3 })
            .to_string();
    assert!(message.contains(&url) && message.contains("rerun-sdk==0.36.3"), "{message}");
}

#[test]
fn bad_urls_are_refused() {
    let opts = RerunOptions::default();
    assert!(matches!(
        RerunSink::connect(Some("not a url"), opts.clone()),
        Err(VizError::Connect(ConnectError::BadUrl { .. }))
    ));
}

/// A headless Rerun gRPC server (`rerun --serve-grpc`) on a free loopback
/// port, killed on drop. PyPI's `rerun` is a Python wrapper that runs the
/// real binary as a child, so the server gets its own process group and
/// the whole group is killed.
struct Server {
    child: std::process::Child,
    url: String,
}

impl Server {
    fn start(cli: &str) -> Server {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new(cli)
            .args(["--serve-grpc", "--bind", "127.0.0.1", "--port", &port.to_string()])
            .env("RERUN_ANALYTICS", "0")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap();
        Server { child, url: format!("rerun+http://127.0.0.1:{port}/proxy") }
    }
}

impl Server {
    fn kill(&mut self) {
        if matches!(self.child.try_wait(), Ok(Some(_))) {
            return;
        }
        let group = format!("-{}", self.child.id());
        Command::new("kill").args(["-KILL", "--", &group]).status().ok();
        self.child.wait().ok();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Runs `f` on a thread; a hang guard (not a timing assertion).
fn bounded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        tx.send(f()).ok();
    });
    rx.recv_timeout(Duration::from_secs(120)).expect("hung")
}

#[test]
fn streams_a_run_to_a_live_rerun_server_and_fails_cleanly_when_it_goes() {
    let Some(cli) = rerun_cli() else { return };
    let run = std::sync::Arc::new(common::five_metre_run());
    // Connected: the whole run streams and `end` flushes.
    let server = Server::start(cli);
    let url = server.url.clone();
    let r = run.clone();
    bounded(move || {
        let opts =
            RerunOptions { connect_timeout: Duration::from_secs(30), ..RerunOptions::default() };
        let mut sink = RerunSink::connect(Some(&url), opts).unwrap();
        assert_eq!(sink.target(), url);
        r.replay_into(&mut sink).unwrap();
    });
    // The server goes away mid-run: the replay stops with an error
    // instead of blocking.
    let mut server = server;
    let url = server.url.clone();
    let opts = RerunOptions {
        connect_timeout: Duration::from_secs(30),
        flush_timeout: Duration::from_secs(5),
        block_frames: 10,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::connect(Some(&url), opts).unwrap();
    server.kill();
    let r = run.clone();
    let result = bounded(move || {
        let result = r.replay_into(&mut sink);
        drop(sink);
        result
    });
    let e = result.expect_err("replay into a dead viewer succeeded");
    assert!(e.to_string().contains("rerun"), "{e}");
    eprintln!("dead viewer: {e}");
}
