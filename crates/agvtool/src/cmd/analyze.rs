//! `agvtool analyze`: the chapter-7 design figures of a set of control
//! constants (`agv_guidance::analysis::design`) — poles, damping, rise
//! time and overshoot of the continuous, rate-limited and sampled loops,
//! the curve offset with and without κ_seg, the stall-free step — and
//! Tables 7.1 and 7.2 with the thesis' printed values beside ours.

use std::path::PathBuf;

use agv_guidance::analysis::design::{
    Compared, DesignFigures, DesignInput, Figure, Pole, Response, figures, table_7_1, table_7_2,
};
use agv_guidance::control::scheduled_gains;
use agv_types::VehicleConfig;
use agv_types::config::CurvatureLimiter;
use anyhow::Result;
use clap::Args;
use serde::Serialize;

use crate::exit::{ArgError, Outcome};
use crate::io::write_atomic;
use crate::load;

const EXAMPLES: &str = "\
Examples:
  agvtool analyze                               (the configuration's gains at 0.2 m/s)
  agvtool analyze --k-l 0.2 --k-pd 0.823        (the thesis' final design, §7.6)
  agvtool analyze --speed 0.1 --radius 2.0
  agvtool analyze --tables                      (Tables 7.1 and 7.2: printed and ours)
  agvtool analyze --tables --json design.json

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

pub fn run(args: AnalyzeArgs) -> Result<Outcome> {
    let design = figures(&input(&args)?);
    let mut text = design_text(&design);
    if args.tables {
        text.push_str(&tables_text());
    }
    let report = AnalyzeReport {
        design,
        table_7_1: args.tables.then(table_7_1),
        table_7_2: args.tables.then(table_7_2),
    };
    match &args.json {
        Some(path) if path.as_os_str() == "-" => {
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Some(path) => {
            print!("{text}");
            let mut json = serde_json::to_vec_pretty(&report)?;
            json.push(b'\n');
            write_atomic(path, &json)?;
        }
        None => print!("{text}"),
    }
    Ok(Outcome::Ok)
}
