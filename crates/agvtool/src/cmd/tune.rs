//! `agvtool tune`: odometric calibration from logs (issue 11). Reads the
//! logs (encoder counts, the core's odometric estimate, and the
//! simulator's ground truth `/sim/truth` where present), runs
//! `agv_tune` and writes a vehicle-configuration patch — the
//! `[geometry]` keys `diameter_ratio`, `wheelbase_scale` and (when
//! estimated) `metres_per_count` — that `replay --patch`, `simulate
//! --patch` and `validate --variant NAME:@FILE` load through the `--set`
//! path. Written atomically, and only when the estimate is valid: a log
//! set that cannot determine a parameter is refused (exit 3) naming what
//! is missing, and no file is written.

use std::path::PathBuf;

use agv_guidance::odometry::counts_delta;
use agv_replay::LogInput;
use agv_tune::truth::{CountedPose, TruthOptions, TruthRun};
use agv_tune::umbmark::SquareRun;
use agv_tune::{OdometricEstimate, TuneError};
use agv_types::VehicleConfig;
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;

use crate::cmd::tune_bands::{BandTuning, BandTuningError, summary_text, tune_bands};
use crate::cmd::validate::{expand, load_all};
use crate::exit::Outcome;
use crate::io::{write_atomic, write_json};
use agv_validate::band_tuning::DEFAULT_EPSILONS;
use rayon::prelude::*;

const EXAMPLES: &str = "\
Examples:
  agvtool simulate data/scenarios/umbmark-cw.toml --seeds 1..5 -o runs/
  agvtool simulate data/scenarios/umbmark-ccw.toml --seeds 1..5 -o runs/
  agvtool tune runs/ -o tuned.toml                 (against ground truth)
  agvtool tune runs/ -o tuned.toml --umbmark       (Borenstein & Feng's UMBmark)
  agvtool tune straight/ -o tuned.toml --hold-wheelbase  (straight runs: k and E_d, E_b held)
  agvtool tune one.mcap -o tuned.toml --wheel-noise 1.4e-4  (the noise of a larger calibration set)
  agvtool tune rig/ -o tuned.toml --fixes          (no truth: the corrections' headings)
  agvtool simulate data/scenarios/umbmark-cw.toml --seeds 1..5 --patch tuned.toml -o after/
  agvtool replay run.mcap --patch tuned.toml
  agvtool validate runs/ --variant tuned:@tuned.toml
  agvtool tune runs/ -o tuned.toml --bands         (and α/β, on held-out runs)
  agvtool tune runs/ -o tuned.toml --report report/ (Markdown + PNG: drift, on-line estimate)

Exit codes: 0 written, 1 unreadable input or output, 2 usage, 3 the logs
cannot determine the parameters (no truth, straight lines only, too
little travel, different vehicles mixed) or the result is not a valid
configuration.";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub struct TuneArgs {
    /// Logs: MCAP files, directories (every *.mcap inside, sorted) or
    /// glob patterns; all of one vehicle.
    #[arg(required = true, value_name = "LOGS")]
    pub logs: Vec<String>,
    /// The vehicle-configuration patch to write (TOML).
    #[arg(short, long, value_name = "FILE.toml")]
    pub output: PathBuf,
    /// UMBmark: the logs are clockwise and anticlockwise squares driven
    /// on odometry; E_d and E_b from their return errors.
    #[arg(long, conflicts_with = "fixes")]
    pub umbmark: bool,
    /// From the position fixes alone (no ground truth needed: rig logs):
    /// each log is replayed with the core's on-line estimator of E_d and
    /// E_b (`[adaptation]`, batch form: no random walk, a wide prior) on
    /// the headings its lateral corrections measure; the logs' results
    /// are combined. E_b needs turns between two boards.
    #[arg(long)]
    pub fixes: bool,
    /// Against ground truth, hold E_b at the logs' `wheelbase_scale` and
    /// estimate `metres_per_count` and `diameter_ratio` alone: what
    /// straight runs determine (a route without turns needs no E_b).
    #[arg(long, conflicts_with_all = ["fixes", "umbmark"])]
    pub hold_wheelbase: bool,
    /// The UMBmark square's side (m), for the paper's formulas.
    #[arg(long, value_name = "METRES", default_value_t = 4.0)]
    pub side: f64,
    /// Least wheel travel of an estimation window (m).
    #[arg(long, value_name = "METRES", default_value_t = 1.0)]
    pub window: f64,
    /// Against ground truth, the wheels' random travel noise (σ of each
    /// wheel's ground travel per √metre, a random walk) that the
    /// intervals rest on, instead of estimating it from these logs: one
    /// run hardly determines it, so take the value `tune` reports for a
    /// larger calibration set of the same vehicle and floor (the travel
    /// both wheels share is still estimated from these logs).
    #[arg(long, value_name = "M_PER_SQRT_M", value_parser = parse_wheel_noise,
          conflicts_with_all = ["fixes", "umbmark"])]
    pub wheel_noise: Option<f64>,
    /// Also write the estimates as JSON to FILE (`-` for stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also tune the band constants α = 1+ε, β = 1−ε (§4.4.2, §9.3): the
    /// smallest ε whose bands, with the calibrated geometry, hold the
    /// truth at --band-target on every other log (the fit runs), quoted
    /// on the others (held out); both band rules are reported, the patch
    /// takes the logs' own rule.
    #[arg(long)]
    pub bands: bool,
    /// The share of frames and of stretches between notch fixes with the
    /// truth inside the bands that --bands requires.
    #[arg(long, value_name = "RATE", default_value_t = 0.99, requires = "bands")]
    pub band_target: f64,
    /// Also write a report to DIR (Markdown + PNG, replaced atomically):
    /// the drift against truth before and after the patch, the on-line
    /// estimate's convergence beside the batch values, the estimates.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

