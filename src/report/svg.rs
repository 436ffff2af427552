//! Bode-style line plots as SVG, written by hand: σ̄ and μ over frequency with a
//! logarithmic frequency axis in rad/s, a linear dB axis and vertical markers at the
//! elastic modes and unstable poles.
//!
//! The output is a pure function of the [`LinePlot`]: same plot, same bytes. Points with
//! a non-finite coordinate (NaN, ±∞, e.g. the dB of an exact zero), and points with
//! x ≤ 0 on a log axis, are left out and the line is broken there, so the SVG stays
//! valid and a gap shows where the data has none. Lines are clipped to the plot area
//! in data space before they are written, so an extreme value (10³⁰⁰) never reaches the
//! file as a coordinate. Colours are the Okabe–Ito palette, safe for the common forms of
//! colour blindness, and each series also gets its own dash pattern.

use std::fmt::Write as _;

/// An sRGB colour, written as `#rrggbb`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour {
    pub r: u8,
    pub g: u8,
    pub b: u8,
}

impl Colour {
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b }
    }

    pub fn hex(&self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }
}

/// The Okabe–Ito palette (Okabe & Ito 2008, "Color Universal Design"), in the order
/// series take it: blue, vermillion, bluish green, reddish purple, orange, sky blue,
/// black, yellow (yellow last: it is faint on white).
pub const OKABE_ITO: [Colour; 8] = [
    Colour::rgb(0x00, 0x72, 0xb2),
    Colour::rgb(0xd5, 0x5e, 0x00),
    Colour::rgb(0x00, 0x9e, 0x73),
    Colour::rgb(0xcc, 0x79, 0xa7),
    Colour::rgb(0xe6, 0x9f, 0x00),
    Colour::rgb(0x56, 0xb4, 0xe9),
    Colour::rgb(0x00, 0x00, 0x00),
    Colour::rgb(0xf0, 0xe4, 0x42),
];

/// Dash pattern of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dash {
    #[default]
    Solid,
    Dashed,
    DashDot,
    Dotted,
}

impl Dash {
    fn dasharray(self) -> Option<&'static str> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some("8 4"),
            Dash::DashDot => Some("9 3 2 3"),
            Dash::Dotted => Some("2 3"),
        }
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStyle {
    pub colour: Colour,
    pub dash: Dash,
    pub width_px: f64,
}

impl LineStyle {
    /// Default line width in px.
    pub const WIDTH_PX: f64 = 1.8;

    /// The style series number `i` (0-based) gets when it has none: colour `i mod 8` of
    /// [`OKABE_ITO`], and dash patterns solid, dashed, dash-dot, dotted in turn, shifted
    /// after each 8 so the first 32 series all differ.
    pub fn nth(i: usize) -> Self {
        const DASHES: [Dash; 4] = [Dash::Solid, Dash::Dashed, Dash::DashDot, Dash::Dotted];
        Self {
            colour: OKABE_ITO[i % OKABE_ITO.len()],
            dash: DASHES[(i + i / OKABE_ITO.len()) % DASHES.len()],
            width_px: Self::WIDTH_PX,
        }
    }
}

/// One curve: points (`x[k]`, `y[k]`), paired up to the shorter of the two vectors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Shown in the legend; a series with an empty name has no legend entry.
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// `None`: [`LineStyle::nth`] of the series' position in the plot.
    pub style: Option<LineStyle>,
}

impl Series {
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            x,
            y,
            style: None,
        }
    }

    pub fn with_style(mut self, style: LineStyle) -> Self {
        self.style = Some(style);
        self
    }
}

/// A dashed vertical line at `x` with a label, e.g. "elastic mode 17.6 rad/s".
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Marker {
    pub x: f64,
    pub label: String,
}

impl Marker {
    pub fn new(x: f64, label: impl Into<String>) -> Self {
        Self {
            x,
            label: label.into(),
        }
    }
}

/// A line plot of one or more series (800 × 500 px).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Logarithmic x axis with decade ticks (frequency in rad/s).
    pub x_log: bool,
    pub series: Vec<Series>,
    pub vertical_markers: Vec<Marker>,
    /// `None`: fitted to the data (and markers), widened to whole decades on a log axis.
    pub x_range: Option<(f64, f64)>,
    /// `None`: fitted to the finite data, widened to the nearest ticks.
    pub y_range: Option<(f64, f64)>,
}

