//! Line charts as PNG and SVG with plotters, drawing text with the font the repository ships
//! (`xtask/assets/DejaVuSans.ttf`, through ab_glyph) so that a fresh machine needs no system
//! font library.

use std::path::Path;
use std::sync::Once;

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// One curve.
pub struct Series<'a> {
    /// Legend label.
    pub name: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Colour index.
    pub color: usize,
}

/// A chart.
pub struct Chart<'a> {
    /// Title.
    pub title: &'a str,
    /// Axis labels.
    pub x_label: &'a str,
    /// y label.
    pub y_label: &'a str,
    /// Curves.
    pub series: Vec<Series<'a>>,
    /// Vertical markers `(x, label)` (e.g. the collision time).
    pub markers: Vec<(f64, &'a str)>,
    /// Logarithmic x and y axes (points with a non-positive coordinate are left out).
    pub log: bool,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(200, 40, 40),
    RGBColor(30, 90, 200),
    RGBColor(20, 150, 60),
    RGBColor(150, 60, 170),
    RGBColor(230, 140, 20),
    RGBColor(90, 90, 90),
];

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, chart: &Chart<'_>) -> anyhow::Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plotting: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let usable =
        |x: f64, y: f64| x.is_finite() && y.is_finite() && (!chart.log || (x > 0.0 && y > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &chart.series {
        for &(x, y) in &s.points {
            if usable(x, y) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = if chart.log { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
        (y0, y1) = if chart.log {
            (0.5 * y0.min(1.0), 2.0 * y1.max(1.0))
        } else {
            (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0)
        };
    }
    if chart.log {
        let (ylo, yhi) = (y0 / 1.3, y1 * 1.3);
        let mut builder = chart_builder(&root, chart);
        let c = builder
            .build_cartesian_2d((x0 / 1.1..x1 * 1.1).log_scale(), (ylo..yhi).log_scale())
            .map_err(err)?;
        fill(c, chart, ylo, yhi, &usable).map_err(err)?;
    } else {
        let pad = 0.05 * (y1 - y0);
        let mut builder = chart_builder(&root, chart);
        let c = builder
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(err)?;
        fill(c, chart, y0 - pad, y1 + pad, &usable).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

fn chart_builder<'c, DB: DrawingBackend>(
    root: &'c DrawingArea<DB, Shift>,
    chart: &Chart<'_>,
) -> ChartBuilder<'c, 'c, DB> {
    let mut b = ChartBuilder::on(root);
    b.caption(chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    b
}

/// Mesh, curves, markers and legend on a built chart (linear or logarithmic axes).
fn fill<'a, DB, X, Y>(
    mut c: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    chart: &Chart<'_>,
    y_lo: f64,
    y_hi: f64,
    usable: &dyn Fn(f64, f64) -> bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    c.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    for s in &chart.series {
        let color = COLORS[s.color % COLORS.len()];
        c.draw_series(LineSeries::new(
            s.points.iter().copied().filter(|(x, y)| usable(*x, *y)),
            color.stroke_width(2),
        ))?
        .label(s.name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    for &(x, label) in &chart.markers {
        c.draw_series(LineSeries::new(
            vec![(x, y_lo), (x, y_hi)],
            BLACK.mix(0.8).stroke_width(3),
        ))?
        .label(label)
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.8).stroke_width(3))
        });
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// Pixel size of every figure.
const SIZE: (u32, u32) = (1000, 520);

/// Writes `<stem>.png` and `<stem>.svg`.
///
/// The PNG is drawn into an RGB buffer and encoded with the `png` crate: plotters' own
/// file encoder goes through the `image` crate and its JPEG, BMP and GIF codecs, about 20 s
/// of the fresh clone's two-core build for one lossless format (docs/perf.md).
pub fn save(stem: &Path, chart: &Chart<'_>) -> anyhow::Result<()> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    draw(
        BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area(),
        chart,
    )?;
    write_png(&png, &rgb, SIZE)?;
    draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), chart)?;
    Ok(())
}

/// Encodes an 8-bit RGB buffer of `size` pixels as a PNG file.
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> anyhow::Result<()> {
    let file = std::fs::File::create(path)
        .map_err(|e| anyhow!("cannot create {}: {e}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Default);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(())
}
