//! Small SVG drawing helpers for the report: line plots and projected
//! stick figures, written as inline `<svg>` elements (no external files).

use std::fmt::Write as _;

/// Escapes text for HTML and SVG.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// "Nice" tick positions covering `[lo, hi]` (about `n` of them).
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() * step;
    let mut t = Vec::new();
    let mut x = first;
    while x <= hi + step * 1e-9 {
        t.push(if x.abs() < step * 1e-9 { 0.0 } else { x });
        x += step;
    }
    t
}

fn fmt_tick(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(0.01..1000.0).contains(&a) {
        format!("{x:.1e}")
    } else if (x - x.round()).abs() < 1e-9 {
        format!("{}", x.round() as i64)
    } else {
        let s = format!("{x:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// One series of a line plot.
pub struct Series {
    pub name: String,
    pub color: &'static str,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
}

/// A line plot with axes, ticks and a legend.
pub struct LinePlot {
    pub width: f64,
    pub height: f64,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical marks (x positions) drawn as thin ticks at the bottom, e.g.
    /// outlier frames.
    pub marks: Vec<(f64, &'static str)>,
}

impl LinePlot {
    pub fn render(&self) -> String {
        let (w, h) = (self.width, self.height);
        // the legend sits in a row of its own under the title, out of the curves
        let legend = self.series.iter().any(|s| !s.name.is_empty());
        let (ml, mr, mt, mb) = (62.0, 16.0, if legend { 48.0 } else { 28.0 }, 44.0);
        let pts = self.series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, f64::NEG_INFINITY);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y1) = (0.0, 1.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        y1 *= 1.05;
        let sx = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
        let sy = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
        let mut o = String::new();
        let _ = write!(
            o,
            r#"<svg class="plot" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="{}">"#,
            esc(&self.title)
        );
        let _ = write!(o, r##"<rect x="0" y="0" width="{w}" height="{h}" fill="#fff"/>"##);
        let _ = write!(o, r#"<text x="{ml}" y="18" class="title">{}</text>"#, esc(&self.title));
        for t in ticks(y0, y1, 5) {
            let y = sy(t);
            let _ = write!(o, r##"<line x1="{ml}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#e4e4e4"/>"##, w - mr);
            let _ = write!(
                o,
                r#"<text x="{}" y="{:.1}" class="tick" text-anchor="end">{}</text>"#,
                ml - 6.0,
                y + 4.0,
                fmt_tick(t)
            );
        }
        for t in ticks(x0, x1, 6) {
            let x = sx(t);
            let _ =
                write!(o, r##"<line x1="{x:.1}" x2="{x:.1}" y1="{}" y2="{}" stroke="#999"/>"##, h - mb, h - mb + 4.0);
            let _ = write!(
                o,
                r#"<text x="{x:.1}" y="{}" class="tick" text-anchor="middle">{}</text>"#,
                h - mb + 16.0,
                fmt_tick(t)
            );
        }
        let _ = write!(
            o,
            r##"<line x1="{ml}" x2="{ml}" y1="{mt}" y2="{}" stroke="#444"/><line x1="{ml}" x2="{}" y1="{}" y2="{}" stroke="#444"/>"##,
            h - mb,
            w - mr,
            h - mb,
            h - mb
        );
        let _ = write!(
            o,
            r#"<text x="{:.1}" y="{}" class="label" text-anchor="middle">{}</text>"#,
            (ml + w - mr) / 2.0,
            h - 8.0,
            esc(&self.x_label)
        );
        let _ = write!(
            o,
            r#"<text x="14" y="{:.1}" class="label" text-anchor="middle" transform="rotate(-90 14 {:.1})">{}</text>"#,
            (mt + h - mb) / 2.0,
            (mt + h - mb) / 2.0,
            esc(&self.y_label)
        );
        for &(x, color) in &self.marks {
            let px = sx(x);
            let _ = write!(
                o,
                r#"<line x1="{px:.1}" x2="{px:.1}" y1="{}" y2="{}" stroke="{color}" stroke-width="1"/>"#,
                h - mb - 8.0,
                h - mb
            );
        }
        for s in &self.series {
            let mut d = String::new();
            let screen = s.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|&(x, y)| (sx(x), sy(y)));
            for (k, (x, y)) in envelope(screen).into_iter().enumerate() {
                let _ = write!(d, "{}{x:.1},{y:.1}", if k == 0 { "M" } else { " L" });
            }
            let dash = if s.dashed { r#" stroke-dasharray="6 4""# } else { "" };
            let _ = write!(o, r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6"{dash}/>"#, s.color);
        }
        let mut x = ml;
        for s in self.series.iter().filter(|s| !s.name.is_empty()) {
            let y = 36.0;
            let dash = if s.dashed { r#" stroke-dasharray="6 4""# } else { "" };
            let _ = write!(
                o,
                r#"<line x1="{x}" x2="{}" y1="{y}" y2="{y}" stroke="{}" stroke-width="2"{dash}/>"#,
                x + 22.0,
                s.color
            );
            let _ = write!(o, r#"<text x="{}" y="{}" class="tick">{}</text>"#, x + 28.0, y + 4.0, esc(&s.name));
            // (11 px type: about 6.5 px a character)
            x += 28.0 + 6.5 * s.name.chars().count() as f64 + 24.0;
        }
        o.push_str("</svg>");
        o
    }
}

/// Width (px) of the columns in which [`envelope`] thins a line.
const COLUMN: f64 = 0.5;

/// The points of a line (screen units) with each run of consecutive points
/// inside one [`COLUMN`] cut to its first, lowest, highest and last point,
/// in their order: the same picture (the line covers the same heights in
/// that column, a one-frame spike included) from a few points a column, where
/// a take's every frame would be tens.
fn envelope(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    // the points of the current column
    let mut run: Vec<(f64, f64)> = Vec::new();
    let flush = |run: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>| {
        if run.is_empty() {
            return;
        }
        let lo = (0..run.len()).fold(0, |m, i| if run[i].1 < run[m].1 { i } else { m });
        let hi = (0..run.len()).fold(0, |m, i| if run[i].1 > run[m].1 { i } else { m });
        let mut keep = [0, lo.min(hi), lo.max(hi), run.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for i in keep {
            if i != last {
                out.push(run[i]);
                last = i;
            }
        }
        run.clear();
    };
    let mut col = f64::NAN;
    for p in points {
        let c = (p.0 / COLUMN).floor();
        if c != col {
            flush(&mut run, &mut out);
            col = c;
        }
        run.push(p);
    }
    flush(&mut run, &mut out);
    out
}

/// A point of a drawing (world units).
type P2 = (f64, f64);

/// A 2-D drawing in world units (metres), fitted into a panel.
#[derive(Default)]
pub struct Figure {
    /// From, to, colour, width.
    pub lines: Vec<(P2, P2, &'static str, f64)>,
    /// Centre, radius, colour.
    pub dots: Vec<(P2, f64, &'static str)>,
    pub labels: Vec<(P2, String)>,
}

impl Figure {
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), color: &'static str, width: f64) {
        self.lines.push((a, b, color, width));
    }
    pub fn dot(&mut self, p: (f64, f64), r: f64, color: &'static str) {
        self.dots.push((p, r, color));
    }
    /// The bounding box of the drawing.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let mut b = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut add = |p: (f64, f64)| {
            if p.0.is_finite() && p.1.is_finite() {
                b = (b.0.min(p.0), b.1.min(p.1), b.2.max(p.0), b.3.max(p.1));
            }
        };
        for l in &self.lines {
            add(l.0);
            add(l.1);
        }
        for d in &self.dots {
            add(d.0);
        }
        b
    }
    /// Renders into `w x h` pixels with the given world box (x0, y0, x1, y1),
    /// world y up.
    pub fn render(&self, w: f64, h: f64, bx: (f64, f64, f64, f64), title: &str) -> String {
        let pad = 14.0;
        let top = 24.0;
        let scale = ((w - 2.0 * pad) / (bx.2 - bx.0).max(1e-6)).min((h - pad - top) / (bx.3 - bx.1).max(1e-6));
        let cx = (bx.0 + bx.2) / 2.0;
        let cy = (bx.1 + bx.3) / 2.0;
        let px = |p: (f64, f64)| (w / 2.0 + (p.0 - cx) * scale, top + (h - pad - top) / 2.0 - (p.1 - cy) * scale);
        let mut o = String::new();
        let _ = write!(
            o,
            r#"<svg class="fig" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="{}">"#,
            esc(title)
        );
        let _ = write!(o, r##"<rect x="0" y="0" width="{w}" height="{h}" fill="#fbfbfb" stroke="#ddd"/>"##);
        let _ = write!(o, r#"<text x="8" y="16" class="title">{}</text>"#, esc(title));
        for &(a, b, c, sw) in &self.lines {
            let (a, b) = (px(a), px(b));
            let _ = write!(
                o,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{c}" stroke-width="{sw}" stroke-linecap="round"/>"#,
                a.0, a.1, b.0, b.1
            );
        }
        for &(p, r, c) in &self.dots {
            let p = px(p);
            let _ = write!(o, r#"<circle cx="{:.1}" cy="{:.1}" r="{r}" fill="{c}"/>"#, p.0, p.1);
        }
        for (p, t) in &self.labels {
            let p = px(*p);
            let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" class="tick">{}</text>"#, p.0 + 4.0, p.1 - 3.0, esc(t));
        }
        o.push_str("</svg>");
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.013, 0.87, 4);
        assert!(t.first().unwrap() >= &0.013 && t.last().unwrap() <= &0.87 && t.len() >= 3, "{t:?}");
    }

    #[test]
    fn plots_escape_text_and_close_their_svg() {
        let p = LinePlot {
            width: 300.0,
            height: 200.0,
            title: "a < b & c".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                name: "s".into(),
                color: "#000",
                points: vec![(0.0, 1.0), (1.0, 2.0)],
                dashed: false,
            }],
            marks: vec![],
        };
        let s = p.render();
        assert!(s.contains("a &lt; b &amp; c") && s.ends_with("</svg>") && s.contains("<path d=\"M"));
    }

    #[test]
    fn a_dense_line_keeps_its_ends_and_extremes_per_column() {
        // 100 points a pixel, a one-point spike in the middle
        let pts: Vec<(f64, f64)> =
            (0..1000).map(|i| (i as f64 * 0.01, if i == 537 { 90.0 } else { 50.0 + (i % 7) as f64 })).collect();
        let e = envelope(pts.iter().copied());
        assert!(e.len() <= 4 * 20 && e.len() >= 2 * 20, "{} points", e.len());
        assert_eq!((e[0], *e.last().unwrap()), (pts[0], pts[999]));
        assert!(e.contains(&pts[537]));
        // every column covers the heights its points cover, in order of x
        for c in 0..20 {
            let inside = |p: &&(f64, f64)| (p.0 / COLUMN).floor() == c as f64;
            let (a, b): (Vec<_>, Vec<_>) = (pts.iter().filter(inside).collect(), e.iter().filter(inside).collect());
            let range = |v: &[&(f64, f64)]| v.iter().fold((f64::MAX, f64::MIN), |r, p| (r.0.min(p.1), r.1.max(p.1)));
            assert_eq!(range(&a), range(&b), "column {c}");
        }
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
        // a sparse line is kept whole
        let sparse: Vec<(f64, f64)> = (0..10).map(|i| (i as f64 * 3.0, i as f64)).collect();
        assert_eq!(envelope(sparse.iter().copied()), sparse);
    }
}
