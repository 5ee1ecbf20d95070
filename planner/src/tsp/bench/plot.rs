//! The benchmark's SVG line charts.

use std::path::Path;

use super::BenchError;

/// Draws the mean convergence curves as an SVG line chart.
pub(super) fn plot(
    path: &Path,
    title: &str,
    series: &[(&str, Vec<f64>)],
    optimum: Option<f64>,
) -> Result<(), BenchError> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| BenchError::Plot {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let iters = series.iter().map(|s| s.1.len()).max().unwrap_or(1).max(2) - 1;
    let values = series.iter().flat_map(|s| s.1.iter().copied()).chain(optimum);
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let pad = (hi - lo) * 0.05;
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0..iters, (lo - pad)..(hi + pad))
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc("iteration").y_desc("tour length").draw().map_err(|e| err(&e))?;
    let colours = [
        RGBColor(200, 30, 30),
        RGBColor(230, 140, 0),
        RGBColor(30, 60, 200),
        RGBColor(0, 140, 0),
        RGBColor(170, 0, 170),
    ];
    for (k, (name, ys)) in series.iter().enumerate() {
        let colour = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(ys.iter().enumerate().map(|(x, &y)| (x, y)), &colour))
            .map_err(|e| err(&e))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    if let Some(o) = optimum {
        chart
            .draw_series(LineSeries::new([(0, o), (iters, o)], BLACK.mix(0.4)))
            .map_err(|e| err(&e))?
            .label("optimum")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.4)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