const WIDTH: f64 = 800.0;
const HEIGHT: f64 = 500.0;
/// Normalized coordinates are clamped to ±this before clipping: far enough out that the
/// visible part of a line keeps its direction to < 10⁻⁶ rad, near enough to stay finite.
const FAR: f64 = 1e6;
/// Data beyond ±this is treated as ±this when fitting an axis, so spans stay finite.
const HUGE: f64 = 1e300;

impl LinePlot {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// The plot as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let x_axis = self.x_axis();
        let y_axis = self.y_axis();
        let styles: Vec<LineStyle> = self
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| s.style.unwrap_or_else(|| LineStyle::nth(i)))
            .collect();
        // Normalized (0..1 inside the plot area) polylines and isolated points; they do
        // not depend on where the legend goes.
        let shapes: Vec<Shapes> = self
            .series
            .iter()
            .map(|s| Shapes::of(s, &x_axis, &y_axis))
            .collect();
        let marker_u: Vec<Option<f64>> = self
            .vertical_markers
            .iter()
            .map(|m| x_axis.norm(m.x).filter(|u| (0.0..=1.0).contains(u)))
            .collect();

        let legend_entries: Vec<(usize, &str)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
            .map(|(i, s)| (i, s.name.as_str()))
            .collect();
        let legend_size = legend_size(&legend_entries);

        // Inside the plot area in the emptiest corner if one is empty; else outside right.
        let x_ticks = x_axis.ticks();
        let y_ticks = y_axis.ticks();
        // Room for the widest y tick label, measured in characters (no fonts here).
        let y_label_px = y_ticks
            .iter()
            .filter_map(|t| t.label.as_deref())
            .map(|l| super::display_width(l) as f64 * TICK_CHAR_PX)
            .fold(0.0, f64::max);
        let left = (y_label_px + 34.0).max(72.0);
        let mut area = Area::new(self.title.is_empty(), left, 0.0);
        let mut marks = area.layout_markers(&self.vertical_markers, &marker_u, &shapes);
        let mut legend_at = None;
        if let Some((lw, lh)) = legend_size {
            let corners = area.legend_corners(lw, lh);
            let scores: Vec<f64> = corners
                .iter()
                .map(|&(x, y)| {
                    let rect = Rect {
                        x0: x,
                        y0: y,
                        x1: x + lw,
                        y1: y + lh,
                    };
                    area.obstruction(&rect, &shapes, &marks)
                })
                .collect();
            let best = (0..corners.len())
                .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
                .unwrap_or(0);
            if scores[best] < 1.0 {
                legend_at = Some(corners[best]);
            } else {
                area = Area::new(self.title.is_empty(), left, lw + 16.0);
                marks = area.layout_markers(&self.vertical_markers, &marker_u, &shapes);
                legend_at = Some((area.x0 + area.w + 12.0, area.y0));
            }
        }

        let mut s = String::with_capacity(16 * 1024);
        let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#,
            w = WIDTH,
            h = HEIGHT
        );
        let _ = writeln!(
            s,
            r##"<rect x="0" y="0" width="{WIDTH}" height="{HEIGHT}" fill="#ffffff"/>"##
        );
        let _ = writeln!(
            s,
            r#"<defs><clipPath id="plot-area"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath></defs>"#,
            px(area.x0),
            px(area.y0),
            px(area.w),
            px(area.h)
        );

        self.write_grid(&mut s, &area, &x_ticks, &y_ticks);
        // Markers under the data: a label may cross a curve, but never hides it.
        write_markers(&mut s, &area, &marks);

        // Data.
        let _ = writeln!(
            s,
            r#"<g clip-path="url(#plot-area)" fill="none" stroke-linejoin="round">"#
        );
        for (shape, style) in shapes.iter().zip(&styles) {
            let dash = style
                .dash
                .dasharray()
                .map(|d| format!(r#" stroke-dasharray="{d}""#))
                .unwrap_or_default();
            for line in &shape.lines {
                let _ = write!(
                    s,
                    r#"<polyline stroke="{}" stroke-width="{}"{dash} points=""#,
                    style.colour.hex(),
                    px(style.width_px)
                );
                for (k, &(u, v)) in line.iter().enumerate() {
                    let (x, y) = area.px_of(u, v);
                    if k > 0 {
                        s.push(' ');
                    }
                    let _ = write!(s, "{},{}", px(x), px(y));
                }
                s.push_str("\"/>\n");
            }
            for &(u, v) in &shape.points {
                let (x, y) = area.px_of(u, v);
                let _ = writeln!(
                    s,
                    r#"<circle cx="{}" cy="{}" r="{}" fill="{}" stroke="none"/>"#,
                    px(x),
                    px(y),
                    px(style.width_px + 1.2),
                    style.colour.hex()
                );
            }
        }
        s.push_str("</g>\n");

        self.write_axes(&mut s, &area, &x_ticks, &y_ticks, y_label_px);

        if let (Some((lx, ly)), Some((lw, lh))) = (legend_at, legend_size) {
            let _ = writeln!(
                s,
                r##"<rect x="{}" y="{}" width="{}" height="{}" fill="#ffffff" fill-opacity="0.92" stroke="#999999" stroke-width="0.8"/>"##,
                px(lx),
                px(ly),
                px(lw),
                px(lh)
            );
            for (row, &(i, name)) in legend_entries.iter().enumerate() {
                let style = styles[i];
                let y = ly + LEGEND_PAD + LEGEND_ROW * (row as f64 + 0.5);
                let dash = style
                    .dash
                    .dasharray()
                    .map(|d| format!(r#" stroke-dasharray="{d}""#))
                    .unwrap_or_default();
                let _ = writeln!(
                    s,
                    r#"<line x1="{}" y1="{y1}" x2="{}" y2="{y1}" stroke="{}" stroke-width="{}"{dash}/>"#,
                    px(lx + LEGEND_PAD),
                    px(lx + LEGEND_PAD + LEGEND_SAMPLE),
                    style.colour.hex(),
                    px(style.width_px),
                    y1 = px(y)
                );
                let _ = writeln!(
                    s,
                    r##"<text x="{}" y="{}" font-size="12" dominant-baseline="central" fill="#222222">{}</text>"##,
                    px(lx + LEGEND_PAD + LEGEND_SAMPLE + 6.0),
                    px(y),
                    escape(name)
                );
            }
        }

        s.push_str("</svg>\n");
        s
    }

    fn x_axis(&self) -> Axis {
        let mut xs: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| {
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(x, _)| *x)
            })
            .chain(self.vertical_markers.iter().map(|m| m.x))
            .filter(|x| x.is_finite() && (!self.x_log || *x > 0.0))
            .collect();
        if xs.is_empty() {
            // Fall back to the x values of points with no finite y.
            xs = self
                .series
                .iter()
                .flat_map(|s| s.x.iter().copied())
                .filter(|x| x.is_finite() && (!self.x_log || *x > 0.0))
                .collect();
        }
        if self.x_log {
            Axis::log(self.x_range, &xs)
        } else {
            Axis::linear(self.x_range, &xs)
        }
    }

    fn y_axis(&self) -> Axis {
        let ys: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| {
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(x, _)| x.is_finite() && (!self.x_log || **x > 0.0))
                    .map(|(_, y)| *y)
            })
            .filter(|y| y.is_finite())
            .collect();
        Axis::linear(self.y_range, &ys)
    }

    fn write_grid(&self, s: &mut String, a: &Area, x_ticks: &[Tick], y_ticks: &[Tick]) {
        s.push_str("<g stroke-width=\"0.8\">\n");
        for t in x_ticks {
            let x = a.x0 + t.pos * a.w;
            let colour = if t.major { "#cfcfcf" } else { "#ebebeb" };
            let _ = writeln!(
                s,
                r#"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="{colour}"/>"#,
                px(a.y0),
                px(a.y0 + a.h),
                x = px(x)
            );
        }
        for t in y_ticks {
            let y = a.y0 + (1.0 - t.pos) * a.h;
            let _ = writeln!(
                s,
                r##"<line x1="{}" y1="{y}" x2="{}" y2="{y}" stroke="#cfcfcf"/>"##,
                px(a.x0),
                px(a.x0 + a.w),
                y = px(y)
            );
        }
        s.push_str("</g>\n");
    }

    fn write_axes(
        &self,
        s: &mut String,
        a: &Area,
        x_ticks: &[Tick],
        y_ticks: &[Tick],
        y_label_px: f64,
    ) {
        let _ = writeln!(
            s,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#333333" stroke-width="1"/>"##,
            px(a.x0),
            px(a.y0),
            px(a.w),
            px(a.h)
        );
        let bottom = a.y0 + a.h;
        s.push_str("<g stroke=\"#333333\" stroke-width=\"1\">\n");
        for t in x_ticks {
            let x = px(a.x0 + t.pos * a.w);
            let len = if t.major { 6.0 } else { 3.5 };
            let _ = writeln!(
                s,
                r#"<line x1="{x}" y1="{}" x2="{x}" y2="{}"/>"#,
                px(bottom),
                px(bottom - len)
            );
        }
        for t in y_ticks {
            let y = px(a.y0 + (1.0 - t.pos) * a.h);
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{y}" x2="{}" y2="{y}"/>"#,
                px(a.x0),
                px(a.x0 + 6.0)
            );
        }
        s.push_str("</g>\n");

        s.push_str("<g fill=\"#222222\">\n");
        for t in x_ticks {
            if let Some(label) = &t.label {
                let _ = writeln!(
                    s,
                    r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
                    px(a.x0 + t.pos * a.w),
                    px(bottom + 16.0),
                    escape(label)
                );
            }
        }
        for t in y_ticks {
            if let Some(label) = &t.label {
                let _ = writeln!(
                    s,
                    r#"<text x="{}" y="{}" text-anchor="end" dominant-baseline="central">{}</text>"#,
                    px(a.x0 - 6.0),
                    px(a.y0 + (1.0 - t.pos) * a.h),
                    escape(label)
                );
            }
        }
        if !self.x_label.is_empty() {
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" text-anchor="middle" font-size="13">{}</text>"#,
                px(a.x0 + a.w / 2.0),
                px(bottom + 38.0),
                escape(&self.x_label)
            );
        }
        if !self.y_label.is_empty() {
            let _ = writeln!(
                s,
                r#"<text transform="translate({},{}) rotate(-90)" text-anchor="middle" font-size="13">{}</text>"#,
                px(a.x0 - y_label_px - 16.0),
                px(a.y0 + a.h / 2.0),
                escape(&self.y_label)
            );
        }
        if !self.title.is_empty() {
            let _ = writeln!(
                s,
                r#"<text x="{}" y="26" text-anchor="middle" font-size="15" font-weight="bold">{}</text>"#,
                // centred on the canvas, not the plot area: with the legend outside, the
                // plot area is narrower than a long title
                px(WIDTH / 2.0),
                escape(&self.title)
            );
        }
        s.push_str("</g>\n");
    }
}

