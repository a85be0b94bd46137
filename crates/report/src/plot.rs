//! A small SVG plotting module: line charts with nice ticks, labels, legends, grids of charts,
//! and an axonometric 3-D view. Hand-written SVG, no fonts or external crates needed.

use std::fmt::Write;

/// Colours of successive series (colour-blind-safe palette, Okabe and Ito 2008).
pub const PALETTE: [&str; 8] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442",
];

/// Font stack of every text element.
const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
/// Tick label font size (px).
const TICK_FONT_PX: f64 = 12.0;
/// Axis label font size (px).
const LABEL_FONT_PX: f64 = 13.0;
/// Title font size (px).
const TITLE_FONT_PX: f64 = 14.0;
/// Margins of a chart's plot area inside its cell: left, right, top, bottom (px).
const MARGIN_PX: [f64; 4] = [64.0, 16.0, 28.0, 44.0];
/// Wanted number of tick intervals on an axis.
const TICK_TARGET: usize = 6;

/// One polyline.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; empty for no legend entry.
    pub label: String,
    /// Points (x, y); non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    /// SVG colour.
    pub color: String,
    /// Dashed stroke (references, paths).
    pub dashed: bool,
    /// Mark the first point (a filled circle) and the last (a filled square).
    pub start_end: bool,
}

impl Series {
    /// A solid series in a palette colour.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, index: usize) -> Self {
        Self {
            label: label.into(),
            points,
            color: PALETTE[index % PALETTE.len()].to_string(),
            dashed: false,
            start_end: false,
        }
    }

    /// The same series with its start and end marked (trajectories).
    pub fn start_end(mut self) -> Self {
        self.start_end = true;
        self
    }

    /// The same series, dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    /// The same series in another colour.
    pub fn color(mut self, color: &str) -> Self {
        self.color = color.to_string();
        self
    }
}

/// A 2-D line chart.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Title above the plot area.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Same scale on both axes (maps, trajectories).
    pub equal_aspect: bool,
    /// Fixed y range instead of the data's.
    pub y_range: Option<(f64, f64)>,
    /// Show y increasing downward (depth).
    pub y_down: bool,
    /// Marked intervals of x (shaded, labelled at the top): disturbance windows, legs.
    pub x_spans: Vec<XSpan>,
}

/// A marked interval `[from, to]` of a chart's x axis; `from == to` draws a line (a leg start).
#[derive(Clone, Debug)]
pub struct XSpan {
    /// Start (x units).
    pub from: f64,
    /// End (x units).
    pub to: f64,
    /// Label at the top of the span (may be empty).
    pub label: String,
}

/// Nice tick positions covering `[lo, hi]` (1-2-5 steps), and the rounded range they span.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64, f64) {
    let (lo, hi) = if hi - lo > f64::EPSILON * hi.abs().max(1.0) {
        (lo, hi)
    } else {
        let pad = lo.abs().max(1.0) * 0.5;
        (lo - pad, hi + pad)
    };
    let raw = (hi - lo) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).floor();
    let last = (hi / step).ceil();
    let ticks: Vec<f64> = (0..=((last - first) as usize))
        .map(|k| (first + k as f64) * step)
        .map(|t| if t.abs() < step * 1e-9 { 0.0 } else { t })
        .collect();
    (ticks, first * step, last * step)
}

/// Most decimals a tick label gets: an f64 holds 17 significant digits.
const MAX_TICK_DECIMALS: i32 = 17;

/// Tick label without spurious digits.
fn tick_label(value: f64, step: f64) -> String {
    if !(step.is_finite() && step > 0.0) {
        // Ticks that collapsed to one value (a range below the values' resolution).
        return format!("{value}");
    }
    // As many decimals as the step itself has (2.5 -> 1, 0.25 -> 2, 200 -> 0, 1e-10 -> 10):
    // at least those of its leading digit, then more until the step is a whole number.
    let first = (-step.log10().floor()).clamp(0.0, MAX_TICK_DECIMALS as f64) as i32;
    let decimals = (first..=MAX_TICK_DECIMALS)
        .find(|&d| {
            let scaled = step * 10f64.powi(d);
            (scaled - scaled.round()).abs() < 1e-9 * scaled
        })
        .unwrap_or(first) as usize;
    format!("{value:.decimals$}")
}

/// Escapes text for SVG.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The finite range of a set of values, if any.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Thins a run of page points whose x never decreases (a time series) to at most four per
/// pixel column: the first, lowest, highest and last, in order. What is drawn is the same
/// to the pixel, and a million-sample series becomes a few thousand points instead of
/// tens of megabytes of SVG. Other runs (trajectories, which retrace their path over a long
/// mission) keep every k-th point, with k the smallest that leaves at most
/// [`MAX_TRAJECTORY_POINTS`].
fn thin_by_pixel_column(run: &mut Vec<(f64, f64)>) {
    if run.windows(2).any(|w| w[1].0 < w[0].0) {
        let stride = run.len().div_ceil(MAX_TRAJECTORY_POINTS).max(1);
        let last = run.last().copied();
        *run = run.iter().step_by(stride).copied().collect();
        if stride > 1 {
            run.extend(last);
        }
        return;
    }
    let mut kept: Vec<(f64, f64)> = Vec::with_capacity(run.len().min(4096));
    let mut start = 0;
    while start < run.len() {
        let column = run[start].0.floor();
        // At least one point per bucket, even for a NaN page coordinate (a range that
        // overflowed), which equals no column.
        let end = start
            + run[start..]
                .partition_point(|p| p.0.floor() == column)
                .max(1);
        let bucket = &run[start..end];
        let lowest = (0..bucket.len()).min_by(|&a, &b| bucket[a].1.total_cmp(&bucket[b].1));
        let highest = (0..bucket.len()).max_by(|&a, &b| bucket[a].1.total_cmp(&bucket[b].1));
        let mut picks = [
            0,
            lowest.unwrap_or(0),
            highest.unwrap_or(0),
            bucket.len() - 1,
        ];
        picks.sort_unstable();
        for (k, &i) in picks.iter().enumerate() {
            if k == 0 || picks[k - 1] != i {
                kept.push(bucket[i]);
            }
        }
        start = end;
    }
    *run = kept;
}

/// Most points a trajectory's polyline keeps (about 12 bytes each in the SVG).
const MAX_TRAJECTORY_POINTS: usize = 20_000;

