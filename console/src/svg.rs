//! Minimal SVG charts for reports: line plots and box plots, no dependencies.

use std::fmt::Write;

/// One line of a line plot.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// CSS colour.
    pub color: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Dashed line.
    pub dashed: bool,
}

/// A panel of a figure.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Title above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: &'a str,
    /// y-axis label.
    pub y_label: &'a str,
    /// The lines.
    pub series: Vec<Series<'a>>,
    /// Horizontal band (y0, y1) shaded (settling band).
    pub band: Option<(f64, f64)>,
    /// Draw the legend in the lower right corner instead of the upper right.
    pub legend_bottom: bool,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// "Nice" tick step for a range.
fn tick_step(span: f64) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let n = raw / mag;
    let m = if n < 1.5 {
        1.0
    } else if n < 3.0 {
        2.0
    } else if n < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

fn fmt_tick(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let text = format!("{v:.decimals$}");
    // No "-0" / "-0.0" labels.
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_owned()
    } else {
        text
    }
}

struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xmin: f64,
    xmax: f64,
    ymin: f64,
    ymax: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.x0 + (x - self.xmin) / (self.xmax - self.xmin) * self.w
    }
    fn py(&self, y: f64) -> f64 {
        self.y0 + self.h - (y - self.ymin) / (self.ymax - self.ymin) * self.h
    }
    fn axes(
        &self,
        out: &mut String,
        x_label: &str,
        y_label: &str,
        x_ticks: bool,
    ) -> std::fmt::Result {
        writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#888"/>"##,
            self.x0, self.y0, self.w, self.h
        )?;
        let ys = tick_step(self.ymax - self.ymin);
        let mut v = (self.ymin / ys).ceil() * ys;
        while v <= self.ymax + 1e-12 {
            let y = self.py(v);
            writeln!(
                out,
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" font-size="10" text-anchor="end">{}</text>"##,
                self.x0,
                self.x0 + self.w,
                self.x0 - 4.0,
                y + 3.0,
                fmt_tick(v, ys)
            )?;
            v += ys;
        }
        if x_ticks {
            let xs = tick_step(self.xmax - self.xmin);
            let mut v = (self.xmin / xs).ceil() * xs;
            while v <= self.xmax + 1e-12 {
                let x = self.px(v);
                writeln!(
                    out,
                    r##"<text x="{x:.1}" y="{:.1}" font-size="10" text-anchor="middle">{}</text>"##,
                    self.y0 + self.h + 13.0,
                    fmt_tick(v, xs)
                )?;
                v += xs;
            }
        }
        writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            self.x0 + self.w / 2.0,
            self.y0 + self.h + 27.0,
            esc(x_label)
        )?;
        writeln!(
            out,
            r##"<text transform="translate({:.1},{:.1}) rotate(-90)" font-size="11" text-anchor="middle">{}</text>"##,
            self.x0 - 36.0,
            self.y0 + self.h / 2.0,
            esc(y_label)
        )?;
        Ok(())
    }
}

const PANEL_W: f64 = 340.0;
const PANEL_H: f64 = 200.0;
const MARGIN_L: f64 = 56.0;
const MARGIN_T: f64 = 34.0;
const MARGIN_B: f64 = 44.0;
const MARGIN_R: f64 = 16.0;

/// A grid of line-plot panels (`cols` wide) as one SVG document.
pub fn line_panels(
    title: &str,
    panels: &[Panel<'_>],
    cols: usize,
) -> Result<String, std::fmt::Error> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols);
    let cell_w = MARGIN_L + PANEL_W + MARGIN_R;
    let cell_h = MARGIN_T + PANEL_H + MARGIN_B;
    let width = cell_w * cols as f64;
    let height = 40.0 + cell_h * rows as f64;
    let mut out = String::new();
    writeln!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"##
    )?;
    writeln!(out, r##"<rect width="100%" height="100%" fill="white"/>"##)?;
    writeln!(
        out,
        r##"<text x="{:.1}" y="24" font-size="16" text-anchor="middle">{}</text>"##,
        width / 2.0,
        esc(title)
    )?;
    for (k, p) in panels.iter().enumerate() {
        let (c, r) = (k % cols, k / cols);
        let f = panel_frame(
            p,
            c as f64 * cell_w + MARGIN_L,
            40.0 + r as f64 * cell_h + MARGIN_T,
        );
        if let Some((b0, b1)) = p.band {
            writeln!(
                out,
                r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#d8f0d8"/>"##,
                f.x0,
                f.py(b1),
                f.w,
                (f.py(b0) - f.py(b1)).max(0.5)
            )?;
        }
        f.axes(&mut out, p.x_label, p.y_label, true)?;
        writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="13" text-anchor="middle">{}</text>"##,
            f.x0 + f.w / 2.0,
            f.y0 - 8.0,
            esc(&p.title)
        )?;
        for (si, s) in p.series.iter().enumerate() {
            series_path(&mut out, &f, p, si, s)?;
        }
    }
    out.push_str("</svg>\n");
    Ok(out)
}