/// Average advance of an 11 px sans-serif character (tick labels).
const TICK_CHAR_PX: f64 = 6.3;
const LEGEND_PAD: f64 = 8.0;
const LEGEND_ROW: f64 = 18.0;
const LEGEND_SAMPLE: f64 = 30.0;
/// Average advance of a 12 px sans-serif character; text is measured without fonts.
const LEGEND_CHAR_PX: f64 = 6.8;

fn legend_size(entries: &[(usize, &str)]) -> Option<(f64, f64)> {
    if entries.is_empty() {
        return None;
    }
    let chars = entries
        .iter()
        .map(|(_, n)| super::display_width(n))
        .max()
        .unwrap_or(0) as f64;
    let w = LEGEND_PAD + LEGEND_SAMPLE + 6.0 + chars * LEGEND_CHAR_PX + LEGEND_PAD;
    let h = 2.0 * LEGEND_PAD + LEGEND_ROW * entries.len() as f64;
    Some((w, h))
}

/// A marker placed in px: its line at `x`, and its label (if any).
struct MarkerMark<'a> {
    x: f64,
    label: Option<(&'a str, LabelPlace)>,
}

/// A marker label, rotated to read upwards, beside its line at the top of the plot
/// area (hanging down) or at the bottom (standing up), wherever it crosses less data.
struct LabelPlace {
    origin: (f64, f64),
    anchor: &'static str,
    rect: Rect,
}

