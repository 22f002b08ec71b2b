//! Hand-written SVG primitives for the HTML report: a plot frame mapping data to
//! pixels, axes with ticks and labels, lines, bands, bars, points and shapes.
//! Every text that reaches the SVG goes through [`escape`].

use std::fmt::Write;

/// Escapes text for HTML and SVG content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Line colours, one per series of a figure.
pub const PALETTE: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"];

pub fn colour(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// A rectangle of the picture (pixels) showing a data range.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub left: f64,
    pub top: f64,
    pub width: f64,
    pub height: f64,
    pub x: (f64, f64),
    pub y: (f64, f64),
}

impl Frame {
    /// A frame whose data range is widened where needed so that one metre is the
    /// same length on both axes (for the landing points and the trajectories).
    pub fn to_scale(
        left: f64,
        top: f64,
        width: f64,
        height: f64,
        x: (f64, f64),
        y: (f64, f64),
    ) -> Self {
        let (dx, dy) = ((x.1 - x.0).max(1e-9), (y.1 - y.0).max(1e-9));
        let scale = (width / dx).min(height / dy);
        let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
        let (hx, hy) = (0.5 * width / scale, 0.5 * height / scale);
        Frame { left, top, width, height, x: (cx - hx, cx + hx), y: (cy - hy, cy + hy) }
    }

    pub fn px(&self, x: f64) -> f64 {
        let span = self.x.1 - self.x.0;
        let span = if span.abs() < 1e-12 { 1.0 } else { span };
        self.left + (x - self.x.0) / span * self.width
    }

    pub fn py(&self, y: f64) -> f64 {
        let span = self.y.1 - self.y.0;
        let span = if span.abs() < 1e-12 { 1.0 } else { span };
        self.top + self.height - (y - self.y.0) / span * self.height
    }

    /// Pixels per data unit along x.
    pub fn scale_x(&self) -> f64 {
        self.width / (self.x.1 - self.x.0).max(1e-12)
    }

    /// The frame, numeric ticks with values, and axis labels.
    pub fn axes(&self, out: &mut String, x_label: &str, y_label: &str) {
        let x_ticks =
            ticks(self.x.0, self.x.1, 5).into_iter().map(|v| (v, tick_label(v))).collect();
        self.axes_with(out, x_ticks, x_label, y_label);
    }

    /// [`Frame::axes`] with given x ticks (data x, label), e.g. categories.
    pub fn axes_with(
        &self,
        out: &mut String,
        x_ticks: Vec<(f64, String)>,
        x_label: &str,
        y_label: &str,
    ) {
        let (l, t, w, h) = (self.left, self.top, self.width, self.height);
        let _ = write!(
            out,
            r##"<rect x="{l:.1}" y="{t:.1}" width="{w:.1}" height="{h:.1}" fill="none" stroke="#444"/>"##
        );
        for (v, text) in x_ticks {
            let x = self.px(v);
            let _ = write!(
                out,
                r##"<line x1="{x:.1}" y1="{b:.1}" x2="{x:.1}" y2="{b2:.1}" stroke="#444"/><text x="{x:.1}" y="{ty:.1}" text-anchor="middle">{}</text>"##,
                escape(&text),
                b = t + h,
                b2 = t + h + 4.0,
                ty = t + h + 15.0
            );
        }
        for v in ticks(self.y.0, self.y.1, 5) {
            let y = self.py(v);
            let _ = write!(
                out,
                r##"<line x1="{l2:.1}" y1="{y:.1}" x2="{l:.1}" y2="{y:.1}" stroke="#444"/><text x="{tx:.1}" y="{ty:.1}" text-anchor="end">{}</text>"##,
                tick_label(v),
                l2 = l - 4.0,
                tx = l - 6.0,
                ty = y + 4.0
            );
        }
        let _ = write!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            l + 0.5 * w,
            t + h + 32.0,
            escape(x_label)
        );
        let (yx, yy) = (l - 42.0, t + 0.5 * h);
        let _ = write!(
            out,
            r#"<text x="{yx:.1}" y="{yy:.1}" text-anchor="middle" transform="rotate(-90 {yx:.1} {yy:.1})">{}</text>"#,
            escape(y_label)
        );
    }

    /// A polyline through data points.
    pub fn line(&self, out: &mut String, pts: &[(f64, f64)], colour: &str, dash: bool) {
        if pts.is_empty() {
            return;
        }
        let d: Vec<String> =
            pts.iter().map(|&(x, y)| format!("{:.1},{:.1}", self.px(x), self.py(y))).collect();
        let dash = if dash { r#" stroke-dasharray="5 3""# } else { "" };
        let _ = write!(
            out,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.6"{dash}/>"#,
            d.join(" ")
        );
    }

    /// A translucent band between `lo` and `hi` over the same x values.
    pub fn band(&self, out: &mut String, xs: &[f64], lo: &[f64], hi: &[f64], colour: &str) {
        if xs.len() < 2 {
            return;
        }
        let mut d: Vec<String> = xs
            .iter()
            .zip(hi)
            .map(|(&x, &y)| format!("{:.1},{:.1}", self.px(x), self.py(y)))
            .collect();
        d.extend(
            xs.iter().zip(lo).rev().map(|(&x, &y)| format!("{:.1},{:.1}", self.px(x), self.py(y))),
        );
        let _ = write!(
            out,
            r#"<polygon points="{}" fill="{colour}" fill-opacity="0.18" stroke="none"/>"#,
            d.join(" ")
        );
    }

    /// A rectangle between two data corners.
    pub fn rect(&self, out: &mut String, (x0, y0): (f64, f64), (x1, y1): (f64, f64), style: &str) {
        let (a, b) = (self.px(x0.min(x1)), self.py(y0.max(y1)));
        let (w, h) = (self.px(x0.max(x1)) - a, self.py(y0.min(y1)) - b);
        let _ =
            write!(out, r#"<rect x="{a:.1}" y="{b:.1}" width="{w:.1}" height="{h:.1}" {style}/>"#);
    }

    pub fn dot(&self, out: &mut String, x: f64, y: f64, r: f64, colour: &str) {
        let _ = write!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="{colour}" fill-opacity="0.55"/>"#,
            self.px(x),
            self.py(y)
        );
    }

    /// A hollow dot of radius `r` pixels: a point of another kind than [`Frame::dot`]'s.
    pub fn ring(&self, out: &mut String, x: f64, y: f64, r: f64, colour: &str) {
        let _ = write!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="none" stroke="{colour}" stroke-width="1.2"/>"#,
            self.px(x),
            self.py(y)
        );
    }

    /// A circle of data radius `r` (same scale on both axes assumed).
    pub fn circle(&self, out: &mut String, x: f64, y: f64, r: f64, style: &str) {
        let _ = write!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" {style}/>"#,
            self.px(x),
            self.py(y),
            r * self.scale_x()
        );
    }

    /// A vertical whisker from `lo` to `hi` at `x`.
    pub fn whisker(&self, out: &mut String, x: f64, lo: f64, hi: f64) {
        let (px, a, b) = (self.px(x), self.py(lo), self.py(hi));
        let _ = write!(
            out,
            r##"<path d="M{px:.1},{a:.1}V{b:.1}M{l:.1},{a:.1}H{r:.1}M{l:.1},{b:.1}H{r:.1}" stroke="#222" fill="none"/>"##,
            l = px - 3.0,
            r = px + 3.0
        );
    }
}

