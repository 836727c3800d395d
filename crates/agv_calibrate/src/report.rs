//! The calibration report: Markdown plus PNG plots drawn with plotters'
//! bitmap backend and the embedded font of `agv_plot`, so no system font
//! is needed.
//!
//! * `offset_vs_distance.png` — offset vs true distance per angle with
//!   the confidence intervals (figure 4.4);
//! * `sigma_heatmap.png` — σ of the filtered range over the grid (table 4.2);
//! * `residual_histogram.png` — pooled standardised raw residuals with
//!   the unit Gaussian (figure 4.8);
//! * `thresholds.png` — quiet and edge gradient changes and the fitted
//!   threshold vs distance (§8.6), when board passes were given.

pub use agv_plot::PlotError;
use agv_plot::SANS;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

use crate::stats;
use crate::tables::CellDiff;
use crate::{Calibration, InputFailure};

/// Why the report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{file}: plotting failed: {source}")]
    Plot { file: String, source: PlotError },
    #[error("the embedded font did not load")]
    Font,
    #[error(transparent)]
    Atomic(#[from] agv_fs::AtomicError),
}

fn font() -> Result<(), ReportError> {
    agv_plot::register_font().map_err(|_| ReportError::Font)
}

fn plot_err(file: &Path) -> impl Fn(PlotError) -> ReportError + '_ {
    move |source| ReportError::Plot { file: file.display().to_string(), source }
}

macro_rules! tryp {
    ($e:expr, $f:expr) => {
        $e.map_err(&$f)?
    };
}

fn offsets_plot(cal: &Calibration, path: &Path) -> Result<(), ReportError> {
    let err = plot_err(path);
    let cells: Vec<_> =
        cal.fits.cells.iter().filter(|c| c.source == cal.table_source && c.present).collect();
    let y_max = cells.iter().filter_map(|c| c.offset_filtered_m).fold(1e-3, f64::max) * 100.0 * 1.1;
    let d = &cal.grid.distances_m;
    let (x0, x1) = (
        d.first().copied().unwrap_or(0.0) * 100.0 - 5.0,
        d.last().copied().unwrap_or(1.0) * 100.0 + 5.0,
    );
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    tryp!(root.fill(&WHITE), err);
    let mut chart = tryp!(
        ChartBuilder::on(&root)
            .caption(
                "Offset (measured − true) vs true distance, per incidence angle (cf. figure 4.4)",
                (SANS, 18)
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, 0.0..y_max),
        err
    );
    tryp!(
        chart
            .configure_mesh()
            .x_desc("true distance (cm)")
            .y_desc("offset (cm)")
            .label_style((SANS, 14))
            .draw(),
        err
    );
    for (k, a) in cal.grid.angles_rad.iter().enumerate() {
        let pts: Vec<(f64, f64, f64)> = cells
            .iter()
            .filter(|c| c.column == k)
            .filter_map(|c| {
                Some((
                    c.distance_m * 100.0,
                    c.offset_filtered_m? * 100.0,
                    c.ci_half_width_m? * 100.0,
                ))
            })
            .collect();
        if pts.is_empty() {
            continue;
        }
        let color = Palette99::pick(k).to_rgba();
        tryp!(
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))
                .map(|s| {
                    s.label(format!("{:.1}°", a.to_degrees())).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                }),
            err
        );
        tryp!(
            chart.draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 3, color.filled()))),
            err
        );
        tryp!(
            chart.draw_series(
                pts.iter()
                    .map(|p| PathElement::new(vec![(p.0, p.1 - p.2), (p.0, p.1 + p.2)], color))
            ),
            err
        );
    }
    tryp!(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((SANS, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw(),
        err
    );
    tryp!(root.present(), err);
    Ok(())
}

fn heat(v: f64) -> RGBColor {
    // Light yellow → dark red.
    let t = v.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(255.0, 150.0), lerp(245.0, 0.0), lerp(200.0, 20.0))
}