fn write_markers(s: &mut String, a: &Area, marks: &[MarkerMark]) {
    for m in marks {
        let _ = writeln!(
            s,
            r##"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="#555555" stroke-width="1" stroke-dasharray="5 4"/>"##,
            px(a.y0),
            px(a.y0 + a.h),
            x = px(m.x)
        );
        if let Some((text, place)) = &m.label {
            // The white halo keeps the label legible over grid lines.
            let _ = writeln!(
                s,
                r##"<text transform="translate({},{}) rotate(-90)" text-anchor="{}" fill="#333333" stroke="#ffffff" stroke-width="3" stroke-linejoin="round" paint-order="stroke">{}</text>"##,
                px(place.origin.0),
                px(place.origin.1),
                place.anchor,
                escape(text)
            );
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

/// The plot area in px.
#[derive(Debug, Clone, Copy)]
struct Area {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
}

impl Area {
    fn new(no_title: bool, x0: f64, legend_outside: f64) -> Self {
        let y0 = if no_title { 16.0 } else { 42.0 };
        let w = (WIDTH - x0 - 20.0 - legend_outside).max(300.0);
        let h = HEIGHT - y0 - 56.0;
        Self { x0, y0, w, h }
    }

    fn px_of(&self, u: f64, v: f64) -> (f64, f64) {
        (self.x0 + u * self.w, self.y0 + (1.0 - v) * self.h)
    }

    /// Top-right, top-left, bottom-right, bottom-left, in order of preference.
    fn legend_corners(&self, w: f64, h: f64) -> [(f64, f64); 4] {
        let inset = 8.0;
        let (l, r) = (self.x0 + inset, self.x0 + self.w - inset - w);
        let (t, b) = (self.y0 + inset, self.y0 + self.h - inset - h);
        [(r, t), (l, t), (r, b), (l, b)]
    }

    /// Place the markers that fall inside the x range, and their labels.
    fn layout_markers<'a>(
        &self,
        markers: &'a [Marker],
        marker_u: &[Option<f64>],
        shapes: &[Shapes],
    ) -> Vec<MarkerMark<'a>> {
        const GLYPH: f64 = 11.0; // rotated text: its height is the band it covers
        const CHAR_PX: f64 = 6.2; // average advance of an 11 px character
        markers
            .iter()
            .zip(marker_u)
            .filter_map(|(m, u)| {
                let x = self.x0 + (*u)? * self.w;
                let label = (!m.label.is_empty()).then(|| {
                    // Right of the line, or left of it near the right edge; the glyphs
                    // lie on the left of the rotated baseline.
                    let (base_x, g0) = if x + 4.0 + GLYPH <= self.x0 + self.w - 2.0 {
                        (x + 3.0 + GLYPH, x + 3.0)
                    } else {
                        (x - 4.0, x - 4.0 - GLYPH)
                    };
                    let len = (super::display_width(&m.label) as f64 * CHAR_PX).min(self.h - 12.0);
                    let top = LabelPlace {
                        origin: (base_x, self.y0 + 6.0),
                        anchor: "end",
                        rect: Rect {
                            x0: g0,
                            y0: self.y0 + 6.0,
                            x1: g0 + GLYPH,
                            y1: self.y0 + 6.0 + len,
                        },
                    };
                    let bottom_y = self.y0 + self.h - 6.0;
                    let bottom = LabelPlace {
                        origin: (base_x, bottom_y),
                        anchor: "start",
                        rect: Rect {
                            x0: g0,
                            y0: bottom_y - len,
                            x1: g0 + GLYPH,
                            y1: bottom_y,
                        },
                    };
                    let place = if self.data_length_in(&bottom.rect, shapes)
                        < self.data_length_in(&top.rect, shapes)
                    {
                        bottom
                    } else {
                        top
                    };
                    (m.label.as_str(), place)
                });
                Some(MarkerMark { x, label })
            })
            .collect()
    }

    /// px of data line inside `r` (an isolated point counts 10 px).
    fn data_length_in(&self, r: &Rect, shapes: &[Shapes]) -> f64 {
        let mut length = 0.0;
        for shape in shapes {
            for line in &shape.lines {
                for pair in line.windows(2) {
                    let p = self.px_of(pair[0].0, pair[0].1);
                    let q = self.px_of(pair[1].0, pair[1].1);
                    if let Some((c, d, _, _)) = clip(p, q, r) {
                        length += (d.0 - c.0).hypot(d.1 - c.1).max(1.0);
                    }
                }
            }
            for &(u, v) in &shape.points {
                let (x, y) = self.px_of(u, v);
                if x >= r.x0 && x <= r.x1 && y >= r.y0 && y <= r.y1 {
                    length += 10.0;
                }
            }
        }
        length
    }

    /// How much a legend at `rect` would hide: px of data line under it (with a small
    /// clearance), plus marker lines and labels, weighted less.
    fn obstruction(&self, rect: &Rect, shapes: &[Shapes], marks: &[MarkerMark]) -> f64 {
        let r = Rect {
            x0: rect.x0 - 3.0,
            y0: rect.y0 - 3.0,
            x1: rect.x1 + 3.0,
            y1: rect.y1 + 3.0,
        };
        let mut score = self.data_length_in(&r, shapes);
        for m in marks {
            if m.x >= r.x0 && m.x <= r.x1 {
                score += 0.5;
            }
            if let Some((_, place)) = &m.label {
                let l = &place.rect;
                if l.x1 > r.x0 && l.x0 < r.x1 && l.y1 > r.y0 && l.y0 < r.y1 {
                    score += 5.0;
                }
            }
        }
        score
    }
}

/// A series in normalized plot coordinates (0..1 inside the plot area, v upwards):
/// clipped polylines, and points with no valid neighbour (drawn as dots).
struct Shapes {
    lines: Vec<Vec<(f64, f64)>>,
    points: Vec<(f64, f64)>,
}

impl Shapes {
    fn of(series: &Series, x_axis: &Axis, y_axis: &Axis) -> Self {
        let unit = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 1.0,
            y1: 1.0,
        };
        let mut lines = Vec::new();
        let mut points = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        let mut prev: Option<(f64, f64)> = None;
        let mut prev_alone = false; // prev has no valid neighbour so far
        let flush = |current: &mut Vec<(f64, f64)>, lines: &mut Vec<Vec<(f64, f64)>>| {
            if current.len() >= 2 {
                lines.push(std::mem::take(current));
            } else {
                current.clear();
            }
        };
        for (&x, &y) in series.x.iter().zip(&series.y) {
            let p = match (x_axis.norm(x), y_axis.norm(y)) {
                (Some(u), Some(v)) => Some((u.clamp(-FAR, FAR), v.clamp(-FAR, FAR))),
                _ => None,
            };
            match (prev, p) {
                (Some(a), Some(b)) => {
                    prev_alone = false;
                    match clip(a, b, &unit) {
                        None => flush(&mut current, &mut lines),
                        Some((c, d, start_moved, end_moved)) => {
                            if start_moved || current.is_empty() {
                                flush(&mut current, &mut lines);
                                current.push(c);
                            }
                            current.push(d);
                            if end_moved {
                                flush(&mut current, &mut lines);
                            }
                        }
                    }
                }
                (Some(a), None) => {
                    if prev_alone && inside(a) {
                        points.push(a);
                    }
                    flush(&mut current, &mut lines);
                }
                (None, Some(_)) => prev_alone = true,
                (None, None) => {}
            }
            prev = p;
        }
        if let Some(a) = prev {
            if prev_alone && inside(a) {
                points.push(a);
            }
        }
        flush(&mut current, &mut lines);
        Self { lines, points }
    }
}

