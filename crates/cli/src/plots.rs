//! Figures in the paper's style: bending angle (θ, θ_d, θ_a, modes shaded), chamber-1 pressure, τ̂ with the
//! switching thresholds. Bitmap backend with a committed font (no system fonts).

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use softsmart_control::settings::SwitchSettings;
use softsmart_data::{MPA_PER_PSI, Trace, TraceRow};

use crate::cmd::Staged;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The font is compiled in and known to parse; a failure would leave text unrendered, not crash.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

use RGBColor as C;
const COLORS: [RGBColor; 7] =
    [BLACK, C(31, 90, 200), C(200, 40, 40), C(20, 140, 60), C(150, 80, 180), C(230, 140, 20), C(0, 160, 170)];

/// One curve set: a label and its trace.
pub struct Run<'a> {
    /// Legend label.
    pub label: String,
    /// The trace.
    pub trace: &'a Trace,
}

/// What to draw on a three-panel figure.
pub struct Figure<'a> {
    /// Title.
    pub title: String,
    /// The runs (the first also provides θ_d, θ_a and the mode shading).
    pub runs: Vec<Run<'a>>,
    /// Draw θ_a of the first run.
    pub theta_a: bool,
    /// Shade the first run's modes.
    pub shade_modes: bool,
    /// Thresholds to draw on the τ̂ panel (Δ_th1, Δ_th2), N·m, when the detector compares τ̂ itself with them.
    pub thresholds: Option<(f64, f64)>,
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// A curve: its label and points.
type Series = (String, Vec<(f64, f64)>);
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One panel of a figure: caption, time axis, y axis.
fn panel<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    y_desc: &str,
    t_max: f64,
    y: std::ops::Range<f64>,
) -> Result<Chart<'a, 'b>> {
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_max, y)
        .map_err(err)?;
    c.configure_mesh().x_desc("t (s)").y_desc(y_desc).draw().map_err(err)?;
    Ok(c)
}

/// One line per run of `value` against time, labelled `name run`, then the legend.
fn draw_runs<'a, 'b: 'a>(c: &mut Chart<'a, 'b>, runs: &[Run], name: &str, value: fn(&TraceRow) -> f64) -> Result<()> {
    for (i, r) in runs.iter().enumerate() {
        let col = COLORS[i % COLORS.len()];
        c.draw_series(LineSeries::new(r.trace.rows.iter().map(|x| (x.t, value(x))), col.stroke_width(2)))
            .map_err(err)?
            .label(format!("{name} {}", r.label))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    Ok(())
}

/// Draws a three-panel figure to `path` (PNG).
pub fn draw(path: &Path, fig: &Figure) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1000, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&fig.title, ("sans-serif", 22)).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    let first = fig.runs.first().ok_or_else(|| anyhow!("plotting: no run to draw"))?.trace;
    let t_max = fig.runs.iter().filter_map(|r| r.trace.rows.last().map(|x| x.t)).fold(1.0, f64::max);

    // (A) bending angle.
    let all_theta = fig.runs.iter().flat_map(|r| r.trace.rows.iter().flat_map(|x| [x.theta, x.theta_d, x.theta_a]));
    let (lo, hi) = range(all_theta);
    let mut c = panel(&panels[0], "(A) bending angle", "θ (rad)", t_max, lo..hi)?;
    if fig.shade_modes {
        let (rows, mut next) = (&first.rows, 0);
        let spans: Vec<(f64, f64, u8)> = (rows.chunk_by(|a, b| a.mode == b.mode))
            .filter_map(|g| {
                next += g.len();
                (g[0].mode != 0).then(|| (g[0].t, rows[next.min(rows.len() - 1)].t, g[0].mode))
            })
            .collect();
        c.draw_series(spans.iter().map(|&(a, b, m)| {
            let col = if m == 1 { RGBColor(230, 80, 80) } else { RGBColor(80, 110, 230) };
            Rectangle::new([(a, lo), (b, hi)], col.mix(0.18).filled())
        }))
        .map_err(err)?;
    }
    c.draw_series(LineSeries::new(first.rows.iter().map(|x| (x.t, x.theta_d)), RGBColor(220, 30, 30).stroke_width(2)))
        .map_err(err)?
        .label("θ_d")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RGBColor(220, 30, 30).stroke_width(2)));
    if fig.theta_a {
        c.draw_series(LineSeries::new(
            first.rows.iter().map(|x| (x.t, x.theta_a)),
            RGBColor(240, 150, 20).stroke_width(2),
        ))
        .map_err(err)?
        .label("θ_a")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RGBColor(240, 150, 20).stroke_width(2)));
    }
    draw_runs(&mut c, &fig.runs, "θ", |x| x.theta)?;

    // (B) chamber-1 pressure (psi).
    let (lo, hi) = range(fig.runs.iter().flat_map(|r| r.trace.rows.iter().map(|x| x.p1 / MPA_PER_PSI)));
    let mut c = panel(&panels[1], "(B) chamber-1 pressure", "p1 (psi)", t_max, lo.min(0.0)..hi.max(42.0))?;
    draw_runs(&mut c, &fig.runs, "p1", |x| x.p1 / MPA_PER_PSI)?;

    // (C) τ̂ with thresholds.
    let th = fig.thresholds.map(|(a, b)| [a, b, -a]).unwrap_or([0.0; 3]);
    let (lo, hi) = range(fig.runs.iter().flat_map(|r| r.trace.rows.iter().map(|x| x.tau_hat)).chain(th));
    let mut c = panel(&panels[2], "(C) estimated disturbance τ̂ = M·Δ̂", "τ̂ (N·m)", t_max, lo..hi)?;
    if let Some((a, b)) = fig.thresholds {
        for (v, name) in [(a, "Δ_th1"), (b, "Δ_th2")] {
            c.draw_series(LineSeries::new([(0.0, v), (t_max, v)], RGBColor(120, 120, 120)))
                .map_err(err)?
                .label(name)
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RGBColor(120, 120, 120)));
        }
    }
    draw_runs(&mut c, &fig.runs, "τ̂", |x| x.tau_hat)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The figures of one simulated run: `figure.png` (the three panels).