fn sigma_plot(cal: &Calibration, path: &Path) -> Result<(), ReportError> {
    let err = plot_err(path);
    let (rows, cols) = (cal.grid.rows(), cal.grid.columns());
    let values: Vec<Vec<Option<f64>>> = cal.tables.std_m.clone();
    let max = values.iter().flatten().flatten().copied().fold(1e-6, f64::max);
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    tryp!(root.fill(&WHITE), err);
    let angles = cal.grid.angles_rad.clone();
    let distances = cal.grid.distances_m.clone();
    let mut chart = tryp!(
        ChartBuilder::on(&root)
            .caption(
                format!("σ of the filtered range (cm), max {:.3} cm (cf. table 4.2)", max * 100.0),
                (SANS, 18)
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(
                (0..cols as i32).into_segmented(),
                (0..rows as i32).into_segmented()
            ),
        err
    );
    let label = |v: &SegmentValue<i32>, axis: &[f64], scale: f64, decimals: usize| match v {
        SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => usize::try_from(*i)
            .ok()
            .and_then(|i| axis.get(i))
            .map_or(String::new(), |a| format!("{:.*}", decimals, a * scale)),
        SegmentValue::Last => String::new(),
    };
    tryp!(
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(cols)
            .y_labels(rows)
            .x_label_formatter(&|v| label(v, &angles, 180.0 / std::f64::consts::PI, 1))
            .y_label_formatter(&|v| label(v, &distances, 100.0, 0))
            .x_desc("incidence angle (deg)")
            .y_desc("true distance (cm)")
            .label_style((SANS, 13))
            .draw(),
        err
    );
    for (r, row) in values.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            let (x, y) = (k as i32, r as i32);
            let fill = v.map_or(RGBColor(225, 225, 225), |v| heat(v / max));
            let corners = [
                (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
            ];
            tryp!(chart.draw_series([Rectangle::new(corners, fill.filled())]), err);
            if let Some(v) = v {
                let at = (SegmentValue::Exact(x), SegmentValue::CenterOf(y));
                tryp!(
                    chart.draw_series([Text::new(format!("{:.3}", v * 100.0), at, (SANS, 12))]),
                    err
                );
            }
        }
    }
    tryp!(root.present(), err);
    Ok(())
}