/// Appends a polyline, breaking it at non-finite points.
fn polyline(
    svg: &mut String,
    points: impl Iterator<Item = Option<(f64, f64)>>,
    color: &str,
    dashed: bool,
) {
    let dash = if dashed {
        " stroke-dasharray=\"6 4\""
    } else {
        ""
    };
    let mut run: Vec<(f64, f64)> = Vec::new();
    let flush = |run: &mut Vec<(f64, f64)>, svg: &mut String| {
        thin_by_pixel_column(run);
        if run.len() >= 2 {
            // Points closer than MIN_STEP_PX to the last one kept add nothing visible.
            let mut text = String::new();
            let mut last: Option<(f64, f64)> = None;
            for (k, &(x, y)) in run.iter().enumerate() {
                let far = last.is_none_or(|(lx, ly)| (x - lx).hypot(y - ly) >= MIN_STEP_PX);
                if far || k == run.len() - 1 {
                    let _ = write!(text, "{x:.1},{y:.1} ");
                    last = Some((x, y));
                }
            }
            let _ = writeln!(
                svg,
                "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"1.6\" stroke-linejoin=\"round\"{dash} points=\"{}\"/>",
                text.trim_end()
            );
        }
        run.clear();
    };
    for point in points {
        match point {
            Some(p) => run.push(p),
            None => flush(&mut run, svg),
        }
    }
    flush(&mut run, svg);
}

/// An open circle at the end of a reference line, so that a fixed setpoint (a line of one
/// repeated point) still shows.
fn end_marker(svg: &mut String, (x, y): (f64, f64), color: &str) {
    let _ = writeln!(
        svg,
        "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"none\" stroke=\"{color}\" stroke-width=\"1.6\"/>"
    );
}

/// A filled circle at a line's start and a filled square at its end.
fn start_end_markers(svg: &mut String, start: (f64, f64), end: (f64, f64), color: &str) {
    let _ = writeln!(
        svg,
        "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{color}\"/>\n<rect x=\"{:.1}\" y=\"{:.1}\" width=\"8\" height=\"8\" fill=\"{color}\"/>",
        start.0,
        start.1,
        end.0 - 4.0,
        end.1 - 4.0
    );
}

/// Colour of marked x intervals (disturbance windows, legs).
const SPAN_COLOR: &str = "#999999";

/// Smallest distance between kept polyline vertices (px).
const MIN_STEP_PX: f64 = 0.5;

/// Text element.
fn text(svg: &mut String, x: f64, y: f64, size: f64, anchor: &str, extra: &str, content: &str) {
    let _ = writeln!(
        svg,
        "<text x=\"{x:.1}\" y=\"{y:.1}\" font-family=\"{FONT}\" font-size=\"{size}\" text-anchor=\"{anchor}\"{extra}>{}</text>",
        escape(content)
    );
}

impl Chart {
    /// Draws the chart into the cell with top-left corner (x0, y0) and the given size (px).
    fn draw(&self, svg: &mut String, x0: f64, y0: f64, width: f64, height: f64) {
        let [ml, mr, mt, mb] = MARGIN_PX;
        let (mut px0, mut py0) = (x0 + ml, y0 + mt);
        let (mut pw, mut ph) = (width - ml - mr, height - mt - mb);
        let points = || self.series.iter().flat_map(|s| s.points.iter());
        let (xlo, xhi) = range(points().map(|p| p.0)).unwrap_or((0.0, 1.0));
        let (ylo, yhi) = self
            .y_range
            .or_else(|| range(points().map(|p| p.1)))
            .unwrap_or((0.0, 1.0));
        let (mut xt, mut xa, mut xb) = nice_ticks(xlo, xhi, TICK_TARGET);
        let (mut yt, mut ya, mut yb) = nice_ticks(ylo, yhi, TICK_TARGET);
        let inside = |ticks: Vec<f64>, lo: f64, hi: f64| {
            let eps = 1e-9 * (hi - lo);
            ticks
                .into_iter()
                .filter(|t| *t >= lo - eps && *t <= hi + eps)
                .collect::<Vec<f64>>()
        };
        if !self.equal_aspect && xhi > xlo {
            // Time axes end where the data ends.
            (xa, xb) = (xlo, xhi);
            xt = inside(xt, xa, xb);
        }
        if let Some((lo, hi)) = self.y_range.filter(|(lo, hi)| hi > lo) {
            (ya, yb) = (lo, hi);
            yt = inside(yt, ya, yb);
        }
        if self.equal_aspect {
            // Widen the narrower range so one metre is the same length on both axes.
            let scale = ((xb - xa) / pw).max((yb - ya) / ph);
            let (cx, cy) = ((xa + xb) / 2.0, (ya + yb) / 2.0);
            let (hx, hy) = (scale * pw / 2.0, scale * ph / 2.0);
            (xt, xa, xb) = nice_ticks(cx - hx, cx + hx, TICK_TARGET);
            (yt, ya, yb) = nice_ticks(cy - hy, cy + hy, TICK_TARGET);
            let scale = ((xb - xa) / pw).max((yb - ya) / ph);
            let (npw, nph) = ((xb - xa) / scale, (yb - ya) / scale);
            px0 += (pw - npw) / 2.0;
            py0 += (ph - nph) / 2.0;
            pw = npw;
            ph = nph;
        }
        let sx = |x: f64| px0 + (x - xa) / (xb - xa) * pw;
        let sy = |y: f64| {
            let f = (y - ya) / (yb - ya);
            if self.y_down {
                py0 + f * ph
            } else {
                py0 + ph - f * ph
            }
        };
        // Grid and ticks.
        let xstep = xt.get(1).map_or(1.0, |t| t - xt[0]);
        let ystep = yt.get(1).map_or(1.0, |t| t - yt[0]);
        for &t in &xt {
            let x = sx(t);
            let _ = writeln!(svg, "<line x1=\"{x:.1}\" y1=\"{py0:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#e0e0e0\"/>", py0 + ph);
            text(
                svg,
                x,
                py0 + ph + 16.0,
                TICK_FONT_PX,
                "middle",
                "",
                &tick_label(t, xstep),
            );
        }
        for &t in &yt {
            let y = sy(t);
            let _ = writeln!(svg, "<line x1=\"{px0:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#e0e0e0\"/>", px0 + pw);
            text(
                svg,
                px0 - 6.0,
                y + 4.0,
                TICK_FONT_PX,
                "end",
                "",
                &tick_label(t, ystep),
            );
        }
        let _ = writeln!(svg, "<rect x=\"{px0:.1}\" y=\"{py0:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\" fill=\"none\" stroke=\"#333\"/>");
        // Data, clipped to the plot area.
        let clip = format!("clip{}", svg.len());
        let _ = writeln!(svg, "<clipPath id=\"{clip}\"><rect x=\"{px0:.1}\" y=\"{py0:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\"/></clipPath><g clip-path=\"url(#{clip})\">");
        for span in self
            .x_spans
            .iter()
            .filter(|s| s.from.is_finite() && s.to.is_finite())
        {
            let (a, b) = (sx(span.from), sx(span.to.max(span.from)));
            if b - a < 1.0 {
                let _ = writeln!(svg, "<line x1=\"{a:.1}\" y1=\"{py0:.1}\" x2=\"{a:.1}\" y2=\"{:.1}\" stroke=\"{SPAN_COLOR}\" stroke-dasharray=\"2 3\"/>", py0 + ph);
            } else {
                let _ = writeln!(svg, "<rect x=\"{a:.1}\" y=\"{py0:.1}\" width=\"{:.1}\" height=\"{ph:.1}\" fill=\"{SPAN_COLOR}\" fill-opacity=\"0.18\"/>", b - a);
            }
            if !span.label.is_empty() {
                text(
                    svg,
                    a + 3.0,
                    py0 + 12.0,
                    TICK_FONT_PX - 2.0,
                    "start",
                    " fill=\"#555\"",
                    &span.label,
                );
            }
        }
        for s in &self.series {
            let pts = s
                .points
                .iter()
                .map(|&(x, y)| (x.is_finite() && y.is_finite()).then(|| (sx(x), sy(y))));
            polyline(svg, pts, &s.color, s.dashed);
            if s.dashed && !s.label.is_empty() {
                let last = s
                    .points
                    .iter()
                    .rev()
                    .find(|(x, y)| x.is_finite() && y.is_finite());
                if let Some(&(x, y)) = last {
                    end_marker(svg, (sx(x), sy(y)), &s.color);
                }
            }
            if s.start_end {
                let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
                let first = s.points.iter().find(finite);
                let last = s.points.iter().rev().find(finite);
                if let (Some(&(x0, y0)), Some(&(x1, y1))) = (first, last) {
                    start_end_markers(svg, (sx(x0), sy(y0)), (sx(x1), sy(y1)), &s.color);
                }
            }
        }
        let _ = writeln!(svg, "</g>");
        // Labels.
        text(
            svg,
            px0 + pw / 2.0,
            py0 + ph + 36.0,
            LABEL_FONT_PX,
            "middle",
            "",
            &self.x_label,
        );
        let (lx, ly) = (px0 - 48.0, py0 + ph / 2.0);
        text(
            svg,
            lx,
            ly,
            LABEL_FONT_PX,
            "middle",
            &format!(" transform=\"rotate(-90 {lx:.1} {ly:.1})\""),
            &self.y_label,
        );
        text(
            svg,
            px0 + pw / 2.0,
            y0 + 18.0,
            TITLE_FONT_PX,
            "middle",
            " font-weight=\"bold\"",
            &self.title,
        );
        // The legend goes in the corner of the plot area that hides the fewest data points.
        let (lw, lh) = legend_size(&self.series);
        let corners = [
            (px0 + pw - 8.0 - lw, py0 + 8.0),
            (px0 + 8.0, py0 + 8.0),
            (px0 + pw - 8.0 - lw, py0 + ph - 8.0 - lh),
            (px0 + 8.0, py0 + ph - 8.0 - lh),
        ];
        let hidden = |&(left, top): &(f64, f64)| {
            points()
                .filter(|&&(x, y)| {
                    let (px, py) = (sx(x), sy(y));
                    px >= left && px <= left + lw && py >= top && py <= top + lh
                })
                .count()
        };
        let best = corners
            .iter()
            .min_by_key(|c| hidden(c))
            .copied()
            .unwrap_or(corners[0]);
        legend(svg, &self.series, best.0, best.1);
    }
}