/// The JSON output.
#[derive(Debug, Serialize)]
struct TuneReport<'a> {
    logs: Vec<&'a str>,
    method: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<&'a OdometricEstimate>,
    #[serde(skip_serializing_if = "Option::is_none")]
    umbmark: Option<&'a agv_tune::umbmark::Umbmark>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fixes: Option<&'a agv_tune::fixes::FixEstimate>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bands: Option<&'a BandTuning>,
    /// The patch's keys and values, as written.
    patch: Vec<(String, f64)>,
}

/// Cumulative counts and truth at the frames that have both.
fn truth_run(input: &LogInput) -> Result<TruthRun> {
    let bits = input.config.geometry.counter_bits;
    let mut samples = Vec::new();
    let (mut left, mut right) = (0i64, 0i64);
    let mut prev = None;
    for f in &input.frames {
        if let Some(p) = prev {
            let (n1, n2) = counts_delta(&p, &f.encoders, bits)
                .with_context(|| format!("{}: encoders at {} ns", input.source, f.stamp_ns))?;
            left += i64::from(n1);
            right += i64::from(n2);
        }
        prev = Some(f.encoders);
        if let Some(t) = input.truth.get(&f.stamp_ns) {
            samples.push(CountedPose {
                stamp_ns: f.stamp_ns,
                left_counts: left,
                right_counts: right,
                true_pose: t.pose,
            });
        }
    }
    if samples.len() < 2 {
        return Err(TuneError::NoTruth {
            source_name: input.source.clone(),
            detail: "the log carries no /sim/truth (use --fixes to estimate from the position \
                     fixes alone)"
                .into(),
        }
        .into());
    }
    Ok(TruthRun { source: input.source.clone(), geometry: input.config.geometry.clone(), samples })
}

