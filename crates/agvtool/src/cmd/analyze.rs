//! `agvtool analyze`: the chapter-7 design figures of a set of control
//! constants (`agv_guidance::analysis::design`) — poles, damping, rise
//! time and overshoot of the continuous, rate-limited and sampled loops,
//! the curve offset with and without κ_seg, the stall-free step — and
//! Tables 7.1 and 7.2 with the thesis' printed values beside ours.

use std::path::{Path, PathBuf};

use agv_fs::AtomicDir;
use agv_guidance::analysis::design::{responses, root_locus_z};
use agv_guidance::analysis::steady_curve_offset_m;
use agv_plot::plotters::prelude::*;
use agv_plot::{SANS, colour};

use agv_guidance::analysis::design::{
    Compared, DesignFigures, DesignInput, Figure, Pole, Response, figures, table_7_1, table_7_2,
};
use agv_guidance::control::scheduled_gains;
use agv_types::VehicleConfig;
use agv_types::config::CurvatureLimiter;
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;

use crate::exit::{ArgError, Outcome};
use crate::io::write_json;
use crate::load;
use crate::plots::{legend, plot};

const EXAMPLES: &str = "\
Examples:
  agvtool analyze                               (the default configuration at 0.2 m/s:
                                                 the thesis' final design, §7.6,
                                                 k_p 4, k_pd 0.823, k_l 0.2)
  agvtool analyze --config vehicle.toml --k-l 0.1
  agvtool analyze --speed 0.1 --radius 2.0
  agvtool analyze --tables                      (Tables 7.1 and 7.2: printed and ours)
  agvtool analyze --tables --json design.json
  agvtool analyze --plot design/                (step, locus, curve offset PNGs)

Exit codes: 0 success, 1 unwritable output, 2 usage, 3 invalid constants
or configuration.";

#[derive(Debug, Args)]
#[command(after_help = EXAMPLES)]
pub struct AnalyzeArgs {
    /// Vehicle configuration (TOML) whose gain schedule, limiter and
    /// control interval are analysed; the thesis defaults otherwise.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Base speed V (m/s) at which the gain schedule is read.
    #[arg(long, value_name = "M_PER_S", default_value_t = 0.2)]
    pub speed: f64,
    /// Override k_p (curvature per radian of heading error, 1/m).
    #[arg(long = "k-p", value_name = "K_P")]
    pub k_p: Option<f64>,
    /// Override k_pd (radians of demand heading per metre of error).
    #[arg(long = "k-pd", value_name = "K_PD")]
    pub k_pd: Option<f64>,
    /// Linear limiter k_l of eq. 7.39 in (0, 1]; overrides the
    /// configuration's limiter.
    #[arg(long = "k-l", value_name = "K_L")]
    pub k_l: Option<f64>,
    /// Curve radius for the steady-state offset (m; positive = right turn).
    #[arg(long, value_name = "METRES", default_value_t = 1.0)]
    pub radius: f64,
    /// Also print Tables 7.1 and 7.2, printed values beside ours.
    #[arg(long)]
    pub tables: bool,
    /// Write the figures (and tables) as JSON to FILE (`-` for stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write PNG plots to DIR (replaced atomically): the step-disturbance
    /// response of the continuous and the sampled loop (`step.png`), the
    /// sampled loop's root locus over k_pd (`locus.png`) and the steady
    /// curve offset against radius (`curve_offset.png`).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct AnalyzeReport {
    design: DesignFigures,
    #[serde(skip_serializing_if = "Option::is_none")]
    table_7_1: Option<Vec<agv_guidance::analysis::design::Table71Row>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    table_7_2: Option<Vec<agv_guidance::analysis::design::Table72Row>>,
}