/// The frame of panel `p` at (x0, y0): its data's range (and its band's), padded 5 % in y;
/// an empty or flat range gets a unit one.
fn panel_frame(p: &Panel<'_>, x0: f64, y0: f64) -> Frame {
    let pts = p.series.iter().flat_map(|s| s.points.iter());
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        xmin = xmin.min(*x);
        xmax = xmax.max(*x);
        ymin = ymin.min(*y);
        ymax = ymax.max(*y);
    }
    if let Some((b0, b1)) = p.band {
        ymin = ymin.min(b0);
        ymax = ymax.max(b1);
    }
    if !(xmin.is_finite() && xmax > xmin) {
        (xmin, xmax) = (0.0, 1.0);
    }
    if !(ymin.is_finite() && ymax > ymin) {
        (ymin, ymax) = (ymin.min(0.0) - 0.5, ymax.max(0.0) + 0.5);
        if !ymin.is_finite() {
            (ymin, ymax) = (0.0, 1.0);
        }
    }
    let pad = 0.05 * (ymax - ymin);
    Frame {
        x0,
        y0,
        w: PANEL_W,
        h: PANEL_H,
        xmin,
        xmax,
        ymin: ymin - pad,
        ymax: ymax + pad,
    }
}

/// Series `si` of panel `p` as a path in frame `f`, with its legend line.
fn series_path(
    out: &mut String,
    f: &Frame,
    p: &Panel<'_>,
    si: usize,
    s: &Series<'_>,
) -> std::fmt::Result {
    let mut d = String::new();
    for (i, (x, y)) in s
        .points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .enumerate()
    {
        write!(
            d,
            "{}{:.1},{:.1}",
            if i == 0 { "M" } else { " L" },
            f.px(*x),
            f.py(*y)
        )?;
    }
    let dash = if s.dashed {
        r#" stroke-dasharray="5,3""#
    } else {
        ""
    };
    writeln!(
        out,
        r##"<path d="{d}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"##,
        s.color
    )?;
    let ly = if p.legend_bottom {
        f.y0 + f.h - 12.0 - 13.0 * (p.series.len() - 1 - si) as f64
    } else {
        f.y0 + 12.0 + 13.0 * si as f64
    };
    writeln!(
        out,
        r##"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{}" stroke-width="2"{dash}/><text x="{:.1}" y="{:.1}" font-size="10">{}</text>"##,
        f.x0 + f.w - 110.0,
        f.x0 + f.w - 92.0,
        s.color,
        f.x0 + f.w - 88.0,
        ly + 3.5,
        esc(s.label)
    )?;
    Ok(())
}

/// One group of a box plot (one DoF): a five-number summary per controller.
#[derive(Debug, Clone)]
pub struct BoxGroup {
    /// Group label (the DoF).
    pub label: String,
    /// (legend index, [min, q1, median, q3, max]) per box.
    pub boxes: Vec<Option<[f64; 5]>>,
}

