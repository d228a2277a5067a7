//! Figures like the paper's: bird's-eye trajectories (Fig. 6) and errors against segment length
//! and speed (Fig. 5). Each is written as PNG and SVG.

use crate::kitti::{ErrorBin, KittiResult};
use crate::{Error, Result};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;
use vo_io::Se3;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // A font we ship cannot be invalid; if it were, text would be missing, not the plot.
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

type DrawResult<DB> = std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any backend (PNG and SVG from one description).
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Writes `base.png` and `base.svg`; returns both paths.
fn both(base: &Path, size: (u32, u32), fig: &impl Figure) -> Result<Vec<PathBuf>> {
    register_font();
    if let Some(dir) = base.parent() {
        std::fs::create_dir_all(dir).map_err(|e| vo_io::Error::io(dir, e))?;
    }
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    let fail = |p: &Path, e: String| Error::Plot {
        path: p.to_owned(),
        msg: e,
    };
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw(&root).map_err(|e| fail(&png, e.to_string()))?;
        root.present().map_err(|e| fail(&png, e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        fig.draw(&root).map_err(|e| fail(&svg, e.to_string()))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    Ok(vec![png, svg])
}

/// Bird's-eye view (x right, z forward) of the ground truth and estimates, equal axes.
pub fn trajectory(base: &Path, title: &str, gt: &[Se3], estimates: &[(&str, &[Se3])]) -> Result<Vec<PathBuf>> {
    let pts = |p: &[Se3]| p.iter().map(|q| (q.t[0], q.t[2])).collect::<Vec<_>>();
    let g = pts(gt);
    let es: Vec<(&str, Vec<(f64, f64)>)> = estimates.iter().map(|(n, p)| (*n, pts(p))).collect();
    let all = g.iter().chain(es.iter().flat_map(|(_, p)| p.iter()));
    let (mut x0, mut x1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, z) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        z0 = z0.min(z);
        z1 = z1.max(z);
    }
    let size = (900u32, 800u32);
    // Equal scale on both axes for the plotting area (roughly 800 x 680 px).
    let (cx, cz) = (0.5 * (x0 + x1), 0.5 * (z0 + z1));
    let half = 0.5 * ((x1 - x0) / 800.0).max((z1 - z0) / 680.0).max(1e-3) * 1.08;
    let fig = TrajectoryFigure {
        title,
        g,
        es,
        x: (cx - half * 800.0, cx + half * 800.0),
        z: (cz - half * 680.0, cz + half * 680.0),
    };
    both(base, size, &fig)
}

struct TrajectoryFigure<'a> {
    title: &'a str,
    g: Vec<(f64, f64)>,
    es: Vec<(&'a str, Vec<(f64, f64)>)>,
    x: (f64, f64),
    z: (f64, f64),
}

impl Figure for TrajectoryFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (title, g, es) = (self.title, &self.g, &self.es);
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(self.x.0..self.x.1, self.z.0..self.z.1)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("z [m]")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        chart
            .draw_series(LineSeries::new(g.iter().copied(), BLACK.stroke_width(2)))?
            .label("ground truth")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        for (k, (name, p)) in es.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(p.iter().copied(), c.stroke_width(2)))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        if let Some(&s) = g.first() {
            chart
                .draw_series(std::iter::once(Circle::new(s, 6, BLACK.filled())))?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        Ok(())
    }
}

/// Two panels: translation (%) and rotation (°/100 m) against `x` for each named result.
fn error_panels(
    base: &Path,
    title: &str,
    x_desc: &str,
    x_scale: f64,
    series: &[(&str, Vec<ErrorBin>)],
) -> Result<Vec<PathBuf>> {
    let xs: Vec<f64> = series
        .iter()
        .flat_map(|(_, b)| b.iter().map(|e| e.at * x_scale))
        .collect();
    let (xmin, xmax) = xs.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let (xmin, xmax) = if xs.is_empty() { (0.0, 1.0) } else { (xmin, xmax) };
    let pad = ((xmax - xmin) * 0.05).max(1.0);
    let top = |f: fn(&ErrorBin) -> f64| {
        series
            .iter()
            .flat_map(|(_, b)| b.iter().map(f))
            .fold(0.0f64, f64::max)
            .max(1e-6)
            * 1.15
    };
    let fig = ErrorFigure {
        title,
        x_desc,
        x_scale,
        series,
        x: (xmin - pad, xmax + pad),
        tmax: top(|b| b.t_rel_pct),
        rmax: top(|b| b.r_rel_deg_per_100m),
    };
    both(base, (1200, 500), &fig)
}

