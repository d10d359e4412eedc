//! `table.svg`: Time and Distance per environment and strategy, drawn with plotters' SVG backend
//! (its text is SVG text, laid out by the viewer, so no font is needed here). A bar is a cell's
//! mean over its completed missions, its whisker the sample standard deviation, and a black
//! dash the paper's figure. `sweep.svg`: the same figures over a sweep's settings, a line per
//! environment and strategy, the paper's Table 2 as crosses in the line's colour.

use crate::missions::seeds_phrase;
use crate::sweep::{SweepDoc, SweepRow};
use crate::table::{Cell, TableDoc};
use plotters::prelude::*;
use std::collections::BTreeMap;

/// The drawing's size in pixels.
const SIZE: (u32, u32) = (1100, 460);

/// One colour per strategy, in the table's order; others grey.
fn colour(strategy: &str) -> RGBColor {
    match strategy {
        "int" => RGBColor(31, 119, 180),
        "seq" => RGBColor(255, 127, 14),
        "int-geo" => RGBColor(44, 160, 44),
        "seq-geo" => RGBColor(214, 39, 40),
        _ => RGBColor(127, 127, 127),
    }
}

/// The figure a panel shows: (mean, std) and the paper's.
type Figure = fn(&Cell) -> (Option<(f64, f64)>, Option<f64>);

fn time_figure(c: &Cell) -> (Option<(f64, f64)>, Option<f64>) {
    (c.time_min.map(|s| (s.mean, s.std.unwrap_or(0.0))), c.paper_time_min)
}

fn distance_figure(c: &Cell) -> (Option<(f64, f64)>, Option<f64>) {
    (c.distance_m.map(|s| (s.mean, s.std.unwrap_or(0.0))), c.paper_distance_m)
}

