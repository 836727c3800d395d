//! `agvtool validate --report DIR`: the validation as Markdown with PNG
//! plots, written atomically (a directory swap, `agv_fs::AtomicDir`).
//!
//! * `coverage.png` — per variant, the rates the core claims or is
//!   scored on (end-point and (y, θ') interval coverage, truth inside the
//!   bands, notch precision and recall) with their Clopper–Pearson 95 %
//!   intervals and the nominal levels;
//! * `notch_errors.png` — histograms of the matched notch position errors
//!   per variant;
//! * `pr_curve.png` — notch precision against recall, one point per
//!   variant with its Clopper–Pearson whiskers, the points of each
//!   `--sweep` joined in value order;
//! * `fix_errors.png` — the baseline's fix errors (across the path after
//!   lateral fixes, along it after notch fixes) against distance travelled;
//! * `per_log.png` — per variant, box plots (min, quartiles, max) of the
//!   per-log fix RMS error and final error;
//! * `bands.png` — for the first log, the baseline's lateral (y) and
//!   heading error against time inside ± the band half-widths;
//! * `report.md` — the text summary and the plots.
//!
//! Invariant: the same report gives the same bytes (no clock, fixed
//! sizes, the embedded font).

use std::io::Write as _;
use std::path::Path;

use agv_fs::AtomicDir;
use agv_plot::plotters::prelude::*;
use agv_plot::{SANS, colour};
use agv_validate::Observations;
use agv_validate::Report;
use agv_validate::metrics::match_notches;
use agv_validate::stats::Proportion;
use anyhow::{Context, Result};

use crate::plots::{legend, plot};

/// The rates of one variant in the coverage chart, with their nominals.
fn rates(report: &Report, k: usize) -> Vec<(&'static str, Option<Proportion>, Option<f64>)> {
    let m = &report.variants[k].aggregate;
    let iv = m.intervals.as_ref();
    vec![
        ("end points", iv.map(|i| i.end_points), iv.and_then(|i| i.nominal)),
        ("(y, θ')", iv.map(|i| i.joint), iv.and_then(|i| i.nominal.map(|n| n * n))),
        ("in bands", m.bands.as_ref().map(|b| b.inside), None),
        ("stretches in bands", m.bands.as_ref().map(|b| b.segments), None),
        ("notch precision", m.notch.as_ref().map(|n| n.precision), None),
        ("notch recall", m.notch.as_ref().map(|n| n.recall), None),
    ]
}