/// Width and height of the legend box of these series (px); zero when no series has a label.
fn legend_size(series: &[Series]) -> (f64, f64) {
    let entries = series.iter().filter(|s| !s.label.is_empty());
    let count = entries.clone().count();
    let longest = entries.map(|s| s.label.chars().count()).max().unwrap_or(0);
    if count == 0 {
        return (0.0, 0.0);
    }
    (
        34.0 + longest as f64 * TICK_FONT_PX * 0.6,
        LEGEND_ROW_PX * count as f64 + 6.0,
    )
}

/// Height of one legend entry (px).
const LEGEND_ROW_PX: f64 = 17.0;

/// A legend box with its top-left corner at (left, top).
fn legend(svg: &mut String, series: &[Series], left: f64, top: f64) {
    let entries: Vec<&Series> = series.iter().filter(|s| !s.label.is_empty()).collect();
    if entries.is_empty() {
        return;
    }
    let (width, height) = legend_size(series);
    let row = LEGEND_ROW_PX;
    let _ = writeln!(
        svg,
        "<rect x=\"{left:.1}\" y=\"{top:.1}\" width=\"{width:.1}\" height=\"{height:.1}\" fill=\"white\" fill-opacity=\"0.85\" stroke=\"#999\"/>"
    );
    for (k, s) in entries.iter().enumerate() {
        let y = top + 12.0 + row * k as f64;
        let dash = if s.dashed {
            " stroke-dasharray=\"6 4\""
        } else {
            ""
        };
        let _ = writeln!(
            svg,
            "<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-width=\"2\"{dash}/>",
            left + 5.0,
            left + 25.0,
            s.color
        );
        text(
            svg,
            left + 29.0,
            y + 4.0,
            TICK_FONT_PX,
            "start",
            "",
            &s.label,
        );
    }
}

/// Wraps drawn content into an SVG document.
/// An SVG document of `width` px holding `body` (`body_height` px) under the title. A second
/// line of the title (after `\n`) is a subtitle, what the scenario is, wrapped to the width.
fn document(width: f64, body_height: f64, title: &str, body: &str) -> String {
    let (main, subtitle) = title_lines(title, width);
    let top = if title.is_empty() {
        0.0
    } else {
        FIGURE_TITLE_PX + SUBTITLE_PX * subtitle.len() as f64
    };
    let height = body_height + top;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    if let Some(main) = main {
        let bold = " font-weight=\"bold\"";
        text(
            &mut svg,
            width / 2.0,
            22.0,
            TITLE_FONT_PX + 2.0,
            "middle",
            bold,
            main,
        );
    }
    for (k, line) in subtitle.iter().enumerate() {
        let y = 42.0 + SUBTITLE_PX * k as f64;
        text(
            &mut svg,
            width / 2.0,
            y,
            TICK_FONT_PX,
            "middle",
            " fill=\"#555\"",
            line,
        );
    }
    let _ = writeln!(
        svg,
        "<g transform=\"translate(0 {top})\">\n{body}</g>\n</svg>"
    );
    svg
}

/// Height taken by a figure title (px).
const FIGURE_TITLE_PX: f64 = 32.0;
/// Height added by each subtitle line (px).
const SUBTITLE_PX: f64 = 18.0;
/// Side margin a subtitle line keeps (px).
const SUBTITLE_MARGIN_PX: f64 = 24.0;

/// The title's first line and its subtitle broken at spaces into lines that fit `width`.
fn title_lines(title: &str, width: f64) -> (Option<&str>, Vec<String>) {
    let mut lines = title.lines();
    let main = lines.next();
    let mut wrapped: Vec<String> = Vec::new();
    for word in lines.flat_map(str::split_whitespace) {
        match wrapped.last_mut() {
            Some(line)
                if text_width_px(&format!("{line} {word}")) <= width - 2.0 * SUBTITLE_MARGIN_PX =>
            {
                line.push(' ');
                line.push_str(word);
            }
            _ => wrapped.push(word.to_string()),
        }
    }
    (main, wrapped)
}