fn inside((u, v): (f64, f64)) -> bool {
    (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)
}

/// Liang–Barsky: the part of segment p→q inside `r`, and whether each end was moved.
#[allow(clippy::type_complexity)]
fn clip(p: (f64, f64), q: (f64, f64), r: &Rect) -> Option<((f64, f64), (f64, f64), bool, bool)> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (pk, qk) in [
        (-dx, p.0 - r.x0),
        (dx, r.x1 - p.0),
        (-dy, p.1 - r.y0),
        (dy, r.y1 - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let t = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (p.0 + t * dx, p.1 + t * dy);
    Some((
        if t0 > 0.0 { at(t0) } else { p },
        if t1 < 1.0 { at(t1) } else { q },
        t0 > 0.0,
        t1 < 1.0,
    ))
}

#[derive(Debug, Clone, PartialEq)]
struct Tick {
    /// 0..1 along the axis
    pos: f64,
    major: bool,
    label: Option<String>,
}

/// An axis: linear over [lo, hi], or logarithmic over [10^lo, 10^hi] (lo, hi in decades).
#[derive(Debug, Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    /// tick step (linear axis, in data units)
    step: f64,
}

impl Axis {
    fn linear(range: Option<(f64, f64)>, data: &[f64]) -> Self {
        let given = range.filter(|(a, b)| a.is_finite() && b.is_finite());
        let (mut lo, mut hi) = match given {
            Some((a, b)) => (a.min(b).clamp(-HUGE, HUGE), a.max(b).clamp(-HUGE, HUGE)),
            None if data.is_empty() => (0.0, 1.0),
            None => data
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v.clamp(-HUGE, HUGE)), h.max(v.clamp(-HUGE, HUGE)))
                }),
        };
        let scale = lo.abs().max(hi.abs());
        if hi - lo <= 1e-12 * scale || hi - lo < 1e-290 {
            let mid = 0.5 * (lo + hi);
            let pad = (0.1 * mid.abs()).max(1.0);
            lo = mid - pad;
            hi = mid + pad;
        }
        let step = nice_step((hi - lo) / 6.0);
        if given.is_none() {
            lo = (lo / step).floor() * step;
            hi = (hi / step).ceil() * step;
        }
        Self {
            lo,
            hi,
            log: false,
            step,
        }
    }

    fn log(range: Option<(f64, f64)>, data: &[f64]) -> Self {
        let given =
            range.filter(|(a, b)| a.is_finite() && b.is_finite() && *a > 0.0 && *b > 0.0 && a != b);
        let (lo, hi) = match given {
            Some((a, b)) => (a.min(b).log10(), a.max(b).log10()),
            None if data.is_empty() => (-1.0, 1.0),
            None => {
                let (l, h) = data
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                        (l.min(v.log10()), h.max(v.log10()))
                    });
                // Whole decades around the data; data on one decade gets one each side.
                let (d0, d1) = ((l + 1e-9).floor(), (h - 1e-9).ceil());
                let (d0, d1) = if d1 <= d0 {
                    (d0 - 1.0, d0 + 1.0)
                } else {
                    (d0, d1)
                };
                (d0, d1)
            }
        };
        Self {
            lo,
            hi,
            log: true,
            step: 1.0,
        }
    }

    /// Position 0..1 along the axis (outside for data beyond the range), or `None` for a
    /// value the axis cannot place (non-finite, or ≤ 0 on a log axis).
    fn norm(&self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        let t = if self.log {
            if v <= 0.0 {
                return None;
            }
            (v.log10() - self.lo) / (self.hi - self.lo)
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        t.is_finite().then_some(t)
    }

    fn ticks(&self) -> Vec<Tick> {
        if self.log {
            self.log_ticks()
        } else {
            self.linear_ticks()
        }
    }

    fn linear_ticks(&self) -> Vec<Tick> {
        let span = self.hi - self.lo;
        let k0 = (self.lo / self.step - 1e-9).ceil() as i64;
        let k1 = (self.hi / self.step + 1e-9).floor() as i64;
        (k0..=k1)
            .map(|k| {
                let v = k as f64 * self.step;
                Tick {
                    pos: ((v - self.lo) / span).clamp(0.0, 1.0),
                    major: true,
                    label: Some(linear_label(k, self.step)),
                }
            })
            .collect()
    }

    fn log_ticks(&self) -> Vec<Tick> {
        let span = self.hi - self.lo;
        let d0 = (self.lo - 1e-9).ceil() as i64;
        let d1 = (self.hi + 1e-9).floor() as i64;
        let n_dec = (self.hi - self.lo).ceil().max(1.0) as i64;
        // Label at most ~10 decades; with wider ranges the others become minor ticks.
        let stride = ((n_dec + 9) / 10).max(1);
        let mut ticks = Vec::new();
        let pos = |l: f64| ((l - self.lo) / span).clamp(0.0, 1.0);
        let labelled_decades = (d0..=d1).filter(|k| k.rem_euclid(stride) == 0).count();
        for k in d0..=d1 {
            let major = k.rem_euclid(stride) == 0;
            if major || n_dec <= 60 {
                ticks.push(Tick {
                    pos: pos(k as f64),
                    major,
                    label: major.then(|| decade_label(1, k)),
                });
            }
        }
        if stride == 1 && n_dec <= 12 {
            // Minor ticks 2..9 × 10^k; labelled when fewer than two decades are in view.
            let label_minor = labelled_decades < 2;
            for k in (self.lo.floor() as i64)..=(self.hi.ceil() as i64) {
                for m in 2..=9_u32 {
                    let l = k as f64 + (m as f64).log10();
                    if l >= self.lo - 1e-9 && l <= self.hi + 1e-9 {
                        ticks.push(Tick {
                            pos: pos(l),
                            major: false,
                            label: label_minor.then(|| decade_label(m, k)),
                        });
                    }
                }
            }
        }
        ticks.sort_by(|a, b| a.pos.total_cmp(&b.pos));
        ticks
    }
}