pub fn run_figures(out: &mut Staged, trace: &Trace, sw: &SwitchSettings, title: &str) -> Result<()> {
    let fig = Figure {
        title: title.to_string(),
        runs: vec![Run { label: String::new(), trace }],
        theta_a: true,
        shade_modes: true,
        thresholds: sw.tau_levels(),
    };
    draw(&out.path("figure.png"), &fig)
}

/// Simulated against logged θ and pm1 for one log.
pub fn validation_figure(out: &mut Staged, stem: &str, file: &str, logged: &Trace, sim: &Trace) -> Result<()> {
    let fig = Figure {
        title: format!("{file}: simulated vs logged"),
        runs: vec![Run { label: "log".into(), trace: logged }, Run { label: "sim".into(), trace: sim }],
        theta_a: false,
        shade_modes: false,
        thresholds: None,
    };
    draw(&out.path(&format!("{stem}.png")), &fig)
}

/// Curves (label, points) on one chart, with markers when `marks`.
pub fn xy(path: &Path, title: &str, axes: (&str, &str), series: &[Series], marks: bool) -> Result<()> {
    let (x0, x1) = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    xy_on(path, title, axes, series, marks, x0..x1)
}

/// [`xy`] on a logarithmic x axis (every x > 0), from the decade below the smallest x to the one above the largest;
/// with no point at all, the decade from 1 to 10, empty.
pub fn xy_log_x(path: &Path, title: &str, axes: (&str, &str), series: &[Series], marks: bool) -> Result<()> {
    let (lo, hi) = series.iter().flat_map(|s| &s.1).fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (lo, hi) = if lo > hi { (1.0, 1.0) } else { (lo, hi) };
    anyhow::ensure!(lo > 0.0 && hi.is_finite(), "{}: a logarithmic axis needs x > 0, got {lo}", path.display());
    let (d0, d1) = (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0));
    xy_on(path, title, axes, series, marks, (10f64.powf(d0)..10f64.powf(d1)).log_scale())
}

fn xy_on<X>(path: &Path, title: &str, axes: (&str, &str), series: &[Series], marks: bool, x: X) -> Result<()>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    register_font();
    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (y0, y1) = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y0..y1)
        .map_err(err)?;
    c.configure_mesh().x_desc(axes.0).y_desc(axes.1).draw().map_err(err)?;
    for (i, (label, pts)) in series.iter().enumerate() {
        let col = COLORS[i % COLORS.len()].mix(if i < COLORS.len() { 1.0 } else { 0.45 }); // past the palette: paler
        c.draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))
            .map_err(err)?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], col.stroke_width(2)));
        if marks {
            c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled()))).map_err(err)?;
        }
    }
    c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A histogram of `values` in 20 bins.
pub fn histogram(path: &Path, title: &str, x_desc: &str, values: &[f64]) -> Result<()> {
    let (lo, hi) = range(values.iter().copied());
    let w = (hi - lo) / 20.0;
    let mut counts = [0usize; 20];
    for v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / w) as usize).min(19)] += 1;
    }
    let steps: Vec<(f64, f64)> = counts
        .iter()
        .enumerate()
        .flat_map(|(i, &n)| [(lo + i as f64 * w, n as f64), (lo + (i + 1) as f64 * w, n as f64)])
        .collect();
    xy(path, title, (x_desc, "trials"), &[("trials".into(), steps)], false)
}

/// Measured against simulated θ of one identification trial.
pub fn identification_trial(path: &Path, trial: &softsmart_ident::Trial, sim: &[f64], fit: f64) -> Result<()> {
    let t = trial.t.iter().copied();
    let series = [
        ("measured".to_string(), t.clone().zip(trial.theta.iter().copied()).collect()),
        ("simulated".to_string(), t.zip(sim.iter().copied()).collect()),
    ];
    xy(path, &format!("{}: fit {fit:.1} %", trial.file), ("t (s)", "θ (rad)"), &series, false)
}

/// Per-trial k, d, α (marks) with the mean and its 95 % interval (lines), one panel per parameter.
pub fn parameter_intervals(path: &Path, per: &[[f64; 3]], summary: &[softsmart_ident::Summary; 3]) -> Result<()> {
    let n = per.len() as f64 + 0.5;
    let series: Vec<(String, Vec<(f64, f64)>)> = ["k (N·m/rad)", "d (N·m·s/rad)", "α (N·m/MPa)"]
        .iter()
        .zip(summary)
        .enumerate()
        .flat_map(|(j, (name, s))| {
            let line = |v: f64| vec![(0.5, v), (n, v)];
            let pts = per.iter().enumerate().map(|(i, p)| (i as f64 + 1.0, p[j] / s.mean)).collect();
            let band = |v: f64| line(v / s.mean);
            [
                (format!("{name} / mean"), pts),
                (format!("{name} 95 % low"), band(s.mean - s.half_width_95)),
                (format!("{name} 95 % high"), band(s.mean + s.half_width_95)),
            ]
        })
        .collect();
    xy(path, "per-trial parameters over their mean, with the 95 % interval", ("trial", "value / mean"), &series, true)
}