/// Renders charts on a grid of `columns` columns, each cell `cell` = (width, height) px.
pub fn grid(title: &str, charts: &[Chart], columns: usize, cell: (f64, f64)) -> String {
    let columns = columns.max(1);
    let rows = charts.len().div_ceil(columns);
    let mut body = String::new();
    for (k, chart) in charts.iter().enumerate() {
        let (c, r) = (k % columns, k / columns);
        chart.draw(
            &mut body,
            c as f64 * cell.0,
            r as f64 * cell.1,
            cell.0,
            cell.1,
        );
    }
    document(columns as f64 * cell.0, rows as f64 * cell.1, title, &body)
}

/// A 3-D line in space: points (x, y, z).
#[derive(Clone, Debug)]
pub struct Series3 {
    /// Legend text.
    pub label: String,
    /// Points (x, y, z).
    pub points: Vec<[f64; 3]>,
    /// SVG colour.
    pub color: String,
    /// Dashed stroke.
    pub dashed: bool,
}

/// An axonometric view of 3-D lines inside their labelled bounding box. Axis `k` of the data
/// is drawn with direction `AXES_2D[k]`; `labels` are the three axis labels; `flip_z` draws
/// larger z lower (NED depth).
pub fn view_3d(
    title: &str,
    series: &[Series3],
    labels: [&str; 3],
    flip_z: bool,
    size: (f64, f64),
) -> String {
    let all = || series.iter().flat_map(|s| s.points.iter());
    let mut lo = [0.0; 3];
    let mut hi = [1.0; 3];
    let mut ticks: [Vec<f64>; 3] = Default::default();
    for k in 0..3 {
        // The box hugs the data (with a small margin); the ticks are the round values in it.
        let (a, b) = range(all().map(|p| p[k])).unwrap_or((0.0, 1.0));
        let (a, b) = if b - a > 1e-9 {
            (a, b)
        } else {
            (a - 0.5, b + 0.5)
        };
        let pad = 0.03 * (b - a);
        (lo[k], hi[k]) = (a - pad, b + pad);
        let (t, _, _) = nice_ticks(lo[k], hi[k], 5);
        ticks[k] = t
            .into_iter()
            .filter(|t| *t >= lo[k] && *t <= hi[k])
            .collect();
    }
    // Unit directions on the page of the three axes (y of the page grows downward).
    let (c30, s30) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let zsign = if flip_z { 1.0 } else { -1.0 };
    let dirs = [(c30, s30), (-c30, s30), (0.0, zsign)];
    // Normalised coordinates so the box keeps the data's horizontal aspect; z gets a third of
    // the horizontal size whatever its range, so a shallow path stays visible.
    let horiz = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let scale_k = [1.0 / horiz, 1.0 / horiz, 0.35 / (hi[2] - lo[2])];
    let raw = |p: [f64; 3]| {
        let n: Vec<f64> = (0..3).map(|k| (p[k] - lo[k]) * scale_k[k]).collect();
        (
            n[0] * dirs[0].0 + n[1] * dirs[1].0 + n[2] * dirs[2].0,
            n[0] * dirs[0].1 + n[1] * dirs[1].1 + n[2] * dirs[2].1,
        )
    };
    let corners: Vec<(f64, f64)> = (0..8)
        .map(|m| raw([0, 1, 2].map(|k| if m >> k & 1 == 1 { hi[k] } else { lo[k] })))
        .collect();
    let (bx0, bx1) = range(corners.iter().map(|c| c.0)).unwrap_or((0.0, 1.0));
    let (by0, by1) = range(corners.iter().map(|c| c.1)).unwrap_or((0.0, 1.0));
    let margin = 90.0;
    let s = ((size.0 - 2.0 * margin) / (bx1 - bx0)).min((size.1 - 2.0 * margin) / (by1 - by0));
    let ox = margin + ((size.0 - 2.0 * margin) - s * (bx1 - bx0)) / 2.0 - s * bx0;
    let oy = margin + ((size.1 - 2.0 * margin) - s * (by1 - by0)) / 2.0 - s * by0;
    let page = |p: [f64; 3]| {
        let (x, y) = raw(p);
        (ox + s * x, oy + s * y)
    };
    let mut body = String::new();
    // The three back faces' edges from the far corner, and ticks along three front edges.
    let corner = |m: usize| [0, 1, 2].map(|k| if m >> k & 1 == 1 { hi[k] } else { lo[k] });
    // The hidden corner is the one farthest from the viewer: low x, low y, deepest/back z.
    let back = if flip_z { 0b100 } else { 0b000 };
    for m in 0..8usize {
        for k in 0..3 {
            let n = m ^ (1 << k);
            if n > m {
                let (a, b) = (page(corner(m)), page(corner(n)));
                let near_back = m == back || n == back;
                let color = if near_back { "#bbb" } else { "#666" };
                let _ = writeln!(body, "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\"/>", a.0, a.1, b.0, b.1);
            }
        }
    }
    // Ticks: x along the edge at y = hi, z front; y along x = hi; z along the x = hi, y = lo edge.
    let zfront = if flip_z { lo[2] } else { hi[2] };
    let zfront = if flip_z { hi[2] } else { zfront };
    let base: [[f64; 3]; 3] = [
        [lo[0], hi[1], zfront],
        [hi[0], lo[1], zfront],
        [hi[0], lo[1], lo[2]],
    ];
    let offset = [(0.0, 18.0), (0.0, 18.0), (10.0, 4.0)];
    for k in 0..3 {
        let step = ticks[k].get(1).map_or(1.0, |t| t - ticks[k][0]);
        for &t in &ticks[k] {
            let mut p = base[k];
            p[k] = t;
            let (x, y) = page(p);
            let _ = writeln!(
                body,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"1.5\" fill=\"#333\"/>"
            );
            let anchor = if k == 2 { "start" } else { "middle" };
            text(
                &mut body,
                x + offset[k].0,
                y + offset[k].1,
                TICK_FONT_PX,
                anchor,
                "",
                &tick_label(t, step),
            );
        }
        let mut mid = base[k];
        mid[k] = (lo[k] + hi[k]) / 2.0;
        let (x, y) = page(mid);
        let shift = [(-36.0, 44.0), (36.0, 44.0), (44.0, 4.0)];
        text(
            &mut body,
            x + shift[k].0,
            y + shift[k].1,
            LABEL_FONT_PX,
            if k == 2 { "start" } else { "middle" },
            "",
            labels[k],
        );
    }
    for sr in series {
        let pts = sr
            .points
            .iter()
            .map(|&p| p.iter().all(|v| v.is_finite()).then(|| page(p)));
        polyline(&mut body, pts, &sr.color, sr.dashed);
        let finite = |p: &&[f64; 3]| p.iter().all(|v| v.is_finite());
        let (first, last) = (
            sr.points.iter().find(finite),
            sr.points.iter().rev().find(finite),
        );
        if let (Some(&first), Some(&last)) = (first, last) {
            if sr.dashed {
                end_marker(&mut body, page(last), &sr.color);
            } else {
                start_end_markers(&mut body, page(first), page(last), &sr.color);
            }
        }
    }
    let flat: Vec<Series> = series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            points: vec![],
            color: s.color.clone(),
            dashed: s.dashed,
            start_end: false,
        })
        .collect();
    let (lw, _) = legend_size(&flat);
    legend(&mut body, &flat, size.0 - 10.0 - lw, 10.0);
    document(size.0, size.1, title, &body)
}