/// The SVG text of the table's plot.
pub fn table_svg(doc: &TableDoc) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let title = format!("{}: {}", doc.title, seeds_phrase(&doc.seeds));
        let root = root.titled(&title, ("sans-serif", 20)).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 2));
        draw_panel(&panels[0], doc, "Time (min)", time_figure)?;
        draw_panel(&panels[1], doc, "Distance (m)", distance_figure)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    doc: &TableDoc,
    caption: &str,
    figure: Figure,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut envs: Vec<&str> = Vec::new();
    let mut strategies: Vec<&str> = Vec::new();
    for c in &doc.cells {
        if !envs.contains(&c.env.as_str()) {
            envs.push(&c.env);
        }
        if !strategies.contains(&c.strategy.as_str()) {
            strategies.push(&c.strategy);
        }
    }
    strategies.sort_by_key(|s| crate::table::strategy_rank(s));
    let cells: BTreeMap<(&str, &str), &Cell> =
        doc.cells.iter().map(|c| ((c.env.as_str(), c.strategy.as_str()), c)).collect();
    let top = doc
        .cells
        .iter()
        .map(|c| {
            let (bar, paper) = figure(c);
            bar.map_or(0.0, |(m, s)| m + s).max(paper.unwrap_or(0.0))
        })
        .fold(0.0f64, f64::max);
    // Headroom for the legend above the highest bar or mark.
    let y_max = if top > 0.0 { top * 1.4 } else { 1.0 };
    let n_envs = envs.len().max(1);
    let label = |x: &f64| category_label(&envs, *x);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..n_envs as f64, 0.0..y_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * n_envs + 1)
        .x_label_formatter(&label)
        .x_desc("environment")
        .draw()
        .map_err(err)?;
    let width = 0.8 / strategies.len().max(1) as f64;
    let slot = |env_idx: usize, strategy_idx: usize| {
        let x0 = env_idx as f64 + 0.1 + strategy_idx as f64 * width;
        (x0 + 0.05 * width, x0 + 0.95 * width)
    };
    for (strategy_idx, strategy) in strategies.iter().enumerate() {
        let col = colour(strategy);
        let bars: Vec<((f64, f64), (f64, f64))> = envs
            .iter()
            .enumerate()
            .filter_map(|(env_idx, env)| {
                let (bar, _) = figure(cells.get(&(*env, *strategy))?);
                bar.map(|b| (slot(env_idx, strategy_idx), b))
            })
            .collect();
        chart
            .draw_series(
                bars.iter().map(|&((x0, x1), (mean, _))| Rectangle::new([(x0, 0.0), (x1, mean)], col.filled())),
            )
            .map_err(err)?
            .label(strategy.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], col.filled()));
        chart
            .draw_series(bars.iter().filter(|(_, (_, std))| *std > 0.0).map(|&((x0, x1), (mean, std))| {
                ErrorBar::new_vertical((x0 + x1) / 2.0, mean - std, mean, mean + std, BLACK.stroke_width(1), 6)
            }))
            .map_err(err)?;
    }
    let mut marks: Vec<(f64, f64, f64)> = Vec::new();
    for (env_idx, env) in envs.iter().enumerate() {
        for (strategy_idx, strategy) in strategies.iter().enumerate() {
            let paper = cells.get(&(*env, *strategy)).and_then(|c| figure(c).1);
            if let Some(p) = paper {
                let (x0, x1) = slot(env_idx, strategy_idx);
                marks.push((x0, x1, p));
            }
        }
    }
    if !marks.is_empty() {
        chart
            .draw_series(
                marks.iter().map(|&(x0, x1, p)| PathElement::new(vec![(x0, p), (x1, p)], BLACK.stroke_width(3))),
            )
            .map_err(err)?
            .label("paper (Table 3)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 12, y)], BLACK.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Colours for the series of a sweep, in turn.
const SERIES: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The SVG text of a sweep's plot: per environment and strategy a line over the settings (the
/// means, whiskers the standard deviations), the paper's Table 2 as crosses in the line's colour.
pub fn sweep_svg(doc: &SweepDoc) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let title = format!("Sweep: {}", seeds_phrase(&doc.seeds));
        let root = root.titled(&title, ("sans-serif", 20)).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 2));
        let time: SweepFigure = |r| (r.time_min.map(|s| (s.mean, s.std.unwrap_or(0.0))), r.paper_time_min);
        let distance: SweepFigure = |r| (r.distance_m.map(|s| (s.mean, s.std.unwrap_or(0.0))), r.paper_distance_m);
        draw_sweep_panel(&panels[0], doc, "Time (min)", time)?;
        draw_sweep_panel(&panels[1], doc, "Distance (m)", distance)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

type SweepFigure = fn(&SweepRow) -> (Option<(f64, f64)>, Option<f64>);