/// 1-2-5 step near `raw` (> 0).
fn nice_step(raw: f64) -> f64 {
    let e = raw.log10().floor();
    let base = 10f64.powf(e);
    let f = raw / base;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    m * base
}

/// Label of the tick k·step: plain decimals for ordinary magnitudes, else `2.5e-7`.
fn linear_label(k: i64, step: f64) -> String {
    if k == 0 {
        return "0".to_string();
    }
    let v = k as f64 * step;
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10() - 1e-9).ceil() as usize
    };
    let text = if v.abs() >= 1e6 || decimals > 5 {
        let digits = (v.abs().log10().floor() - step.log10().floor()).max(0.0) as usize;
        let t = format!("{:.*e}", digits, v);
        // "2.50e-7" → trim zeros of the mantissa.
        match t.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => t,
        }
    } else {
        format!("{:.*}", decimals, v)
    };
    text.replace('-', "\u{2212}")
}

/// Label of m·10^k (m in 1..=9): `0.01`, `2`, `1000`, or `10⁴`, `5·10⁻⁶` outside
/// 10⁻³..10³. Built from digits, so never `0.30000000000000004`.
fn decade_label(m: u32, k: i64) -> String {
    if (-3..=3).contains(&k) {
        if k >= 0 {
            format!("{m}{}", "0".repeat(k as usize))
        } else {
            format!("0.{}{m}", "0".repeat((-k - 1) as usize))
        }
    } else {
        let sup: String = k
            .to_string()
            .chars()
            .map(|c| match c {
                '-' => '⁻',
                '0' => '⁰',
                '1' => '¹',
                '2' => '²',
                '3' => '³',
                '4' => '⁴',
                '5' => '⁵',
                '6' => '⁶',
                '7' => '⁷',
                '8' => '⁸',
                _ => '⁹',
            })
            .collect();
        if m == 1 {
            format!("10{sup}")
        } else {
            format!("{m}·10{sup}")
        }
    }
}

/// A px coordinate with at most two decimals, no trailing zeros and no `-0`.
fn px(v: f64) -> String {
    let t = format!("{:.2}", v);
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t == "-0" {
        "0".to_string()
    } else {
        t.to_string()
    }
}

/// Text for an XML text node or attribute: `& < > " '` escaped, and characters XML 1.0
/// does not allow (control characters other than tab and line breaks) dropped.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || matches!(c as u32, 0xFFFE | 0xFFFF) => {}
            c => out.push(c),
        }
    }
    out
}