/// Colour stops of the sequential scale of heat maps, low to high: the five anchor colours
/// of viridis (van der Walt and Smith, CC0), perceptually uniform and colour-blind safe.
const HEAT_STOPS: [[u8; 3]; 5] = [
    [0x44, 0x01, 0x54],
    [0x3b, 0x52, 0x8b],
    [0x21, 0x91, 0x8c],
    [0x5e, 0xc9, 0x62],
    [0xfd, 0xe7, 0x25],
];
/// Fill of heat-map cells without a value.
const MISSING_COLOR: &str = "#d0d0d0";
/// Margins of a heat map's plot area inside its cell: left, right (colour bar or legend),
/// top, bottom (px).
const HEAT_MARGIN_PX: [f64; 4] = [64.0, 124.0, 28.0, 44.0];
/// Width of a colour bar and side of a legend swatch (px).
const SWATCH_PX: f64 = 14.0;
/// Gap between the plot area and the colour bar or legend (px).
const BAR_GAP_PX: f64 = 12.0;
/// Wanted number of tick intervals on a colour bar.
const BAR_TICK_TARGET: usize = 5;

/// A heat map: one value per cell of a rectangular grid, colour-coded with a colour bar.
#[derive(Clone, Debug, Default)]
pub struct HeatMap {
    /// Title above the plot area.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Cell centres along x, increasing (cell edges lie halfway between them).
    pub x: Vec<f64>,
    /// Cell centres along y, increasing.
    pub y: Vec<f64>,
    /// Cell values, `values[ix * y.len() + iy]`; `None` (or a non-finite value) is drawn in
    /// the missing colour.
    pub values: Vec<Option<f64>>,
    /// Colour-bar label, with unit.
    pub value_label: String,
    /// Colour by log10 of the value (for quantities spanning decades); values <= 0 are drawn
    /// as missing.
    pub log_scale: bool,
    /// Legend text of the missing colour (shown when a cell has no value).
    pub missing_label: String,
}

/// A map of categories: one category (or none) per cell, with a legend.
#[derive(Clone, Debug, Default)]
pub struct CategoryMap {
    /// Title above the plot area.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Cell centres along x, increasing.
    pub x: Vec<f64>,
    /// Cell centres along y, increasing.
    pub y: Vec<f64>,
    /// Category index per cell, `cells[ix * y.len() + iy]`; `None` is drawn missing.
    pub cells: Vec<Option<usize>>,
    /// Label and SVG colour of each category.
    pub categories: Vec<(String, String)>,
    /// Legend text of the missing colour (shown when a cell has no category).
    pub missing_label: String,
}

/// One panel of a [`panels`] figure.
#[derive(Clone, Debug)]
pub enum Panel {
    /// A heat map with its colour bar.
    Heat(HeatMap),
    /// A category map with its legend.
    Categories(CategoryMap),
}

/// Cell edges around increasing centres: halfway between neighbours, and half a spacing
/// beyond the ends (a unit cell for a single centre).
fn cell_edges(centres: &[f64]) -> Vec<f64> {
    match centres {
        [] => vec![0.0, 1.0],
        [c] => vec![c - 0.5, c + 0.5],
        _ => {
            let n = centres.len();
            let mut edges = vec![centres[0] - (centres[1] - centres[0]) / 2.0];
            edges.extend(centres.windows(2).map(|w| (w[0] + w[1]) / 2.0));
            edges.push(centres[n - 1] + (centres[n - 1] - centres[n - 2]) / 2.0);
            edges
        }
    }
}

/// The colour of `f` in [0, 1] on the heat scale (clamped), as `#rrggbb`.
fn heat_color(f: f64) -> String {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let scaled = f * (HEAT_STOPS.len() - 1) as f64;
    let k = (scaled.floor() as usize).min(HEAT_STOPS.len() - 2);
    let t = scaled - k as f64;
    let (a, b) = (HEAT_STOPS[k], HEAT_STOPS[k + 1]);
    let mix = |i: usize| (f64::from(a[i]) + t * (f64::from(b[i]) - f64::from(a[i]))).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(0), mix(1), mix(2))
}

/// Width of text in the tick font (px), estimated from its length (no font metrics here).
fn text_width_px(text: &str) -> f64 {
    text.chars().count() as f64 * TICK_FONT_PX * 0.6
}

impl Panel {
    /// Room the panel needs right of its plot area (px): its colour bar or its legend.
    fn right_margin_px(&self) -> f64 {
        match self {
            Panel::Heat(_) => HEAT_MARGIN_PX[1],
            Panel::Categories(map) => {
                let labels = map.categories.iter().map(|(label, _)| label.as_str());
                let longest = labels
                    .chain([map.missing_label.as_str()])
                    .map(text_width_px)
                    .fold(0.0, f64::max);
                (BAR_GAP_PX + SWATCH_PX + 5.0 + longest + 8.0).max(HEAT_MARGIN_PX[1])
            }
        }
    }
}

/// What every map panel draws the same way: cells, frame, ticks, axis labels, title.
struct MapFrame<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x_edges: Vec<f64>,
    y_edges: Vec<f64>,
}

impl<'a> MapFrame<'a> {
    /// The frame of a map whose cells are centred on the grid values `x`, `y`.
    fn new(title: &'a str, x_label: &'a str, y_label: &'a str, x: &[f64], y: &[f64]) -> Self {
        Self {
            title,
            x_label,
            y_label,
            x_edges: cell_edges(x),
            y_edges: cell_edges(y),
        }
    }

    /// Page position of data (x, y) in the area (left, top, side).
    fn page(&self, (left, top, side): (f64, f64, f64), x: f64, y: f64) -> (f64, f64) {
        let (xa, xb) = (self.x_edges[0], self.x_edges[self.x_edges.len() - 1]);
        let (ya, yb) = (self.y_edges[0], self.y_edges[self.y_edges.len() - 1]);
        (
            left + (x - xa) / (xb - xa) * side,
            top + side - (y - ya) / (yb - ya) * side,
        )
    }

    /// Draws the cells with their fills (`None`: missing); they tile the area.
    fn cells(&self, svg: &mut String, area: (f64, f64, f64), fills: &[Option<String>]) {
        let ny = self.y_edges.len() - 1;
        // Edges on whole pixels, shared by neighbours: no anti-aliasing seams between cells.
        let _ = writeln!(svg, "<g shape-rendering=\"crispEdges\">");
        for (ix, column) in fills.chunks(ny).enumerate() {
            // One rectangle per run of equal fills up the column (category maps are mostly
            // runs), which keeps the file small.
            let mut start = 0;
            while start < column.len() {
                let fill = &column[start];
                let end = (start..column.len())
                    .find(|&iy| column[iy] != *fill)
                    .unwrap_or(column.len());
                let (xl, yt) = self.page(area, self.x_edges[ix], self.y_edges[end]);
                let (xr, yb) = self.page(area, self.x_edges[ix + 1], self.y_edges[start]);
                let (xl, yt, xr, yb) = (xl.round(), yt.round(), xr.round(), yb.round());
                let fill = fill.as_deref().unwrap_or(MISSING_COLOR);
                let _ = writeln!(
                    svg,
                    "<rect x=\"{xl}\" y=\"{yt}\" width=\"{}\" height=\"{}\" fill=\"{fill}\"/>",
                    xr - xl,
                    yb - yt
                );
                start = end;
            }
        }
        let _ = writeln!(svg, "</g>");
    }