fn input(args: &AnalyzeArgs) -> Result<DesignInput> {
    let config = match &args.config {
        Some(path) => load::vehicle(path)?,
        None => VehicleConfig::default(),
    };
    if !(args.speed.is_finite() && args.speed > 0.0) {
        anyhow::bail!(ArgError::Speed(args.speed));
    }
    let (k_p, k_pd) = scheduled_gains(&config.control.gains, args.speed);
    let k_l = args.k_l.or(match config.control.limiter {
        CurvatureLimiter::Linear { k_l } | CurvatureLimiter::LinearDemandHeading { k_l } => {
            Some(k_l)
        }
        _ => None,
    });
    Ok(DesignInput {
        k_p: args.k_p.unwrap_or(k_p),
        k_pd: args.k_pd.unwrap_or(k_pd),
        k_l,
        speed_m_s: args.speed,
        sample_time_s: config.timing.control_interval_s,
        curve_radius_m: args.radius,
        stall_curvature_change_per_m: 0.8,
    })
}

fn show<T>(f: &Figure<T>, fmt: impl Fn(&T) -> String) -> String {
    match f {
        Figure::Value(v) => fmt(v),
        Figure::Unavailable { unavailable } => format!("n/a ({unavailable})"),
    }
}

fn poles(p: &[Pole]) -> String {
    let one = |p: &Pole| {
        if p.im.abs() < 5e-5 { format!("{:.4}", p.re) } else { format!("{:.4}{:+.4}j", p.re, p.im) }
    };
    p.iter().map(one).collect::<Vec<_>>().join(", ")
}

fn response(r: &Response) -> String {
    // Below half a unit of the printed 0.1 %, no overshoot to speak of.
    if r.overshoot_fraction >= 0.0005 {
        format!(
            "t_r {:.2} s, overshoot {:.1} % at {:.2} s",
            r.rise_time_95_s,
            100.0 * r.overshoot_fraction,
            r.overshoot_time_s
        )
    } else {
        format!("t_r {:.2} s, no overshoot", r.rise_time_95_s)
    }
}

fn design_text(d: &DesignFigures) -> String {
    let i = &d.input;
    let mut out = format!(
        "k_p {} /m, k_pd {} rad/m, {}, V {} m/s, T_s {} s\n",
        i.k_p,
        i.k_pd,
        i.k_l.map_or("no limiter".to_string(), |k| format!("k_l {k}")),
        i.speed_m_s,
        i.sample_time_s
    );
    let line = |out: &mut String, name: &str, value: String| {
        out.push_str(&format!("  {name:<38} {value}\n"));
    };
    line(&mut out, "continuous poles (1/s, eq. 7.11)", show(&d.continuous_poles, |p| poles(p)));
    line(&mut out, "damping (eq. 7.15)", show(&d.damping, |s| s.to_string()));
    line(
        &mut out,
        "ω_n, ξ",
        format!(
            "{} rad/s, {}",
            show(&d.natural_frequency_rad_s, |v| format!("{v:.4}")),
            show(&d.damping_factor, |v| format!("{v:.4}"))
        ),
    );
    line(&mut out, "step response, basic loop", show(&d.continuous_response, response));
    line(
        &mut out,
        "critical k_pd, basic loop (k_p/4)",
        format!("{:.4}", d.critical_k_pd_continuous),
    );
    if let Some(g) = &d.critical_k_pd_limited {
        line(&mut out, "critical k_pd, limited (eq. 7.43)", show(g, |v| format!("{v:.4}")));
    }
    if let Some(r) = &d.limited_response {
        line(&mut out, "step response, limited loop (§7.6)", show(r, response));
    }
    line(&mut out, "sampled poles in z (eqs. 7.44–7.54)", show(&d.discrete_poles, |p| poles(p)));
    line(
        &mut out,
        "critical k_pd, w-plane (Table 7.2)",
        show(&d.critical_k_pd_w_plane, |v| format!("{v:.4}")),
    );
    line(
        &mut out,
        &format!("curve offset at r = {} m (eq. 7.31)", i.curve_radius_m),
        show(&d.curve_offset_without_feedforward_m, |v| format!("{:+.4} m", v)),
    );
    line(
        &mut out,
        "  with κ_seg fed forward (eq. 7.34)",
        show(&d.curve_offset_with_feedforward_m, |v| format!("{:+.4} m", v)),
    );
    line(
        &mut out,
        "stall-free error step (Table 7.1)",
        show(&d.stall_free_step_m, |v| format!("{v:.3} m")),
    );
    out
}