/// The core's odometric path and the truth at its first and last frame.
fn square_run(input: &LogInput) -> Result<SquareRun> {
    let paired: Vec<_> = input
        .states
        .iter()
        .filter_map(|(stamp, s)| input.truth.get(stamp).map(|t| (s.pose, t.pose)))
        .collect();
    let (Some(first), Some(last)) = (paired.first(), paired.last()) else {
        return Err(TuneError::NoTruth {
            source_name: input.source.clone(),
            detail: "UMBmark needs the true end position (/sim/truth)".into(),
        }
        .into());
    };
    Ok(SquareRun {
        source: input.source.clone(),
        odometric_path: paired.iter().map(|p| p.0).collect(),
        true_start: first.1,
        true_end: last.1,
    })
}

/// `--wheel-noise`: a finite σ ≥ 0.
fn parse_wheel_noise(text: &str) -> std::result::Result<f64, String> {
    let v: f64 = text.parse().map_err(|e| format!("{text:?} is not a number: {e}"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{text}: the wheel noise is a finite σ ≥ 0 (m per √m)"))
    }
}

/// The wheel-noise line of the summary, and a warning when the intervals
/// rest on a noise the logs hardly determine or contradict.
fn wheel_noise_text(e: &OdometricEstimate, logs: usize) -> String {
    let n = &e.wheel_noise;
    let mm = |v: f64| format!("{:.3}", v * 1e3);
    let [lo, hi] = n.interval_m_per_sqrt_m;
    let source = if n.given {
        format!("given; the {logs} log(s) alone allow 95 % [{}, {}]", mm(lo), mm(hi))
    } else {
        format!("restricted likelihood over {logs} log(s); 95 % [{}, {}]", mm(lo), mm(hi))
    };
    let mut out = format!(
        "  wheel noise      {} mm/√m per wheel ({source}); common to both wheels {} mm/√m; χ²/dof of the fits {:.2} (heading), {:.2} (translation)",
        mm(n.sd_m_per_sqrt_m),
        mm(n.common_sd_m_per_sqrt_m),
        e.heading_chi2_per_dof,
        e.translation_chi2_per_dof
    );
    if e.given_noise_contradicted() {
        out.push_str(
            "\n  warning: the given --wheel-noise lies outside what these logs allow: the \
             intervals rest on a noise the logs contradict",
        );
    } else if !n.given && (lo == 0.0 || hi > 3.0 * lo) {
        out.push_str(
            "\n  warning: these logs hardly determine the wheel noise (its interval reaches 0 or \
             spans more than 3×), and the intervals rest on it: tune more logs together, or pass \
             --wheel-noise from a larger calibration set of this vehicle (one run alone covers \
             the truth less often than stated)",
        );
    }
    out
}

fn interval(e: &agv_tune::Estimate) -> String {
    format!("{:.7}  ± {:.2e}  95 % [{:.7}, {:.7}]", e.value, e.sd, e.lo, e.hi)
}

/// The batch form of the on-line estimator: no random walk, a prior
/// wide enough not to matter, a clamp wide enough not to bind.
const FIXES_PRIOR_SIGMA: f64 = 0.05;

/// Replay each log with the on-line estimator and combine (`--fixes`).
fn tune_from_fixes(inputs: &[LogInput]) -> Result<agv_tune::fixes::FixEstimate> {
    let sets = vec![
        "adaptation.enabled=true".to_string(),
        "adaptation.walk_per_sqrt_m=0.0".to_string(),
        format!("adaptation.prior_sigma={FIXES_PRIOR_SIGMA}"),
        "adaptation.max_change=0.1".to_string(),
    ];
    let overrides = agv_replay::Overrides { set: sets, ..Default::default() };
    let runs: Vec<agv_tune::fixes::FixRun> = inputs
        .par_iter()
        .map(|input| {
            let summary = agv_replay::replay(
                input,
                &overrides,
                agv_replay::Window::default(),
                &mut [],
                &mut |_, _| {},
            )
            .with_context(|| format!("{}: replaying with the on-line estimator", input.source))?;
            let g = &input.config.geometry;
            Ok(agv_tune::fixes::FixRun {
                state: summary.final_adaptation.unwrap_or_default(),
                base: [g.diameter_ratio, g.wheelbase_scale],
                prior_sigma: FIXES_PRIOR_SIGMA,
            })
        })
        .collect::<Result<_>>()?;
    Ok(agv_tune::fixes::from_fixes(&runs, 0.95)?)
}

pub fn run(args: TuneArgs) -> Result<Outcome> {
    let files = expand(&args.logs)?;
    let inputs = load_all(&files)?;
    let base: &VehicleConfig = &inputs[0].config;
    let names: Vec<&str> = inputs.iter().map(|i| i.source.as_str()).collect();
    let mut fixes = None;
    let (patch, truth, umbmark) = if args.fixes {
        let f = tune_from_fixes(&inputs)?;
        println!(
            "odometric calibration from the position fixes of {} log(s) (no truth): {} estimator updates",
            f.logs, f.updates
        );
        println!(
            "  diameter_ratio   {}   (logs: {})",
            interval(&f.diameter_ratio),
            base.geometry.diameter_ratio
        );
        let mut patch = vec![("geometry.diameter_ratio".to_string(), f.diameter_ratio.value)];
        match (&f.wheelbase_scale, &f.wheelbase_note) {
            (Some(b), _) => {
                println!(
                    "  wheelbase_scale  {}   (logs: {})",
                    interval(b),
                    base.geometry.wheelbase_scale
                );
                patch.push(("geometry.wheelbase_scale".to_string(), b.value));
            }
            (None, Some(note)) => println!("  wheelbase_scale  not estimated: {note}"),
            (None, None) => {}
        }
        fixes = Some(f);
        (patch, None, None)
    } else if args.umbmark {
        let runs: Vec<TruthRun> = inputs.iter().map(truth_run).collect::<Result<_>>()?;
        let geometry = agv_tune::truth::common_geometry(&runs)?;
        let squares: Vec<SquareRun> = inputs.iter().map(square_run).collect::<Result<_>>()?;
        let u = agv_tune::umbmark::estimate(&squares, &geometry, args.side)?;
        println!(
            "UMBmark (Borenstein & Feng 1996) from {} clockwise and {} anticlockwise square(s):",
            u.clockwise.runs, u.anticlockwise.runs
        );
        for (name, c) in [("clockwise", &u.clockwise), ("anticlockwise", &u.anticlockwise)] {
            println!(
                "  {name:<13} centre of gravity x {:+.4} m, y {:+.4} m, r {:.4} m",
                c.x_m, c.y_m, c.r_m
            );
        }
        println!("  E_max,syst {:.4} m", u.e_max_syst_m);
        println!(
            "  paper's formulas (on-the-spot corners, side {} m): α {:+.4}°, β {:+.4}°, E_d {:.6}, E_b {:.6}",
            args.side,
            u.paper.alpha_rad.to_degrees(),
            u.paper.beta_rad.to_degrees(),
            u.paper.diameter_ratio,
            u.paper.wheelbase_scale
        );
        println!(
            "  path integrals (the logs' curved corners): diameter_ratio {:.6} (was {}), wheelbase_scale {:.6} (was {})",
            u.diameter_ratio, geometry.diameter_ratio, u.wheelbase_scale, geometry.wheelbase_scale
        );
        let patch = vec![
            ("geometry.diameter_ratio".to_string(), u.diameter_ratio),
            ("geometry.wheelbase_scale".to_string(), u.wheelbase_scale),
        ];
        (patch, None, Some(u))
    } else {
        let runs: Vec<TruthRun> = inputs.iter().map(truth_run).collect::<Result<_>>()?;
        let geometry = agv_tune::truth::common_geometry(&runs)?;
        let options = TruthOptions {
            window_travel_m: args.window,
            hold_wheelbase: args.hold_wheelbase,
            wheel_noise_m_per_sqrt_m: args.wheel_noise,
            ..TruthOptions::default()
        };
        let e = agv_tune::truth::estimate(&runs, &options)?;
        println!(
            "odometric calibration against ground truth (Antonelli et al. 2005) from {} log(s): {} heading and {} translation windows, {:.1} m, {:.0}° turned",
            inputs.len(),
            e.heading_windows,
            e.translation_windows,
            e.travel_m,
            e.turned_rad.to_degrees()
        );
        println!(
            "  metres_per_count {}   (logs: {})",
            interval(&e.metres_per_count),
            geometry.metres_per_count
        );
        println!(
            "  diameter_ratio   {}   (logs: {})",
            interval(&e.diameter_ratio),
            geometry.diameter_ratio
        );
        let mut patch = vec![
            ("geometry.metres_per_count".to_string(), e.metres_per_count.value),
            ("geometry.diameter_ratio".to_string(), e.diameter_ratio.value),
        ];
        if e.wheelbase_held {
            println!(
                "  wheelbase_scale  held at the logs' {} (--hold-wheelbase; not in the patch)",
                geometry.wheelbase_scale
            );
        } else {
            println!(
                "  wheelbase_scale  {}   (logs: {}; effective wheelbase {:.5} m)",
                interval(&e.wheelbase_scale),
                geometry.wheelbase_scale,
                e.effective_wheelbase_m.value
            );
            patch.push(("geometry.wheelbase_scale".to_string(), e.wheelbase_scale.value));
        }
        println!("{}", wheel_noise_text(&e, inputs.len()));
        (patch, Some(e), None)
    };

    // The band constants, replayed with the calibrated geometry.
    let geometry_sets: Vec<String> = patch.iter().map(|(k, v)| format!("{k}={v:?}")).collect();
    let bands = if args.bands {
        let t = tune_bands(&inputs, &geometry_sets, &DEFAULT_EPSILONS, args.band_target)?;
        print!("{}", summary_text(&t));
        let rule = base.bands.rule;
        let own = t.rules.iter().find(|r| r.rule == rule).and_then(|r| r.chosen);
        let Some(chosen) = own else {
            return Err(BandTuningError::NotReached { target: args.band_target }.into());
        };
        Some((t, chosen.candidate))
    } else {
        None
    };
    let mut patch = patch;
    if let Some((_, c)) = &bands {
        patch.push(("bands.alpha".to_string(), c.alpha()));
        patch.push(("bands.beta".to_string(), c.beta()));
    }

    // The patch must give a valid configuration of this vehicle.
    let sets: Vec<String> = patch.iter().map(|(k, v)| format!("{k}={v:?}")).collect();
    agv_replay::apply_set(base, &sets).context("the tuned values")?;
    let method = if args.fixes {
        "fixes"
    } else if args.umbmark {
        "umbmark"
    } else {
        "truth"
    };
    let mut text = format!(
        "# agvtool tune ({method}) from {} log(s): a vehicle-configuration patch\n\
         # (replay --patch, simulate --patch, validate --variant NAME:@FILE).\n",
        inputs.len()
    );
    let mut section = "";
    for (key, value) in &patch {
        let (table, name) = key.split_once('.').unwrap_or(("", key));
        if table != section {
            text.push_str(&format!("[{table}]\n"));
            section = table;
        }
        text.push_str(&format!("{name} = {value:?}\n"));
    }
    write_atomic(&args.output, text.as_bytes())?;
    println!("wrote {}", args.output.display());
    let report = TuneReport {
        logs: names,
        method,
        truth: truth.as_ref(),
        umbmark: umbmark.as_ref(),
        fixes: fixes.as_ref(),
        bands: bands.as_ref().map(|b| &b.0),
        patch: patch.clone(),
    };
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if let Some(dir) = &args.report {
        crate::cmd::tune_report::write(dir, &inputs, &patch, &serde_json::to_value(&report)?)
            .with_context(|| format!("writing the report to {}", dir.display()))?;
        println!("wrote the report to {}", dir.display());
    }
    Ok(Outcome::Ok)
}