/// Box plots: groups along x, one box per legend entry in each group.
pub fn box_plot(
    title: &str,
    y_label: &str,
    legend: &[(&str, &str)],
    groups: &[BoxGroup],
) -> Result<String, std::fmt::Error> {
    let width = 720.0;
    let height = 320.0;
    let f0 = (70.0, 50.0, width - 90.0, height - 100.0);
    let vals = groups
        .iter()
        .flat_map(|g| g.boxes.iter().flatten().flat_map(|b| b.iter().copied()));
    let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        ymin = ymin.min(v);
        ymax = ymax.max(v);
    }
    if !(ymin.is_finite() && ymax > ymin) {
        (ymin, ymax) = (
            if ymin.is_finite() { ymin - 1.0 } else { 0.0 },
            if ymax.is_finite() { ymax + 1.0 } else { 1.0 },
        );
    }
    let pad = 0.08 * (ymax - ymin);
    let f = Frame {
        x0: f0.0,
        y0: f0.1,
        w: f0.2,
        h: f0.3,
        xmin: 0.0,
        xmax: groups.len().max(1) as f64,
        ymin: (ymin - pad).min(0.0f64.max(ymin - pad)),
        ymax: ymax + pad,
    };
    let mut out = String::new();
    writeln!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>"##
    )?;
    writeln!(
        out,
        r##"<text x="{:.1}" y="24" font-size="15" text-anchor="middle">{}</text>"##,
        width / 2.0,
        esc(title)
    )?;
    f.axes(&mut out, "", y_label, false)?;
    let nb = legend.len().max(1) as f64;
    for (gi, g) in groups.iter().enumerate() {
        let gx = gi as f64;
        writeln!(
            out,
            r##"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            f.px(gx + 0.5),
            f.y0 + f.h + 15.0,
            esc(&g.label)
        )?;
        for (bi, b) in g.boxes.iter().enumerate() {
            let Some([lo, q1, med, q3, hi]) = b else {
                continue;
            };
            let color = legend.get(bi).map_or("#444", |l| l.1);
            let slot = 0.8 / nb;
            let cx = f.px(gx + 0.1 + slot * (bi as f64 + 0.5));
            let half = (f.px(slot * 0.35) - f.px(0.0)).max(3.0);
            writeln!(
                out,
                r##"<line x1="{cx:.1}" y1="{:.1}" x2="{cx:.1}" y2="{:.1}" stroke="{color}"/><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{color}" fill-opacity="0.25" stroke="{color}"/><line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2"/>"##,
                f.py(*lo),
                f.py(*hi),
                cx - half,
                f.py(*q3),
                2.0 * half,
                (f.py(*q1) - f.py(*q3)).max(1.0),
                cx - half,
                f.py(*med),
                cx + half,
                f.py(*med)
            )?;
        }
    }
    for (i, (label, color)) in legend.iter().enumerate() {
        let y = 38.0;
        let x = f.x0 + 10.0 + 150.0 * i as f64;
        writeln!(
            out,
            r##"<rect x="{x:.1}" y="{:.1}" width="12" height="8" fill="{color}"/><text x="{:.1}" y="{:.1}" font-size="11">{}</text>"##,
            y - 8.0,
            x + 16.0,
            y,
            esc(label)
        )?;
    }
    out.push_str("</svg>\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_plot_maps_points_into_the_panel() {
        let p = Panel {
            title: "surge".into(),
            x_label: "t (s)",
            y_label: "x (m)",
            series: vec![Series {
                label: "a",
                color: "red",
                points: vec![(0.0, 0.0), (10.0, 1.0)],
                dashed: false,
            }],
            band: Some((0.98, 1.02)),
            legend_bottom: false,
        };
        let svg = line_panels("T", &[p], 1).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        // x = 0 maps to the left edge of the panel (56 px).
        assert!(svg.contains(r#"d="M56.0,"#), "{svg}");
        assert!(svg.contains("#d8f0d8"));
        assert_eq!(tick_step(10.0), 2.0);
        assert_eq!(tick_step(0.5), 0.1);
        assert_eq!(fmt_tick(-0.0001, 0.2), "0.0");
        assert_eq!(fmt_tick(-0.4, 0.2), "-0.4");
    }

    #[test]
    fn box_plot_draws_one_box_per_summary() {
        let g = BoxGroup {
            label: "surge".into(),
            boxes: vec![Some([1.0, 2.0, 3.0, 4.0, 5.0]), None],
        };
        let svg = box_plot("B", "s", &[("lin", "red"), ("mb", "blue")], &[g]).unwrap();
        assert_eq!(svg.matches("fill-opacity").count(), 1);
    }
}