fn compared(c: &Compared, digits: usize) -> String {
    let ours = show(&c.ours, |v| format!("{v:.digits$}"));
    let diff = c.difference().map_or(String::new(), |d| format!(" ({d:+.digits$})"));
    format!("{:.digits$} | {ours}{diff}", c.printed)
}

fn tables_text() -> String {
    let k_l = |k: Option<f64>| k.map_or("-".to_string(), |k| format!("{k}"));
    let mut out = String::from(
        "\nTable 7.1 (k_p V = 0.8, V = 0.2 m/s): printed | ours (ours − printed)\n  \
         k_l  | k_pd                    | t_r (s)                  | 0.8/(k_p k_pd k_l) (m)\n",
    );
    for r in table_7_1() {
        out.push_str(&format!(
            "  {:<4} | {:<23} | {:<24} | {}\n",
            k_l(r.k_l),
            compared(&r.k_pd, 3),
            compared(&r.rise_time_s, 2),
            compared(&r.stall_free_step_m, 3)
        ));
    }
    out.push_str(
        "\nTable 7.2 (V = 0.2 m/s, T_s = 0.1 s): printed | ours (ours − printed)\n  \
         k_l  | k_p  | k_pd s-plane            | k_pd w-plane\n",
    );
    for r in table_7_2() {
        out.push_str(&format!(
            "  {:<4} | {:<4} | {:<23} | {}\n",
            k_l(r.k_l),
            r.k_p,
            compared(&r.k_pd_s_plane, 3),
            compared(&r.k_pd_w_plane, 3)
        ));
    }
    out.push_str(
        "  (differences beyond the printed precision are explained in \
         crates/agv_guidance/tests/analysis_tables.rs)\n",
    );
    out
}

/// Step-disturbance responses over 40 s (three rise times of the basic
/// loop at the thesis' constants).
const RESPONSE_S: f64 = 40.0;