/// Which value of a bin a panel shows.
type Pick = fn(&ErrorBin) -> f64;

struct ErrorFigure<'a> {
    title: &'a str,
    x_desc: &'a str,
    x_scale: f64,
    series: &'a [(&'a str, Vec<ErrorBin>)],
    x: (f64, f64),
    tmax: f64,
    rmax: f64,
}

impl Figure for ErrorFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (title, x_desc, x_scale, series) = (self.title, self.x_desc, self.x_scale, self.series);
        let (tmax, rmax) = (self.tmax, self.rmax);
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let panels = root.split_evenly((1, 2));
        let specs: [(&str, f64, Pick); 2] = [
            ("translation error [%]", tmax, |b| b.t_rel_pct),
            ("rotation error [deg/100 m]", rmax, |b| b.r_rel_deg_per_100m),
        ];
        for (panel, (ydesc, ymax, pick)) in panels.iter().zip(specs) {
            let mut chart = ChartBuilder::on(panel)
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(self.x.0..self.x.1, 0.0..ymax)?;
            chart
                .configure_mesh()
                .x_desc(x_desc)
                .y_desc(ydesc)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?;
            let lines: Vec<(&str, Vec<(f64, f64)>)> = series
                .iter()
                .map(|(name, bins)| (*name, bins.iter().map(|b| (b.at * x_scale, pick(b))).collect()))
                .collect();
            draw_lines(&mut chart, &lines)?;
        }
        Ok(())
    }
}

/// Named polylines with dots, one colour each, and their legend.
fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    lines: &[(&str, Vec<(f64, f64)>)],
) -> DrawResult<DB> {
    for (k, (name, pts)) in lines.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// Fig. 5a/b: error against segment length.
pub fn error_vs_length(base: &Path, results: &[(&str, &KittiResult)]) -> Result<Vec<PathBuf>> {
    let s: Vec<(&str, Vec<ErrorBin>)> = results.iter().map(|(n, r)| (*n, r.by_length.clone())).collect();
    error_panels(base, "Error vs. path length", "path length [m]", 1.0, &s)
}

/// Fig. 5c/d: error against speed (km/h, as the devkit plots it).
pub fn error_vs_speed(base: &Path, results: &[(&str, &KittiResult)]) -> Result<Vec<PathBuf>> {
    let s: Vec<(&str, Vec<ErrorBin>)> = results.iter().map(|(n, r)| (*n, r.by_speed.clone())).collect();
    error_panels(base, "Error vs. speed", "speed [km/h]", 3.6, &s)
}

/// A training curve like the paper's Fig. 4: loss per epoch, training and validation.
pub fn loss_curve(base: &Path, train: &[f64], val: &[f64]) -> Result<Vec<PathBuf>> {
    let bins = |v: &[f64]| -> Vec<ErrorBin> {
        v.iter()
            .enumerate()
            .map(|(i, l)| ErrorBin {
                at: (i + 1) as f64,
                t_rel_pct: *l,
                r_rel_deg_per_100m: *l,
                segments: 1,
            })
            .collect()
    };
    let series = [("training", bins(train)), ("validation", bins(val))];
    let xs = train.len().max(val.len()).max(1) as f64;
    let top = train.iter().chain(val).cloned().fold(0.0f64, f64::max).max(1e-9) * 1.1;
    let fig = CurveFigure {
        series: &series,
        x: (0.5, xs + 0.5),
        ymax: top,
    };
    both(base, (900, 500), &fig)
}

struct CurveFigure<'a> {
    series: &'a [(&'a str, Vec<ErrorBin>)],
    x: (f64, f64),
    ymax: f64,
}

impl Figure for CurveFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Training and validation loss", ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(self.x.0..self.x.1, 0.0..self.ymax)?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss, eq. (5)")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let lines: Vec<(&str, Vec<(f64, f64)>)> = self
            .series
            .iter()
            .map(|(name, bins)| (*name, bins.iter().map(|b| (b.at, b.t_rel_pct)).collect()))
            .collect();
        draw_lines(&mut chart, &lines)
    }
}
