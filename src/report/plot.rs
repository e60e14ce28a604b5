//! Learning curves as PNG: [`plot_runs`] reads run directories, groups them, bins one
//! metric ([`super::curves`] documents the grid) and draws one line per group with a shaded
//! ± stderr band; [`draw_curves`] draws curves computed elsewhere.
//!
//! Drawing uses plotters' bitmap backend into a buffer that [`crate::env::canvas::write_png`]
//! encodes. Text uses DejaVu Sans, embedded in the binary (`assets/fonts/`) and handed to
//! plotters' `ab_glyph` renderer, so no system font or fontconfig is needed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{FontStyle, RGBColor, register_font};

use super::curves::{CurvePoint, Series, bin_samples, default_window, mean_curve};
use super::group::group_runs;
use super::runs::{Run, load_run};
use crate::error::{Error, Result};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Line colours, in legend order (Tableau 10), repeated past ten curves.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// What [`plot_runs`] draws.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// The metric (a key of `metrics.jsonl`) on the y axis.
    pub metric: String,
    /// Grouping keys ([`super::group::group_runs`]); empty: by whatever differs but the seed.
    pub group_by: Vec<String>,
    /// Window of the step grid in agent steps; `None`: [`default_window`].
    pub smooth: Option<u64>,
    /// Title; `None`: the metric and the window.
    pub title: Option<String>,
    /// Picture size in pixels (width, height).
    pub size: (u32, u32),
}

impl Default for PlotOptions {
    fn default() -> Self {
        PlotOptions {
            metric: "charts/success_rate".to_string(),
            group_by: Vec::new(),
            smooth: None,
            title: None,
            size: (1200, 720),
        }
    }
}

/// The texts and size of a chart for [`draw_curves`].
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x-axis description.
    pub x_label: String,
    /// y-axis description.
    pub y_label: String,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

/// One group of a plot.
#[derive(Debug, Clone)]
pub struct GroupSummary {
    /// Its legend label.
    pub label: String,
    /// Its run directories.
    pub runs: Vec<PathBuf>,
    /// Its curve's last point (mean ± stderr over the runs with a value there), if any.
    pub last: Option<CurvePoint>,
}

/// What [`plot_runs`] drew.
#[derive(Debug, Clone)]
pub struct PlotSummary {
    /// The metric.
    pub metric: String,
    /// The window of the step grid, in agent steps.
    pub window: u64,
    /// The groups, in legend order.
    pub groups: Vec<GroupSummary>,
}

/// Read `runs`, group them, bin `opts.metric` per run, average each group and draw the
/// curves into the PNG `out`.
///
/// Errors: a directory that is not a run or has a bad `metrics.jsonl` row, a run none of
/// whose rows has the metric, an unknown grouping key, a zero window, or no value of the
/// metric in any run (all `null`).
pub fn plot_runs(runs: &[PathBuf], opts: &PlotOptions, out: &Path) -> Result<PlotSummary> {
    if runs.is_empty() {
        return Err(Error::config("no run directories to plot"));
    }
    let loaded: Vec<Run> = runs.iter().map(|p| load_run(p)).collect::<Result<_>>()?;
    let window = opts.smooth.unwrap_or_else(|| default_window(&loaded));
    if window == 0 {
        return Err(Error::config(
            "the smoothing window must be at least 1 agent step",
        ));
    }
    let mut series = Vec::new();
    let mut groups = Vec::new();
    for g in group_runs(&loaded, &opts.group_by)? {
        let binned = g
            .runs
            .iter()
            .map(|&i| Ok(bin_samples(&loaded[i].samples(&opts.metric)?, window)))
            .collect::<Result<Vec<_>>>()?;
        let points = mean_curve(&binned, window);
        groups.push(GroupSummary {
            label: g.label.clone(),
            runs: g.runs.iter().map(|&i| loaded[i].path.clone()).collect(),
            last: points.last().copied(),
        });
        series.push(Series {
            label: g.label,
            runs: g.runs.len(),
            points,
        });
    }
    if series.iter().all(|s| s.points.is_empty()) {
        return Err(Error::report(
            &runs[0],
            format!("{} is null in every row of every run", opts.metric),
        ));
    }
    let chart = Chart {
        title: opts.title.clone().unwrap_or_else(|| {
            format!(
                "{} (mean ± stderr, {}-step windows)",
                opts.metric,
                format_steps(window as f64)
            )
        }),
        x_label: "agent steps (summed over envs)".to_string(),
        y_label: metric_label(&opts.metric),
        size: opts.size,
    };
    draw_curves(&series, &chart, out)?;
    Ok(PlotSummary {
        metric: opts.metric.clone(),
        window,
        groups,
    })
}

