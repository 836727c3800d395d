//! `agvtool tune --report DIR`: the calibration as Markdown with PNG
//! plots, written atomically (a directory swap, `agv_fs::AtomicDir`).
//!
//! Every log is replayed three times (on all cores): with its own
//! configuration, with the tuned patch, and with the core's on-line
//! estimator (`adaptation.enabled`):
//! * `drift.png` — the estimate's distance from the truth against time,
//!   before and after the patch (logs with truth);
//! * `online.png` — the on-line E_d and E_b against time with their ±2σ,
//!   beside the batch values of the patch;
//! * `report.md` — the estimates and the patch, the final drift before
//!   and after per log, and the plots.
//!
//! Invariant: the same logs and patch give the same bytes (no clock,
//! fixed sizes, the embedded font).

use std::io::Write as _;
use std::path::Path;

use agv_fs::AtomicDir;
use agv_plot::plotters::prelude::*;
use agv_plot::{SANS, colour};
use agv_replay::{FrameRecord, LogInput, Overrides, Scene, Sink, SinkError, Summary, Window};
use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::plots::{legend, plot};

/// What one replay of a log traced.
#[derive(Debug, Clone, Default)]
struct Trace {
    /// (time s, |estimate − truth| m) at frames with truth.
    drift: Vec<(f64, f64)>,
    /// (time s, E_d, σ, E_b, σ) while the core adapts.
    online: Vec<(f64, f64, f64, f64, f64)>,
}