fn draw_sweep_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    doc: &SweepDoc,
    caption: &str,
    figure: SweepFigure,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let labels: Vec<String> = doc.settings.iter().map(|s| s.label()).collect();
    let n = labels.len().max(1);
    let top = doc
        .rows
        .iter()
        .map(|r| {
            let (bar, paper) = figure(r);
            bar.map_or(0.0, |(m, s)| m + s).max(paper.unwrap_or(0.0))
        })
        .fold(0.0f64, f64::max);
    // Headroom for the legend above the highest bar or mark.
    let y_max = if top > 0.0 { top * 1.4 } else { 1.0 };
    let x_label = |x: &f64| category_label(&labels, *x);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..n as f64, 0.0..y_max)
        .map_err(err)?;
    chart.configure_mesh().disable_x_mesh().x_labels(2 * n + 1).x_label_formatter(&x_label).draw().map_err(err)?;
    let mut series: Vec<(String, String)> = Vec::new();
    for r in &doc.rows {
        let key = (r.env.clone(), r.strategy.clone());
        if !series.contains(&key) {
            series.push(key);
        }
    }
    let position = |setting: &str| labels.iter().position(|l| l == setting).map(|i| i as f64 + 0.5);
    for (k, (env, strategy)) in series.iter().enumerate() {
        let col = SERIES[k % SERIES.len()];
        let points: Vec<(f64, f64, f64)> = doc
            .rows
            .iter()
            .filter(|r| &r.env == env && &r.strategy == strategy)
            .filter_map(|r| Some((position(&r.setting)?, figure(r).0?)))
            .map(|(x, (m, s))| (x, m, s))
            .collect();
        chart
            .draw_series(LineSeries::new(points.iter().map(|&(x, m, _)| (x, m)), col.stroke_width(2)))
            .map_err(err)?
            .label(format!("{env} {strategy}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 12, y)], col.stroke_width(2)));
        chart
            .draw_series(points.iter().map(|&(x, m, s)| ErrorBar::new_vertical(x, m - s, m, m + s, col.filled(), 8)))
            .map_err(err)?;
    }
    // The paper's figures: a cross in the colour of its environment and strategy.
    let marks: Vec<(f64, f64, RGBColor)> = doc
        .rows
        .iter()
        .filter_map(|r| {
            let k = series.iter().position(|(e, s)| e == &r.env && s == &r.strategy)?;
            Some((position(&r.setting)?, figure(r).1?, SERIES[k % SERIES.len()]))
        })
        .collect();
    if !marks.is_empty() {
        chart
            .draw_series(marks.iter().map(|&(x, p, col)| Cross::new((x, p), 6, col.stroke_width(2))))
            .map_err(err)?
            .label("paper (Table 2)")
            .legend(|(x, y)| Cross::new((x + 6, y), 5, BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The name of the category whose slot is centred at `x` (slot `i` spans `i..i + 1`), or
/// nothing between the centres.
fn category_label<S: AsRef<str>>(labels: &[S], x: f64) -> String {
    let i = (x - 0.5).round();
    if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
        labels.get(i as usize).map_or(String::new(), |l| l.as_ref().to_string())
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::missions::{Mission, TableSettings};
    use crate::table::TableRow;

    fn row(env: &str, strategy: &str, seed: u64, time_min: f64) -> TableRow {
        let m = Mission {
            env: env.into(),
            strategy: strategy.into(),
            seed,
            settings: TableSettings { max_sim_time_s: 1800.0, sets: vec![] },
        };
        let report = serde_json::json!({
            "status": "ok", "completed": true, "termination": "mission_done", "sim_time_s": time_min * 60.0,
            "distance_m": time_min * 10.0, "collisions": 0,
        });
        TableRow::from_report(&m, &m.folder_name(), &report).expect("row")
    }

    #[test]
    fn the_plot_has_a_bar_per_cell_whiskers_the_paper_marks_and_text_labels() {
        let rows = vec![
            row("A", "int", 1, 10.0),
            row("A", "int", 2, 12.0),
            row("A", "seq", 1, 20.0),
            row("B", "int", 1, 8.0),
            row("B", "seq", 1, 9.0),
        ];
        let doc = TableDoc::new("Table 3", TableSettings { max_sim_time_s: 1800.0, sets: vec![] }, rows, vec![]);
        let svg = table_svg(&doc).expect("drawn");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{}", &svg[..100.min(svg.len())]);
        // Each text is an SVG text element, on a line of its own.
        for text in ["Table 3: seeds 1-2", "Time (min)", "Distance (m)", "A", "B", "int", "seq", "paper (Table 3)"] {
            assert!(svg.contains(&format!("\n{text}\n</text>")), "no text {text:?} in the SVG");
        }
        // The int bars are drawn in int's colour, one per environment and panel (and one in
        // each legend).
        let int_fill = "fill=\"#1F77B4\"";
        assert_eq!(svg.matches(int_fill).count(), 2 * 2 + 2, "{svg}");
        // The same table draws the same bytes.
        assert_eq!(svg, table_svg(&doc).expect("drawn"));
    }
}