fn histogram_plot(cal: &Calibration, path: &Path) -> Result<(), ReportError> {
    let err = plot_err(path);
    let z = &cal.fits.pooled_z;
    let width = 0.25;
    let bins = 40usize;
    let mut counts = vec![0usize; bins];
    for v in z {
        let b = ((v + 5.0) / width).floor();
        if (0.0..bins as f64).contains(&b) {
            counts[b as usize] += 1;
        }
    }
    let n = z.len().max(1) as f64;
    let density: Vec<f64> = counts.iter().map(|c| *c as f64 / n / width).collect();
    let y_max = density.iter().copied().fold(0.45, f64::max) * 1.1;
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    tryp!(root.fill(&WHITE), err);
    let mut chart = tryp!(
        ChartBuilder::on(&root)
            .caption(format!("{} raw readings, standardised per static test, and the unit Gaussian (cf. figure 4.8)", z.len()), (SANS, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-5.0..5.0, 0.0..y_max),
        err
    );
    tryp!(
        chart
            .configure_mesh()
            .x_desc("(reading − mean) / σ")
            .y_desc("relative frequency density")
            .label_style((SANS, 14))
            .draw(),
        err
    );
    tryp!(
        chart.draw_series(density.iter().enumerate().map(|(i, d)| {
            let x = -5.0 + i as f64 * width;
            Rectangle::new([(x, 0.0), (x + width, *d)], RGBColor(120, 150, 200).filled())
        })),
        err
    );
    let gauss = (0..=200).map(|i| {
        let x = -5.0 + i as f64 * 0.05;
        (x, (-0.5 * x * x).exp() / (std::f64::consts::TAU).sqrt())
    });
    tryp!(chart.draw_series(LineSeries::new(gauss, RED.stroke_width(2))), err);
    tryp!(root.present(), err);
    Ok(())
}

fn thresholds_plot(cal: &Calibration, path: &Path) -> Result<(), ReportError> {
    let err = plot_err(path);
    let rows = &cal.thresholds;
    let y_max = rows.iter().map(|r| r.edge_min.max(r.quiet_max)).fold(0.1, f64::max) * 1.2;
    let x_max = rows.iter().map(|r| r.distance_m * 100.0).fold(10.0, f64::max) + 10.0;
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    tryp!(root.fill(&WHITE), err);
    let mut chart = tryp!(
        ChartBuilder::on(&root)
            .caption(
                "Gradient change |Δb| at notch edges and elsewhere, and the threshold (8.6)",
                (SANS, 18)
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max),
        err
    );
    tryp!(
        chart
            .configure_mesh()
            .x_desc("true distance (cm)")
            .y_desc("|Δb| (m/m)")
            .label_style((SANS, 14))
            .draw(),
        err
    );
    type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);
    let series: [Series; 3] = [
        (
            "largest quiet change",
            BLUE,
            rows.iter().map(|r| (r.distance_m * 100.0, r.quiet_max)).collect(),
        ),
        (
            "smallest edge change",
            RED,
            rows.iter().map(|r| (r.distance_m * 100.0, r.edge_min)).collect(),
        ),
        (
            "threshold",
            BLACK,
            rows.iter().filter_map(|r| Some((r.distance_m * 100.0, r.threshold?))).collect(),
        ),
    ];
    for (label, color, pts) in series {
        tryp!(
            chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2))).map(|s| {
                s.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            }),
            err
        );
        tryp!(chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled()))), err);
    }
    tryp!(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((SANS, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw(),
        err
    );
    tryp!(root.present(), err);
    Ok(())
}

fn f(v: Option<f64>, scale: f64, decimals: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{:.*}", decimals, v * scale))
}

/// The Markdown text of the report.
pub fn markdown(
    cal: &Calibration,
    failures: &[InputFailure],
    compare: Option<&[CellDiff]>,
) -> String {
    let mut s = String::new();
    let alpha = cal.options.alpha;
    let cells: Vec<_> = cal.fits.cells.iter().filter(|c| c.source == cal.table_source).collect();
    let present: Vec<_> = cells.iter().filter(|c| c.present).collect();
    let _ = writeln!(s, "# Sonar characterisation (agvtool calibrate)\n");
    let _ = writeln!(
        s,
        "Tables from **{}** data: {} cells present, {} missing (too few readings), {} cells in the monotone model; {} transmits off the grid. Filter α = {alpha}, {:.0} % intervals.\n",
        cal.table_source.name(),
        present.len(),
        cells.len() - present.len(),
        cal.model.present(),
        cal.fits.off_grid_transmits,
        cal.options.confidence * 100.0
    );
    let ratios: Vec<f64> = present.iter().filter_map(|c| c.filter_ratio()).collect();
    if let Some((m, sd)) = stats::mean_std(&ratios) {
        let _ = writeln!(
            s,
            "**Filter ratio σ_filtered/σ_raw**: {m:.3} ± {sd:.3} over {} cells; white-noise theory √(α/(2−α)) = {:.3}; the thesis' eq. 8.2 α/(1−α) = {:.3} (\"a factor of four\", 4.6.3).\n",
            ratios.len(),
            stats::white_noise_filter_ratio(alpha),
            stats::thesis_filter_ratio(alpha)
        );
    }
    let p = &cal.fits.pooled;
    let _ = writeln!(
        s,
        "**Normality (4.6.5, figure 4.8)**, pooled over {} raw readings of the static tests: χ² = {} on {} dof, p = {}; skewness {}, excess kurtosis {}. ![residuals](residual_histogram.png)\n",
        p.readings,
        f(p.chi_square.map(|c| c.statistic), 1.0, 1),
        p.chi_square.map_or(0, |c| c.dof),
        f(p.p_value, 1.0, 4),
        f(p.skewness, 1.0, 3),
        f(p.excess_kurtosis, 1.0, 3)
    );
    let _ = writeln!(s, "![offsets](offset_vs_distance.png)\n\n![sigma](sigma_heatmap.png)\n");
    let _ = writeln!(s, "## Cells\n");
    let _ = writeln!(
        s,
        "| d (cm) | θ (°) | transmits | visibility | readings | spikes | mean range (cm) | offset (cm) | ± CI (cm) | σ raw (cm) | σ filt (cm) | ratio | τ | χ² p | skew | ex. kurt |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in &cells {
        let _ = writeln!(
            s,
            "| {:.0} | {:.1} | {} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.distance_m * 100.0,
            c.angle_rad.to_degrees(),
            c.transmits,
            c.visibility,
            c.readings,
            c.spikes,
            f(c.mean_range_m(), 100.0, 3),
            f(c.offset_filtered_m.filter(|_| c.present), 100.0, 3),
            f(c.ci_half_width_m, 100.0, 4),
            f(c.std_raw_m, 100.0, 4),
            f(c.std_filtered_m, 100.0, 4),
            f(c.filter_ratio(), 1.0, 3),
            f(c.autocorrelation_time, 1.0, 2),
            f(c.normality.p_value, 1.0, 3),
            f(c.normality.skewness, 1.0, 3),
            f(c.normality.excess_kurtosis, 1.0, 3),
        );
    }
    if !cal.thresholds.is_empty() {
        let _ = writeln!(
            s,
            "\n## Notch gradient-change thresholds (8.6)\n\n![thresholds](thresholds.png)\n"
        );
        let _ = writeln!(
            s,
            "| d (cm) | passes | quiet junctions | quiet max | edges | edge min | threshold | margin below | margin above | ratio |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in &cal.thresholds {
            let (lo, hi) = r.margins().unzip();
            let _ = writeln!(
                s,
                "| {:.1} | {} | {} | {:.3} | {} | {:.3} | {} | {} | {} | {} |",
                r.distance_m * 100.0,
                r.passes,
                r.quiet_junctions,
                r.quiet_max,
                r.edges,
                r.edge_min,
                f(r.threshold, 1.0, 3),
                f(lo, 1.0, 3),
                f(hi, 1.0, 3),
                f(r.margin_ratio(), 1.0, 2)
            );
        }
    }
    if let Some(diffs) = compare {
        let both: Vec<f64> =
            diffs.iter().filter_map(|d| d.mean_diff_m()).map(|v| v * 100.0).collect();
        let worst = both.iter().copied().map(f64::abs).fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "\n## Comparison with the reference\n\n{} cells in both, largest |Δ mean| {worst:.3} cm; {} fitted only, {} reference only (see compare.csv).",
            both.len(),
            diffs.iter().filter(|d| d.status() == "fitted only").count(),
            diffs.iter().filter(|d| d.status() == "reference only").count()
        );
    }
    if !cal.off_grid_setpoints.is_empty() || !failures.is_empty() {
        let _ = writeln!(s, "\n## Not used\n");
        for (p, sensor, d, a) in &cal.off_grid_setpoints {
            let _ = writeln!(
                s,
                "- {} {}: set-point {:.2} cm, {:.2}° is on no grid node",
                p.display(),
                sensor.name(),
                d * 100.0,
                a.to_degrees()
            );
        }
        for fl in failures {
            let _ = writeln!(s, "- {}", fl.error);
        }
    }
    s
}

/// Write `report.md` and the plots into `dir`.
pub fn write_report(
    dir: &Path,
    cal: &Calibration,
    failures: &[InputFailure],
    compare: Option<&[CellDiff]>,
) -> Result<(), ReportError> {
    let io = |source| ReportError::Io { path: dir.display().to_string(), source };
    std::fs::create_dir_all(dir).map_err(io)?;
    font()?;
    offsets_plot(cal, &dir.join("offset_vs_distance.png"))?;
    sigma_plot(cal, &dir.join("sigma_heatmap.png"))?;
    histogram_plot(cal, &dir.join("residual_histogram.png"))?;
    if !cal.thresholds.is_empty() {
        thresholds_plot(cal, &dir.join("thresholds.png"))?;
    }
    let text = markdown(cal, failures, compare);
    agv_fs::write_bytes_atomic(&dir.join("report.md"), text.as_bytes())?;
    Ok(())
}
