//! Summarise a seeded `agvtool tune` experiment (issue 11): the error of
//! the recovered odometric constants against the simulator's known ones
//! and the coverage of the 95 % intervals, with its Clopper–Pearson
//! interval (`agv_validate::stats::Proportion`, not written again here).
//!
//! Usage: `tune_coverage E_D E_B K TUNE.json...` (the `--json` outputs of
//! `agvtool tune` against ground truth); see `scripts/tune-experiment.sh`.
//! Invariant: reads only the files named; prints a fixed-format table.

use agv_validate::stats::Proportion;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: tune_coverage E_D E_B K TUNE.json...".into());
    }
    let truth: Vec<f64> = args[..3].iter().map(|a| a.parse()).collect::<Result<_, _>>()?;
    // key, true value, target relative error
    let params = [
        ("diameter_ratio", truth[0], 5e-4),
        ("wheelbase_scale", truth[1], 5e-3),
        ("metres_per_count", truth[2], 5e-4),
    ];
    let mut reports = Vec::new();
    for path in &args[3..] {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path)?)?;
        reports.push(v);
    }
    println!("{} runs", reports.len());
    println!(
        "parameter         true        mean err     rms err      max |err|    within target          95 % interval covers truth (Clopper–Pearson 95 %)"
    );
    for (key, t, target) in params {
        let mut errors = Vec::new();
        let mut z = Vec::new();
        let mut covered = 0u64;
        for r in &reports {
            let e = &r["truth"][key];
            let (value, lo, hi) = (
                e["value"].as_f64().ok_or("value")?,
                e["lo"].as_f64().ok_or("lo")?,
                e["hi"].as_f64().ok_or("hi")?,
            );
            errors.push(value / t - 1.0);
            z.push((value - t) / e["sd"].as_f64().ok_or("sd")?);
            covered += u64::from((lo..=hi).contains(&t));
        }
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let within = errors.iter().filter(|e| e.abs() <= target).count() as u64;
        let cov = Proportion::new(covered, errors.len() as u64);
        // (value − truth)/σ: mean ≈ 0 and mean square ≈ 1 when σ is right
        // (a mean square above 1: σ too small, intervals too narrow).
        let z_mean = z.iter().sum::<f64>() / n;
        let z2 = z.iter().map(|v| v * v).sum::<f64>() / n;
        println!(
            "{key:<17} {t:<11.7} {mean:+.3e}   {rms:.3e}    {max:.3e}    {within}/{} ≤ {:.2} %     {}/{} = {:.1} % [{:.1}, {:.1}] %",
            errors.len(),
            target * 100.0,
            cov.hits,
            cov.trials,
            100.0 * cov.rate.unwrap_or(f64::NAN),
            100.0 * cov.ci_low,
            100.0 * cov.ci_high
        );
        println!("{:<17} (value − truth)/σ: mean {z_mean:+.3}, mean square {z2:.3}", "");
    }
    Ok(())
}