    /// Frame, ticks, axis labels and title; `y0` is the top of the cell.
    fn axes(&self, svg: &mut String, area: (f64, f64, f64), y0: f64) {
        let (left, top, side) = area;
        let inside = |edges: &[f64]| {
            let (lo, hi) = (edges[0], edges[edges.len() - 1]);
            let (ticks, _, _) = nice_ticks(lo, hi, TICK_TARGET);
            let step = ticks.get(1).map_or(1.0, |t| t - ticks[0]);
            let eps = 1e-9 * (hi - lo);
            let kept: Vec<f64> = ticks
                .into_iter()
                .filter(|t| *t >= lo - eps && *t <= hi + eps)
                .collect();
            (kept, step)
        };
        let (xt, xstep) = inside(&self.x_edges);
        let (yt, ystep) = inside(&self.y_edges);
        let y_any = self.y_edges[0];
        let x_any = self.x_edges[0];
        for t in xt {
            let (x, _) = self.page(area, t, y_any);
            let _ = writeln!(
                svg,
                "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#333\"/>",
                top + side,
                top + side + 4.0
            );
            text(
                svg,
                x,
                top + side + 16.0,
                TICK_FONT_PX,
                "middle",
                "",
                &tick_label(t, xstep),
            );
        }
        for t in yt {
            let (_, y) = self.page(area, x_any, t);
            let _ = writeln!(
                svg,
                "<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{left:.1}\" y2=\"{y:.1}\" stroke=\"#333\"/>",
                left - 4.0
            );
            text(
                svg,
                left - 6.0,
                y + 4.0,
                TICK_FONT_PX,
                "end",
                "",
                &tick_label(t, ystep),
            );
        }
        let _ = writeln!(svg, "<rect x=\"{left:.1}\" y=\"{top:.1}\" width=\"{side:.1}\" height=\"{side:.1}\" fill=\"none\" stroke=\"#333\"/>");
        text(
            svg,
            left + side / 2.0,
            top + side + 36.0,
            LABEL_FONT_PX,
            "middle",
            "",
            self.x_label,
        );
        let (lx, ly) = (left - 48.0, top + side / 2.0);
        text(
            svg,
            lx,
            ly,
            LABEL_FONT_PX,
            "middle",
            &format!(" transform=\"rotate(-90 {lx:.1} {ly:.1})\""),
            self.y_label,
        );
        text(
            svg,
            left + side / 2.0,
            y0 + 18.0,
            TITLE_FONT_PX,
            "middle",
            " font-weight=\"bold\"",
            self.title,
        );
    }
}

/// A legend swatch with its label, top-left corner at (left, top).
fn swatch(svg: &mut String, left: f64, top: f64, color: &str, label: &str) {
    let _ = writeln!(
        svg,
        "<rect x=\"{left:.1}\" y=\"{top:.1}\" width=\"{SWATCH_PX}\" height=\"{SWATCH_PX}\" fill=\"{color}\" stroke=\"#999\"/>"
    );
    text(
        svg,
        left + SWATCH_PX + 5.0,
        top + SWATCH_PX - 2.0,
        TICK_FONT_PX,
        "start",
        "",
        label,
    );
}

/// Colour-bar ticks over [lo, hi] (of log10 values when `log`): decades (with 2 and 5 when
/// the range spans at most two) on a log bar that spans one, round values otherwise.
/// Returns (position in bar units, label).
fn bar_ticks(lo: f64, hi: f64, log: bool) -> Vec<(f64, String)> {
    let eps = 1e-9 * (hi - lo).abs().max(f64::MIN_POSITIVE);
    let within = |p: f64| p >= lo - eps && p <= hi + eps;
    if log && hi - lo >= 1.0 {
        let mantissas: &[f64] = if hi - lo <= 2.0 {
            &[1.0, 2.0, 5.0]
        } else {
            &[1.0]
        };
        let mut ticks = Vec::new();
        for decade in (lo.floor() as i32)..=(hi.ceil() as i32) {
            for m in mantissas {
                let value = m * 10f64.powi(decade);
                let p = value.log10();
                if within(p) {
                    ticks.push((p, tick_label(value, 10f64.powi(decade))));
                }
            }
        }
        return ticks;
    }
    let (vlo, vhi) = if log {
        (10f64.powf(lo), 10f64.powf(hi))
    } else {
        (lo, hi)
    };
    let (ticks, _, _) = nice_ticks(vlo, vhi, BAR_TICK_TARGET);
    let step = ticks.get(1).map_or(1.0, |t| t - ticks[0]);
    ticks
        .into_iter()
        .filter(|&t| !log || t > 0.0)
        .map(|t| (if log { t.log10() } else { t }, tick_label(t, step)))
        .filter(|(p, _)| within(*p))
        .collect()
}