fn coverage_plot(report: &Report, path: &Path) -> Result<()> {
    let err = plot("coverage.png");
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let groups = rates(report, 0).len();
    let variants = report.variants.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption("Claims against truth (Clopper–Pearson 95 % whiskers; ▬ nominal)", (SANS, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..groups as f64, 0.0..1.02)
        .map_err(&err)?;
    let names: Vec<&str> = rates(report, 0).iter().map(|r| r.0).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 1e-6 {
                names.get(i).copied().unwrap_or("").into()
            } else {
                String::new()
            }
        })
        .y_desc("rate")
        .label_style((SANS, 13))
        .draw()
        .map_err(&err)?;
    let width = 0.8 / variants as f64;
    for k in 0..report.variants.len() {
        let c = colour(k);
        let bars = rates(report, k);
        for (g, (_, p, nominal)) in bars.iter().enumerate() {
            let x0 = g as f64 + 0.1 + k as f64 * width;
            let x1 = x0 + width * 0.9;
            if let Some(p) = p
                && let Some(r) = p.rate
            {
                chart
                    .draw_series([Rectangle::new([(x0, 0.0), (x1, r)], c.filled())])
                    .map_err(&err)?;
                let xm = 0.5 * (x0 + x1);
                chart
                    .draw_series([PathElement::new(
                        vec![(xm, p.ci_low), (xm, p.ci_high)],
                        BLACK.stroke_width(2),
                    )])
                    .map_err(&err)?;
            }
            if let Some(n) = nominal {
                chart
                    .draw_series([PathElement::new(
                        vec![(x0, *n), (x1, *n)],
                        BLACK.stroke_width(3),
                    )])
                    .map_err(&err)?;
            }
        }
        let name = report.variants[k].name.clone();
        chart
            .draw_series([Rectangle::new([(0.0, 0.0), (0.0, 0.0)], c.filled())])
            .map_err(&err)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
    }
    legend!(chart, SeriesLabelPosition::LowerRight, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn notch_error_plot(report: &Report, observed: &[Vec<Observations>], path: &Path) -> Result<()> {
    let err = plot("notch_errors.png");
    const BIN_MM: f64 = 1.0;
    let half_mm = report.scoring.tolerance_m * 1000.0;
    let bins = (2.0 * half_mm / BIN_MM).ceil() as usize;
    let counts: Vec<Vec<u64>> = observed
        .iter()
        .map(|logs| {
            let mut c = vec![0u64; bins.max(1)];
            for o in logs {
                for m in match_notches(o, &report.scoring) {
                    let b = ((m.error_m * 1000.0 + half_mm) / BIN_MM).floor();
                    if b >= 0.0 && (b as usize) < c.len() {
                        c[b as usize] += 1;
                    }
                }
            }
            c
        })
        .collect();
    let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Matched notch detections: claimed − true centre", (SANS, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-half_mm..half_mm, 0.0..top)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("position error (mm)")
        .y_desc("detections")
        .label_style((SANS, 13))
        .draw()
        .map_err(&err)?;
    for (k, c) in counts.iter().enumerate() {
        let col = colour(k);
        let pts: Vec<(f64, f64)> = c
            .iter()
            .enumerate()
            .flat_map(|(b, &n)| {
                let x0 = -half_mm + b as f64 * BIN_MM;
                [(x0, n as f64), (x0 + BIN_MM, n as f64)]
            })
            .collect();
        let name = report.variants.get(k).map(|v| v.name.clone()).unwrap_or_default();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(&err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    legend!(chart, SeriesLabelPosition::MiddleRight, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn pr_plot(report: &Report, path: &Path) -> Result<()> {
    let err = plot("pr_curve.png");
    let point = |name: &str| {
        report.variants.iter().find(|v| v.name == name).and_then(|v| {
            let n = v.aggregate.notch.as_ref()?;
            Some((n.recall, n.precision))
        })
    };
    let root = BitMapBackend::new(path, (800, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Notch detection: precision against recall", (SANS, 18))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.02, 0.0..1.02)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("recall")
        .y_desc("precision")
        .label_style((SANS, 13))
        .draw()
        .map_err(&err)?;
    for (k, sweep) in report.sweeps.iter().enumerate() {
        let pts: Vec<(f64, f64)> = sweep
            .names()
            .iter()
            .filter_map(|n| point(n))
            .filter_map(|(r, p)| Some((r.rate?, p.rate?)))
            .collect();
        let c = colour(k + 1);
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(&err)?
            .label(format!("sweep {}", sweep.key))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    for v in &report.variants {
        let Some((r, p)) = point(&v.name) else { continue };
        let (Some(x), Some(y)) = (r.rate, p.rate) else { continue };
        chart
            .draw_series([
                PathElement::new(vec![(r.ci_low, y), (r.ci_high, y)], BLACK),
                PathElement::new(vec![(x, p.ci_low), (x, p.ci_high)], BLACK),
            ])
            .map_err(&err)?;
        chart.draw_series([Circle::new((x, y), 4, colour(0).filled())]).map_err(&err)?;
        chart
            .draw_series([Text::new(
                v.name.rsplit('=').next().unwrap_or(&v.name).to_string(),
                (x, y),
                (SANS, 12).into_font(),
            )])
            .map_err(&err)?;
    }
    if !report.sweeps.is_empty() {
        legend!(chart, SeriesLabelPosition::LowerLeft, err);
    }
    root.present().map_err(&err)?;
    Ok(())
}

fn fix_error_plot(observed: &[Vec<Observations>], path: &Path) -> Result<()> {
    use agv_guidance::guidance::CorrectionKind;
    let err = plot("fix_errors.png");
    let logs = observed.first().map(Vec::as_slice).unwrap_or(&[]);
    let pts = |kind: CorrectionKind| -> Vec<(f64, f64)> {
        logs.iter()
            .flat_map(|o| o.fixes.iter())
            .filter(|f| f.kind == kind)
            .filter_map(|f| {
                let e = match kind {
                    CorrectionKind::Full => f.error_along_m,
                    _ => f.error_across_m,
                }?;
                Some((f.distance_m, e * 1000.0))
            })
            .collect()
    };
    let lateral = pts(CorrectionKind::HeadingAndLateral);
    let full = pts(CorrectionKind::Full);
    let d_max = lateral.iter().chain(&full).map(|p| p.0).fold(1e-3, f64::max);
    let e_max = lateral.iter().chain(&full).map(|p| p.1.abs()).fold(1.0, f64::max).min(100.0) * 1.1;
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Baseline fix errors against distance travelled", (SANS, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..d_max, -e_max..e_max)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("distance travelled (m)")
        .y_desc("estimate − truth (mm)")
        .label_style((SANS, 13))
        .draw()
        .map_err(&err)?;
    for (k, (name, p)) in
        [("across, after lateral fixes", lateral), ("along, after notch fixes", full)]
            .into_iter()
            .enumerate()
    {
        let c = colour(k);
        chart
            .draw_series(p.iter().map(|&(x, y)| Circle::new((x, y), 2, c.filled())))
            .map_err(&err)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
    }
    legend!(chart, SeriesLabelPosition::MiddleRight, err);
    root.present().map_err(&err)?;
    Ok(())
}

fn per_log_plot(report: &Report, path: &Path) -> Result<()> {
    let err = plot("per_log.png");
    let root = BitMapBackend::new(path, (1000, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let (left, right) = root.split_horizontally(500);
    type Pick = fn(&agv_validate::compare::Headline) -> Option<f64>;
    let panels: [(&_, &str, Pick); 2] = [
        (&left, "per-log fix RMS error (mm)", |h| h.fix_error_rms_m),
        (&right, "per-log final error (mm)", |h| h.final_error_m),
    ];
    for (area, title, pick) in panels {
        let boxes: Vec<Vec<f64>> = report
            .variants
            .iter()
            .map(|v| {
                let mut x: Vec<f64> =
                    v.logs.iter().filter_map(|l| pick(&l.headline)).map(|e| e * 1000.0).collect();
                x.sort_by(f64::total_cmp);
                x
            })
            .collect();
        let top = boxes.iter().flatten().copied().fold(1.0, f64::max) * 1.1;
        let n = boxes.len().max(1);
        let mut chart = ChartBuilder::on(area)
            .caption(title, (SANS, 15))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..n as f64, 0.0..top)
            .map_err(&err)?;
        let names: Vec<String> = report.variants.iter().map(|v| v.name.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 1e-6 {
                    names.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .label_style((SANS, 12))
            .draw()
            .map_err(&err)?;
        let q = |x: &[f64], p: f64| x[((x.len() - 1) as f64 * p).round() as usize];
        for (k, x) in boxes.iter().enumerate() {
            if x.is_empty() {
                continue;
            }
            let (x0, x1, xm) = (k as f64 + 0.25, k as f64 + 0.75, k as f64 + 0.5);
            let c = colour(k);
            chart
                .draw_series([
                    Rectangle::new([(x0, q(x, 0.25)), (x1, q(x, 0.75))], c.mix(0.5).filled()),
                    Rectangle::new([(x0, q(x, 0.25)), (x1, q(x, 0.75))], BLACK),
                ])
                .map_err(&err)?;
            chart
                .draw_series([
                    PathElement::new(vec![(x0, q(x, 0.5)), (x1, q(x, 0.5))], BLACK.stroke_width(2)),
                    PathElement::new(vec![(xm, q(x, 0.0)), (xm, q(x, 0.25))], BLACK),
                    PathElement::new(vec![(xm, q(x, 0.75)), (xm, q(x, 1.0))], BLACK),
                ])
                .map_err(&err)?;
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// `(estimate − truth, band half-width)` of one coordinate of a frame.
type ErrorAndHalf = fn(&agv_validate::collect::BandRecord) -> (f64, f64);

fn bands_plot(obs: &Observations, path: &Path) -> Result<()> {
    let err = plot("bands.png");
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let (upper, lower) = root.split_vertically(350);
    let t = |b: &agv_validate::collect::BandRecord| b.stamp_ns as f64 * 1e-9;
    let t_max = obs.bands.last().map_or(1.0, t).max(1e-3);
    let panels: [(&_, &str, f64, ErrorAndHalf); 2] = [
        (&upper, "y: estimate − truth and ± band half-width (mm)", 1000.0, |b| {
            (b.error_y_m, b.half_y_m)
        }),
        (&lower, "θ: estimate − truth and ± band half-width (mrad)", 1000.0, |b| {
            (b.error_heading_rad, b.half_heading_rad)
        }),
    ];
    for (area, title, scale, get) in panels {
        let vals: Vec<(f64, f64, f64)> =
            obs.bands.iter().map(|b| (t(b), get(b).0 * scale, get(b).1 * scale)).collect();
        let lim = vals.iter().map(|v| v.1.abs().max(v.2)).fold(1e-3, f64::max).min(200.0) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{} — {title}", obs.source), (SANS, 15))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_max, -lim..lim)
            .map_err(&err)?;
        chart.configure_mesh().x_desc("time (s)").label_style((SANS, 12)).draw().map_err(&err)?;
        let grey = RGBColor(120, 120, 120);
        for sign in [1.0, -1.0] {
            chart
                .draw_series(LineSeries::new(vals.iter().map(|v| (v.0, sign * v.2)), grey))
                .map_err(&err)?;
        }
        chart
            .draw_series(LineSeries::new(
                vals.iter().map(|v| (v.0, v.1)),
                colour(0).stroke_width(2),
            ))
            .map_err(&err)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// Write `report.md` and the plots into `dir`, replacing it atomically.
pub fn write(dir: &Path, report: &Report, observed: &[Vec<Observations>]) -> Result<()> {
    agv_plot::register_font()?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let set = AtomicDir::create(dir)?;
    let tmp = set.path();
    coverage_plot(report, &tmp.join("coverage.png"))?;
    notch_error_plot(report, observed, &tmp.join("notch_errors.png"))?;
    pr_plot(report, &tmp.join("pr_curve.png"))?;
    fix_error_plot(observed, &tmp.join("fix_errors.png"))?;
    per_log_plot(report, &tmp.join("per_log.png"))?;
    let first = observed.first().and_then(|logs| logs.iter().find(|o| o.has_truth));
    if let Some(first) = first {
        bands_plot(first, &tmp.join("bands.png"))?;
    }
    let mut md = String::new();
    md.push_str("# Validation\n\n");
    md.push_str(&format!(
        "{} log(s); variants: {}.\n\n```text\n{}```\n\n",
        report.logs.len(),
        report.variants.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", "),
        report.summary_text()
    ));
    md.push_str("## Claims against truth\n\n![coverage](coverage.png)\n\n");
    md.push_str("## Notch position errors\n\n![notch errors](notch_errors.png)\n\n");
    md.push_str("## Notch precision and recall\n\n![precision-recall](pr_curve.png)\n\n");
    md.push_str("## Fix errors\n\n![fix errors](fix_errors.png)\n\n![per log](per_log.png)\n\n");
    if let Some(first) = first {
        md.push_str(&format!("## Bands and truth: {}\n\n![bands](bands.png)\n", first.source));
    }
    let path = tmp.join("report.md");
    let mut f =
        std::fs::File::create(&path).with_context(|| format!("writing {}", path.display()))?;
    f.write_all(md.as_bytes())?;
    f.sync_all()?;
    for png in [
        "coverage.png",
        "notch_errors.png",
        "pr_curve.png",
        "fix_errors.png",
        "per_log.png",
        "bands.png",
    ] {
        if let Ok(f) = std::fs::File::open(tmp.join(png)) {
            f.sync_all()?;
        }
    }
    set.commit()?;
    Ok(())
}