/// Draw `series` (a line per series through its means, a shaded band of ± stderr, a legend
/// of labels with run counts) into the PNG `out`. A line is drawn faint between points where
/// fewer than [`Series::runs`] runs have a value (a group whose seeds ran for different
/// lengths, or windows where some runs ended no episode). The x axis starts at 0; the y range fits
/// every band with 5% to spare.
pub fn draw_curves(series: &[Series], chart: &Chart, out: &Path) -> Result<()> {
    let (w, h) = chart.size;
    if w < 200 || h < 150 {
        return Err(Error::config(format!(
            "plot size {w}x{h} is below 200x150 pixels"
        )));
    }
    let ranges = ranges(series).ok_or_else(|| Error::report(out, "no points to draw"))?;
    embed_font().map_err(|msg| Error::report(out, msg))?;
    let mut px = vec![255u8; w as usize * h as usize * 3];
    render(series, chart, ranges, &mut px)
        .map_err(|e| Error::report(out, format!("drawing the plot: {e}")))?;
    crate::env::canvas::write_png(out, w as usize, h as usize, png::ColorType::Rgb, &px)
}

/// The x range (0 to the last step) and the padded y range of all points and bands.
fn ranges(series: &[Series]) -> Option<((f64, f64), (f64, f64))> {
    let pts = || series.iter().flat_map(|s| s.points.iter());
    let finite = |p: &&CurvePoint| p.mean.is_finite() && p.stderr.is_finite();
    let x1 = pts()
        .filter(finite)
        .map(|p| p.step)
        .fold(f64::NAN, f64::max);
    let lo = pts()
        .filter(finite)
        .map(|p| p.mean - p.stderr)
        .fold(f64::NAN, f64::min);
    let hi = pts()
        .filter(finite)
        .map(|p| p.mean + p.stderr)
        .fold(f64::NAN, f64::max);
    if !(x1.is_finite() && lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let pad = if hi - lo > 1e-12 {
        0.05 * (hi - lo)
    } else {
        (0.1 * hi.abs()).max(0.5)
    };
    Some(((0.0, x1.max(1.0)), (lo - pad, hi + pad)))
}

/// Register the embedded font as plotters' `sans-serif` (once per process).
fn embed_font() -> std::result::Result<(), String> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "the embedded font (DejaVu Sans) does not parse".to_string())
    })
    .clone()
}

type Ranges = ((f64, f64), (f64, f64));

/// The drawing itself, into an RGB buffer of `chart.size`.
fn render(
    series: &[Series],
    chart: &Chart,
    ((x0, x1), (y0, y1)): Ranges,
    px: &mut [u8],
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(px, chart.size).into_drawing_area();
    root.fill(&WHITE)?;
    let mut ch = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", 24))
        .margin(18)
        .x_label_area_size(56)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    ch.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .x_label_formatter(&|x| format_steps(*x))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE)
        .draw()?;
    for (s, c) in series.iter().zip(PALETTE.iter().cycle()) {
        let upper = s.points.iter().map(|p| (p.step, p.mean + p.stderr));
        let lower = s.points.iter().rev().map(|p| (p.step, p.mean - p.stderr));
        let band: Vec<(f64, f64)> = upper.chain(lower).collect();
        ch.draw_series(std::iter::once(Polygon::new(band, c.mix(0.22).filled())))?;
    }
    for (s, &c) in series.iter().zip(PALETTE.iter().cycle()) {
        let line = s.points.iter().map(|p| (p.step, p.mean));
        let label = match s.runs {
            0 => s.label.clone(),
            1 => format!("{} (1 run)", s.label),
            n => format!("{} ({n} runs)", s.label),
        };
        ch.draw_series(LineSeries::new(line, c.mix(0.4).stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        let whole = |p: &CurvePoint| p.runs >= s.runs;
        let full = s.points.windows(2).filter(|w| whole(&w[0]) && whole(&w[1]));
        ch.draw_series(full.map(|w| {
            let ends = vec![(w[0].step, w[0].mean), (w[1].step, w[1].mean)];
            PathElement::new(ends, c.stroke_width(2))
        }))?;
        if s.points.len() == 1 {
            let p = s.points[0];
            ch.draw_series(std::iter::once(Circle::new(
                (p.step, p.mean),
                4,
                c.filled(),
            )))?;
        }
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(("sans-serif", 15))
        .draw()?;
    root.present()?;
    Ok(())
}

/// The y-axis text of a metric: its name and, for the metrics `gpucur train` writes, what
/// it measures in which unit.
pub fn metric_label(metric: &str) -> String {
    let unit = match metric {
        "charts/success_rate" => "fraction of episodes reaching the goal",
        "charts/episodic_return" => "extrinsic return per episode",
        "charts/episode_length" => "agent steps per episode",
        "charts/rooms_visited" => "rooms per episode",
        "charts/distance" => "largest x reached per episode, px",
        "charts/episodes" => "episodes ended per update",
        "charts/SPS" => "agent steps per second",
        "charts/intrinsic_reward" => "mean per agent step",
        "charts/extrinsic_reward" => "mean per agent step",
        "charts/learning_rate" => "Adam step size",
        "losses/entropy" => "nats",
        "losses/inverse_accuracy" => "fraction of actions",
        _ => return metric.to_string(),
    };
    format!("{metric} ({unit})")
}

/// A step count as an axis shows it: `0`, `750`, `40k`, `1.25M`, `2G`.
pub fn format_steps(x: f64) -> String {
    let (v, suffix) = match x.abs() {
        a if a >= 1e9 => (x / 1e9, "G"),
        a if a >= 1e6 => (x / 1e6, "M"),
        a if a >= 1e3 => (x / 1e3, "k"),
        _ => (x, ""),
    };
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s}{suffix}")
}