fn step_plot(input: &DesignInput, path: &Path) -> Result<()> {
    let err = plot("step.png");
    let r = responses(input, RESPONSE_S).context("step.png")?;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let lo = r.continuous.iter().chain(&r.sampled).map(|s| s.remaining).fold(0.0, f64::min);
    let mut chart = ChartBuilder::on(&root)
        .caption("Step disturbance: fraction of a correction remaining (§7.1)", (SANS, 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..RESPONSE_S, (lo - 0.05)..1.05)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("time after the step (s)")
        .y_desc("remaining")
        .label_style((SANS, 12))
        .draw()
        .map_err(&err)?;
    let series = [
        ("continuous basic loop (eqs. 7.16–7.21)", &r.continuous, 0),
        (
            if input.k_l.is_some() {
                "sampled loop with the limiter (eqs. 7.44–7.54)"
            } else {
                "sampled loop (eqs. 7.44–7.47)"
            },
            &r.sampled,
            1,
        ),
    ];
    for (label, samples, k) in series {
        let c = colour(k);
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| (s.t_s, s.remaining)),
                c.stroke_width(2),
            ))
            .map_err(&err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    let five = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new([(0.0, 0.05), (RESPONSE_S, 0.05)], five))
        .map_err(&err)?
        .label("5 % (rise time, eq. 7.19)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], five));
    legend!(chart, SeriesLabelPosition::UpperRight, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn locus_plot(input: &DesignInput, path: &Path) -> Result<()> {
    let err = plot("locus.png");
    let gains: Vec<f64> = (1..=300).map(|i| i as f64 * 0.01 * input.k_pd.abs().max(0.1)).collect();
    let locus = root_locus_z(input, &gains).context("locus.png")?;
    let chosen = root_locus_z(input, &[input.k_pd]).context("locus.png")?;
    let root = BitMapBackend::new(path, (700, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Sampled loop: closed-loop poles in z over k_pd (0 to 3×)", (SANS, 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.6..1.05, -0.225..0.225)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("Re z")
        .y_desc("Im z")
        .label_style((SANS, 12))
        .draw()
        .map_err(&err)?;
    let circle = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(
            (0..=200).map(|i| {
                let a = -0.25 + 0.5 * i as f64 / 200.0;
                (a.cos(), a.sin())
            }),
            circle,
        ))
        .map_err(&err)?
        .label("unit circle (stability limit)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], circle));
    let c = colour(0);
    chart
        .draw_series(
            locus.iter().flat_map(|(_, poles)| {
                poles.iter().map(|p| Circle::new((p.re, p.im), 1, c.filled()))
            }),
        )
        .map_err(&err)?
        .label("poles for k_pd from 0 to 3× the given")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
    let red = colour(1);
    chart
        .draw_series(chosen.iter().flat_map(|(_, poles)| {
            poles.iter().map(|p| Cross::new((p.re, p.im), 6, red.stroke_width(2)))
        }))
        .map_err(&err)?
        .label(format!("k_pd = {}", input.k_pd))
        .legend(move |(x, y)| Cross::new((x + 10, y), 5, red.stroke_width(2)));
    legend!(chart, SeriesLabelPosition::UpperLeft, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn curve_offset_plot(input: &DesignInput, path: &Path) -> Result<()> {
    let err = plot("curve_offset.png");
    let points: Vec<(f64, f64)> = (10..=100)
        .map(|i| i as f64 * 0.05)
        .filter_map(|r| {
            steady_curve_offset_m(r, input.k_p, input.k_pd, 0.0).ok().map(|y| (r, 100.0 * y))
        })
        .collect();
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let lo = points.iter().map(|p| p.1).fold(0.0, f64::min) * 1.1 - 1.0;
    let hi = points.iter().map(|p| p.1).fold(0.0, f64::max) * 1.1 + 1.0;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Steady offset on a right curve without κ_seg (eq. 7.31); with it, 0 (eq. 7.34)",
            (SANS, 16),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.5..5.0, lo..hi)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("curve radius (m)")
        .y_desc("y_ss (cm)")
        .label_style((SANS, 12))
        .draw()
        .map_err(&err)?;
    chart.draw_series(LineSeries::new(points, colour(0).stroke_width(2))).map_err(&err)?;
    root.present().map_err(&err)?;
    Ok(())
}

/// Write the three plots into `dir`, replacing it atomically.
fn write_plots(input: &DesignInput, dir: &Path) -> Result<()> {
    agv_plot::register_font()?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let set = AtomicDir::create(dir)?;
    let tmp = set.path();
    step_plot(input, &tmp.join("step.png"))?;
    locus_plot(input, &tmp.join("locus.png"))?;
    curve_offset_plot(input, &tmp.join("curve_offset.png"))?;
    for png in ["step.png", "locus.png", "curve_offset.png"] {
        std::fs::File::open(tmp.join(png))?.sync_all()?;
    }
    set.commit()?;
    Ok(())
}

pub fn run(args: AnalyzeArgs) -> Result<Outcome> {
    let design_input = input(&args)?;
    if let Some(dir) = &args.plot {
        write_plots(&design_input, dir)
            .with_context(|| format!("writing the plots to {}", dir.display()))?;
    }
    let design = figures(&design_input);
    let mut text = design_text(&design);
    if args.tables {
        text.push_str(&tables_text());
    }
    let report = AnalyzeReport {
        design,
        table_7_1: args.tables.then(table_7_1),
        table_7_2: args.tables.then(table_7_2),
    };
    // With `--json -` stdout carries the JSON alone.
    if args.json.as_ref().is_none_or(|p| p.as_os_str() != "-") {
        print!("{text}");
    }
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    Ok(Outcome::Ok)
}