/// About `n` round tick values covering [lo, hi].
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // Rounded, so that 3 x 0.2 prints and compares as 0.6.
    (first..=last).map(|i| (i as f64 * step * 1e9).round() / 1e9).collect()
}

fn tick_label(v: f64) -> String {
    let v = if v.abs() < 1e-9 { 0.0 } else { v };
    if v.abs() >= 1000.0 || v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A legend: coloured swatches with escaped labels, one per line, from (x, y).
pub fn legend(out: &mut String, x: f64, y: f64, items: &[(String, &str)]) {
    for (i, (label, c)) in items.iter().enumerate() {
        let yy = y + 14.0 * i as f64;
        let _ = write!(
            out,
            r##"<rect x="{x:.1}" y="{:.1}" width="10" height="10" fill="{c}" stroke="#888"/><text x="{:.1}" y="{:.1}">{}</text>"##,
            yy - 9.0,
            x + 14.0,
            yy,
            escape(label)
        );
    }
}

/// Opens an SVG of the given size with a title.
pub fn open(out: &mut String, width: f64, height: f64, title: &str) {
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-size="11" font-family="sans-serif"><title>{}</title>"#,
        escape(title)
    );
}

pub fn close(out: &mut String) {
    out.push_str("</svg>\n");
}

/// A text label at pixel coordinates.
pub fn label(out: &mut String, x: f64, y: f64, text: &str, anchor: &str) {
    let _ = write!(
        out,
        r#"<text x="{x:.1}" y="{y:.1}" text-anchor="{anchor}" font-weight="bold">{}</text>"#,
        escape(text)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_neutralises_markup() {
        assert_eq!(
            escape(r#"<script>alert("x&y")</script>'"#),
            "&lt;script&gt;alert(&quot;x&amp;y&quot;)&lt;/script&gt;&#39;"
        );
    }

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(ticks(-0.45, 0.45, 4), vec![-0.25, 0.0, 0.25]);
        assert_eq!(tick_label(0.25), "0.25");
    }

    #[test]
    fn to_scale_frames_have_equal_metres() {
        let f = Frame::to_scale(0.0, 0.0, 300.0, 200.0, (-0.4, 0.4), (-0.3, 0.3));
        let mx = f.px(1.0) - f.px(0.0);
        let my = f.py(0.0) - f.py(1.0);
        assert!((mx - my).abs() < 1e-9 && mx > 0.0);
        assert!(f.x.0 <= -0.4 && f.y.1 >= 0.3);
    }
}