impl HeatMap {
    /// Draws the heat map in the square plot area (left, top, side) px, its colour bar to the
    /// right; `y0` is the top of its cell.
    fn draw(&self, svg: &mut String, area: (f64, f64, f64), y0: f64) {
        let (left, top, side) = area;
        let frame = MapFrame::new(&self.title, &self.x_label, &self.y_label, &self.x, &self.y);
        // The value that sets a cell's colour: log10 on a log scale; None when missing.
        let scaled: Vec<Option<f64>> = self
            .values
            .iter()
            .map(|v| {
                let v = v.filter(|v| v.is_finite())?;
                if self.log_scale {
                    (v > 0.0).then(|| v.log10())
                } else {
                    Some(v)
                }
            })
            .collect();
        let data_range = range(scaled.iter().flatten().copied());
        let (lo, hi) = data_range.unwrap_or((0.0, 1.0));
        let fraction = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        let fills: Vec<Option<String>> = scaled
            .iter()
            .map(|v| v.map(|v| heat_color(fraction(v))))
            .collect();
        frame.cells(svg, area, &fills);
        frame.axes(svg, area, y0);
        let bar_left = left + side + BAR_GAP_PX;
        let missing = scaled.iter().any(Option::is_none);
        let bar_height = if missing {
            side - 2.0 * SWATCH_PX - 8.0
        } else {
            side
        };
        if data_range.is_some() {
            let id = format!("bar{}", svg.len());
            let _ = writeln!(
                svg,
                "<defs><linearGradient id=\"{id}\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">"
            );
            for (k, _) in HEAT_STOPS.iter().enumerate() {
                let f = k as f64 / (HEAT_STOPS.len() - 1) as f64;
                let _ = writeln!(
                    svg,
                    "<stop offset=\"{f:.3}\" stop-color=\"{}\"/>",
                    heat_color(f)
                );
            }
            let _ = writeln!(svg, "</linearGradient></defs>");
            let _ = writeln!(
                svg,
                "<rect x=\"{bar_left:.1}\" y=\"{top:.1}\" width=\"{SWATCH_PX}\" height=\"{bar_height:.1}\" fill=\"url(#{id})\" stroke=\"#333\"/>"
            );
            let bar_y = |p: f64| top + bar_height - fraction(p) * bar_height;
            let ticks = if hi > lo {
                bar_ticks(lo, hi, self.log_scale)
            } else {
                // One value: a single tick at the middle of the bar.
                let value = if self.log_scale { 10f64.powf(lo) } else { lo };
                vec![(lo, format!("{value}"))]
            };
            for (p, label) in ticks {
                let y = bar_y(p);
                let _ = writeln!(
                    svg,
                    "<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#333\"/>",
                    bar_left + SWATCH_PX,
                    bar_left + SWATCH_PX + 4.0
                );
                text(
                    svg,
                    bar_left + SWATCH_PX + 6.0,
                    y + 4.0,
                    TICK_FONT_PX,
                    "start",
                    "",
                    &label,
                );
            }
            let (lx, ly) = (bar_left + SWATCH_PX + 62.0, top + bar_height / 2.0);
            text(
                svg,
                lx,
                ly,
                LABEL_FONT_PX,
                "middle",
                &format!(" transform=\"rotate(-90 {lx:.1} {ly:.1})\""),
                &self.value_label,
            );
        }
        if missing {
            swatch(
                svg,
                bar_left,
                top + side - SWATCH_PX,
                MISSING_COLOR,
                &self.missing_label,
            );
        }
    }
}

impl CategoryMap {
    /// Draws the map in the square plot area (left, top, side) px, its legend to the right;
    /// `y0` is the top of its cell.
    fn draw(&self, svg: &mut String, area: (f64, f64, f64), y0: f64) {
        let (left, top, side) = area;
        let frame = MapFrame::new(&self.title, &self.x_label, &self.y_label, &self.x, &self.y);
        let fills: Vec<Option<String>> = self
            .cells
            .iter()
            .map(|c| {
                c.and_then(|c| self.categories.get(c))
                    .map(|(_, color)| color.clone())
            })
            .collect();
        frame.cells(svg, area, &fills);
        frame.axes(svg, area, y0);
        let legend_left = left + side + BAR_GAP_PX;
        for (k, (label, color)) in self.categories.iter().enumerate() {
            swatch(
                svg,
                legend_left,
                top + k as f64 * LEGEND_ROW_PX,
                color,
                label,
            );
        }
        if fills.iter().any(Option::is_none) {
            let row = self.categories.len() as f64;
            swatch(
                svg,
                legend_left,
                top + row * LEGEND_ROW_PX,
                MISSING_COLOR,
                &self.missing_label,
            );
        }
    }
}