impl Sink for Trace {
    fn begin(&mut self, _: &Scene<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn frame(&mut self, r: &FrameRecord<'_>) -> Result<(), SinkError> {
        let t = r.frame.stamp_ns as f64 * 1e-9;
        let p = r.output.state.pose;
        if let Some(truth) = r.truth {
            self.drift.push((t, (p.x_m - truth.pose.x_m).hypot(p.y_m - truth.pose.y_m)));
        }
        if let Some(a) = r.output.state.adaptation {
            self.online.push((
                t,
                a.diameter_ratio,
                a.diameter_ratio_sigma,
                a.wheelbase_scale,
                a.wheelbase_scale_sigma,
            ));
        }
        Ok(())
    }

    fn end(&mut self, _: &Summary) -> Result<(), SinkError> {
        Ok(())
    }
}

/// The three replays of one log.
#[derive(Debug, Clone)]
struct Traced {
    source: String,
    before: Trace,
    after: Trace,
    online: Trace,
}

fn traced(input: &LogInput, patch: &[String]) -> Result<Traced> {
    let run = |set: Vec<String>| -> Result<Trace> {
        let mut trace = Trace::default();
        let overrides = Overrides { set, ..Overrides::default() };
        agv_replay::replay(input, &overrides, Window::default(), &mut [&mut trace], &mut |_, _| {})
            .with_context(|| format!("{}: replaying for the report", input.source))?;
        Ok(trace)
    };
    Ok(Traced {
        source: input.source.clone(),
        before: run(Vec::new())?,
        after: run(patch.to_vec())?,
        online: run(vec!["adaptation.enabled=true".to_string()])?,
    })
}

fn drift_plot(traces: &[Traced], path: &Path) -> Result<()> {
    let err = plot("drift.png");
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let all = traces.iter().flat_map(|t| t.before.drift.iter().chain(&t.after.drift));
    let t_max = all.clone().map(|p| p.0).fold(1e-3, f64::max);
    let e_max = all.map(|p| p.1 * 1000.0).fold(1.0, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(&root)
        .caption("estimate − truth distance, before and after the patch (mm)", (SANS, 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max)
        .map_err(&err)?;
    chart.configure_mesh().x_desc("time (s)").label_style((SANS, 12)).draw().map_err(&err)?;
    for (k, t) in traces.iter().enumerate() {
        for (trace, c, label) in [(&t.before, 1, "the logs' configuration"), (&t.after, 0, "tuned")]
        {
            let s = chart
                .draw_series(LineSeries::new(
                    trace.drift.iter().map(|p| (p.0, p.1 * 1000.0)),
                    colour(c).stroke_width(1),
                ))
                .map_err(&err)?;
            if k == 0 {
                s.label(label).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour(c).stroke_width(2))
                });
            }
        }
    }
    legend!(chart, SeriesLabelPosition::UpperLeft, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn online_plot(traces: &[Traced], batch: [Option<f64>; 2], path: &Path) -> Result<()> {
    let err = plot("online.png");
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let (upper, lower) = root.split_vertically(350);
    let t_max = traces.iter().flat_map(|t| &t.online.online).map(|p| p.0).fold(1e-3, f64::max);
    type Get = fn(&(f64, f64, f64, f64, f64)) -> (f64, f64);
    let panels: [(&_, &str, Get, Option<f64>); 2] = [
        (&upper, "E_d on line (±2σ) and the patch's batch value", |p| (p.1, p.2), batch[0]),
        (&lower, "E_b on line (±2σ) and the patch's batch value", |p| (p.3, p.4), batch[1]),
    ];
    for (area, title, get, value) in panels {
        let points: Vec<(f64, f64)> =
            traces.iter().flat_map(|t| &t.online.online).map(get).collect();
        let lo = points.iter().map(|p| p.0 - 2.0 * p.1).chain(value).fold(f64::INFINITY, f64::min);
        let hi =
            points.iter().map(|p| p.0 + 2.0 * p.1).chain(value).fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (0.99, 1.01) };
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(area)
            .caption(title, (SANS, 15))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(65)
            .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
            .map_err(&err)?;
        chart.configure_mesh().x_desc("time (s)").label_style((SANS, 12)).draw().map_err(&err)?;
        for (k, t) in traces.iter().enumerate() {
            let c = colour(k % 8);
            let series: Vec<(f64, f64, f64)> =
                t.online.online.iter().map(|p| (p.0, get(p).0, get(p).1)).collect();
            chart
                .draw_series(LineSeries::new(series.iter().map(|s| (s.0, s.1)), c.stroke_width(2)))
                .map_err(&err)?;
            for sign in [2.0, -2.0] {
                chart
                    .draw_series(LineSeries::new(
                        series.iter().map(|s| (s.0, s.1 + sign * s.2)),
                        c.mix(0.35),
                    ))
                    .map_err(&err)?;
            }
        }
        if let Some(v) = value {
            chart
                .draw_series(LineSeries::new([(0.0, v), (t_max, v)], BLACK.stroke_width(2)))
                .map_err(&err)?
                .label("batch (the patch)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
            legend!(chart, SeriesLabelPosition::UpperRight, err);
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// Replay `inputs` before and after `patch` (`key`, value) and with the
/// on-line estimator, and write the report into `dir` (replaced whole).
/// `estimates` is the JSON of what `tune` computed.
pub fn write(
    dir: &Path,
    inputs: &[LogInput],
    patch: &[(String, f64)],
    estimates: &serde_json::Value,
) -> Result<()> {
    agv_plot::register_font()?;
    let sets: Vec<String> = patch.iter().map(|(k, v)| format!("{k}={v:?}")).collect();
    let traces: Vec<Traced> = inputs.par_iter().map(|i| traced(i, &sets)).collect::<Result<_>>()?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let set = AtomicDir::create(dir)?;
    let tmp = set.path();
    let value = |key: &str| patch.iter().find(|(k, _)| k == key).map(|(_, v)| *v);
    drift_plot(&traces, &tmp.join("drift.png"))?;
    online_plot(
        &traces,
        [value("geometry.diameter_ratio"), value("geometry.wheelbase_scale")],
        &tmp.join("online.png"),
    )?;
    let mut md = String::new();
    md.push_str("# Odometric calibration\n\n");
    md.push_str(&format!(
        "{} log(s). The patch (`replay --patch`, `simulate --patch`):\n\n",
        inputs.len()
    ));
    md.push_str("| key | value |\n|---|---|\n");
    for (k, v) in patch {
        md.push_str(&format!("| `{k}` | {v:.7} |\n"));
    }
    md.push_str("\n## Drift before and after\n\n");
    md.push_str("| log | final \\|estimate − truth\\|, logs' configuration (mm) | tuned (mm) |\n|---|---|---|\n");
    for t in &traces {
        let last = |tr: &Trace| {
            tr.drift.last().map_or("-".to_string(), |p| format!("{:.1}", p.1 * 1000.0))
        };
        md.push_str(&format!("| {} | {} | {} |\n", t.source, last(&t.before), last(&t.after)));
    }
    md.push_str("\n![drift](drift.png)\n\n## The on-line estimate\n\n");
    md.push_str("Each log replayed with `adaptation.enabled=true` (the core's estimator from the \
                 corrections' headings, §9.3), one colour per log, with ±2σ:\n\n![online](online.png)\n\n");
    md.push_str("## The estimates\n\n```json\n");
    md.push_str(&serde_json::to_string_pretty(estimates)?);
    md.push_str("\n```\n");
    let path = tmp.join("report.md");
    let mut f =
        std::fs::File::create(&path).with_context(|| format!("writing {}", path.display()))?;
    f.write_all(md.as_bytes())?;
    f.sync_all()?;
    for png in ["drift.png", "online.png"] {
        std::fs::File::open(tmp.join(png))?.sync_all()?;
    }
    set.commit()?;
    Ok(())
}