/// Renders map panels on a grid of `columns` columns, each cell `cell` = (width, height) px.
/// Every panel gets the same square plot area: the largest that leaves each its colour bar
/// or legend.
///
/// # Panics
/// If a panel's values (cells) are not one per pair of centres.
pub fn panels(title: &str, panels: &[Panel], columns: usize, cell: (f64, f64)) -> String {
    let columns = columns.max(1);
    let rows = panels.len().div_ceil(columns);
    let [ml, _, mt, mb] = HEAT_MARGIN_PX;
    let side = panels
        .iter()
        .map(|p| cell.0 - ml - p.right_margin_px())
        .fold(cell.1 - mt - mb, f64::min)
        .max(1.0);
    let mut body = String::new();
    for (k, panel) in panels.iter().enumerate() {
        let (x0, y0) = ((k % columns) as f64 * cell.0, (k / columns) as f64 * cell.1);
        let area = (x0 + ml, y0 + mt, side);
        match panel {
            Panel::Heat(map) => {
                assert_eq!(
                    map.values.len(),
                    map.x.len() * map.y.len(),
                    "one value per cell"
                );
                map.draw(&mut body, area, y0);
            }
            Panel::Categories(map) => {
                assert_eq!(
                    map.cells.len(),
                    map.x.len() * map.y.len(),
                    "one category per cell"
                );
                map.draw(&mut body, area, y0);
            }
        }
    }
    document(columns as f64 * cell.0, rows as f64 * cell.1, title, &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: a long scenario description was cut off at both edges of a narrow figure.
    #[test]
    fn a_long_subtitle_wraps_to_the_width() {
        let long = "word ".repeat(60);
        let title = format!("main\n{long}");
        let (main, lines) = title_lines(&title, 400.0);
        assert_eq!(main, Some("main"));
        assert!(lines.len() > 1);
        assert!(lines
            .iter()
            .all(|l| text_width_px(l) <= 400.0 - 2.0 * SUBTITLE_MARGIN_PX));
        assert_eq!(lines.join(" "), long.trim());
    }

    #[test]
    fn nice_ticks_cover_the_range_in_round_steps() {
        let (ticks, lo, hi) = nice_ticks(-63.2, 61.7, 6);
        assert!(lo <= -63.2 && hi >= 61.7);
        let step = ticks[1] - ticks[0];
        assert_eq!(step, 25.0, "124.9 over ~6 intervals: the 2.5 step");
        assert!(ticks.iter().all(|t| (t / step).fract().abs() < 1e-12));
        let (ticks, _, _) = nice_ticks(1500.0, 1500.0, 6);
        assert!(ticks.len() >= 2, "a flat series still gets an axis");
    }

    #[test]
    fn time_series_keep_four_points_per_pixel_column_with_their_extremes() {
        // A million samples over 400 px, oscillating: at most 4 points per column survive,
        // and each column's extremes are kept exactly.
        let n: usize = 1_000_000;
        let mut run: Vec<(f64, f64)> = (0..n)
            .map(|k| (400.0 * k as f64 / n as f64, ((k * 7919) % 1000) as f64))
            .collect();
        let original = run.clone();
        thin_by_pixel_column(&mut run);
        assert!(run.len() <= 4 * 400, "{} points", run.len());
        for column in 0..400 {
            let in_column = |p: &&(f64, f64)| p.0.floor() == column as f64;
            let extreme = |points: &[(f64, f64)]| {
                let ys: Vec<f64> = points.iter().filter(in_column).map(|p| p.1).collect();
                (
                    ys.iter().copied().fold(f64::INFINITY, f64::min),
                    ys.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                )
            };
            assert_eq!(extreme(&run), extreme(&original), "column {column}");
        }
        assert_eq!(run.first(), original.first());
        assert_eq!(run.last(), original.last());
        // A short trajectory (x going back) is left alone; a long one keeps every k-th point
        // and its end.
        let mut path = vec![(0.0, 0.0), (2.0, 1.0), (1.0, 2.0)];
        thin_by_pixel_column(&mut path);
        assert_eq!(path.len(), 3);
        let mut orbits: Vec<(f64, f64)> = (0..n)
            .map(|k| ((k as f64).cos(), (k as f64).sin()))
            .collect();
        let end = *orbits.last().unwrap();
        thin_by_pixel_column(&mut orbits);
        assert!(
            orbits.len() <= MAX_TRAJECTORY_POINTS + 1,
            "{}",
            orbits.len()
        );
        assert_eq!((orbits[0], orbits[orbits.len() - 1]), ((1.0, 0.0), end));
    }

    #[test]
    fn tick_labels_at_any_magnitude_do_not_panic() {
        // Regression: a pool run started at 1e15 m panicked ("Formatting argument out of
        // range") when ticks collapsed to one value and the step was 0.
        for (value, step) in [
            (1e15, 0.0),
            (1e15, 0.125),
            (1e300, 1e-300),
            (1.0, f64::MIN_POSITIVE / 4.0),
            (0.0, f64::NAN),
        ] {
            assert!(!tick_label(value, step).is_empty());
        }
        assert_eq!(tick_label(1e15, 0.0), "1000000000000000");
    }

    #[test]
    fn tick_labels_have_just_enough_digits() {
        assert_eq!(tick_label(0.25, 0.25), "0.25");
        assert_eq!(tick_label(0.4, 0.2), "0.4");
        assert_eq!(tick_label(1200.0, 200.0), "1200");
        // Regression: a 2.5 step printed -7.5 as -8.
        assert_eq!(tick_label(-7.5, 2.5), "-7.5");
        assert_eq!(tick_label(5.0, 2.5), "5.0");
        // Steps far below 1 keep their digits (an axis that barely moves).
        assert_eq!(tick_label(3e-10, 1e-10), "0.0000000003");
        assert_eq!(tick_label(4e-12, 2e-12), "0.000000000004");
    }

    #[test]
    fn svg_is_well_formed_and_breaks_lines_at_nan() {
        let chart = Chart {
            title: "t <1>".into(),
            x_label: "time (s)".into(),
            y_label: "PWM (us)".into(),
            series: vec![Series::new(
                "a",
                vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)],
                0,
            )],
            ..Chart::default()
        };
        let svg = grid("", &[chart], 1, (400.0, 300.0));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("t &lt;1&gt;"));
        // The NaN splits the series: the lone first point draws nothing, the rest one line.
        assert_eq!(svg.matches("<polyline").count(), 1);
    }

    #[test]
    fn cell_edges_lie_halfway() {
        assert_eq!(
            cell_edges(&[45.0, 46.0, 47.0]),
            vec![44.5, 45.5, 46.5, 47.5]
        );
        // A shorter last step (the upper limit off the step) keeps edges between centres.
        assert_eq!(
            cell_edges(&[80.0, 85.0, 90.0]),
            vec![77.5, 82.5, 87.5, 92.5]
        );
        assert_eq!(
            cell_edges(&[85.0, 90.0, 92.0]),
            vec![82.5, 87.5, 91.0, 93.0]
        );
        assert_eq!(cell_edges(&[3.0]), vec![2.5, 3.5]);
    }

    #[test]
    fn heat_colors_run_from_the_first_to_the_last_stop() {
        assert_eq!(heat_color(0.0), "#440154");
        assert_eq!(heat_color(1.0), "#fde725");
        assert_eq!(heat_color(-3.0), "#440154", "clamped");
        assert_eq!(heat_color(0.5), "#21918c", "the middle stop");
    }

    #[test]
    fn log_bar_ticks_are_decades() {
        let ticks = bar_ticks(-0.5, 3.2, true);
        let labels: Vec<&str> = ticks.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["1", "10", "100", "1000"]);
        assert!(ticks.iter().all(|(p, _)| p.fract() == 0.0));
        // Within two decades: 1-2-5.
        let labels: Vec<String> = bar_ticks(0.0, 1.5, true)
            .into_iter()
            .map(|(_, l)| l)
            .collect();
        assert_eq!(labels, ["1", "2", "5", "10", "20"]);
        // Less than a decade: round values, placed at their logarithm.
        let ticks = bar_ticks(0.0, 2f64.log10(), true);
        assert!(
            ticks.len() >= 3
                && ticks
                    .iter()
                    .all(|(p, _)| *p >= 0.0 && *p <= 2f64.log10() + 1e-12)
        );
        let labels: Vec<String> = bar_ticks(0.0, 50.0, false)
            .into_iter()
            .map(|(_, l)| l)
            .collect();
        assert_eq!(labels, ["0", "10", "20", "30", "40", "50"]);
    }

    fn map_2x3(values: Vec<Option<f64>>, log_scale: bool) -> Panel {
        Panel::Heat(HeatMap {
            title: "t".into(),
            x_label: "alpha_F (deg)".into(),
            y_label: "alpha_B (deg)".into(),
            x: vec![45.0, 90.0],
            y: vec![45.0, 67.5, 90.0],
            values,
            value_label: "effort (N^2)".into(),
            log_scale,
            missing_label: "unattainable".into(),
        })
    }

    #[test]
    fn heat_map_draws_every_cell_a_bar_and_the_missing_swatch() {
        let values = vec![
            Some(1.0),
            Some(10.0),
            None,
            Some(100.0),
            Some(100.0),
            Some(0.0),
        ];
        let svg = panels("", &[map_2x3(values, true)], 1, (460.0, 400.0));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // Two columns: (1, 10, none) three runs, (100, 100, 0 -> missing on a log scale) two.
        let body = &svg[svg.find("crispEdges").unwrap()..svg.find("</g>").unwrap()];
        assert_eq!(body.matches("<rect").count(), 5);
        assert_eq!(body.matches(MISSING_COLOR).count(), 2);
        assert!(body.contains(&heat_color(0.0)) && body.contains(&heat_color(1.0)));
        assert!(svg.contains("linearGradient") && svg.contains("unattainable"));
        assert!(svg.contains(">alpha_F (deg)<") && svg.contains(">effort (N^2)<"));
        // Without missing values there is no swatch.
        let full = vec![Some(1.0); 6];
        let svg = panels("", &[map_2x3(full, false)], 1, (460.0, 400.0));
        assert!(!svg.contains("unattainable"));
    }

    #[test]
    fn category_map_has_a_legend_entry_per_category() {
        let map = CategoryMap {
            title: "regions".into(),
            x_label: "x (deg)".into(),
            y_label: "y (deg)".into(),
            x: vec![1.0, 2.0],
            y: vec![1.0],
            cells: vec![Some(0), None],
            categories: vec![
                ("surge".into(), PALETTE[0].into()),
                ("a much longer label".into(), PALETTE[1].into()),
            ],
            missing_label: "none".into(),
        };
        let panel = Panel::Categories(map);
        assert!(
            panel.right_margin_px() > HEAT_MARGIN_PX[1],
            "room for the long label"
        );
        let svg = panels("title", &[panel], 1, (460.0, 400.0));
        for label in [">surge<", ">a much longer label<", ">none<", ">title<"] {
            assert!(svg.contains(label), "{label}");
        }
    }
}
