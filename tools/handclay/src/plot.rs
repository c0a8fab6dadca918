//! Minimal line plots as PNG (no fonts needed: tick values in a 3×5 pixel digit font, titles in
//! the file name and the CSV written beside it).

use anyhow::Result;
use handclay_geometry::image::Rgb;
use std::path::Path;

pub struct Series {
    pub y: Vec<f64>,
    pub x: Option<Vec<f64>>,
    pub color: [u8; 3],
    pub line: bool,
}

impl Series {
    pub fn line(y: &[f64], color: [u8; 3]) -> Self {
        Series {
            y: y.to_vec(),
            x: None,
            color,
            line: true,
        }
    }
    pub fn points(y: &[f64], color: [u8; 3]) -> Self {
        Series {
            y: y.to_vec(),
            x: None,
            color,
            line: false,
        }
    }
    pub fn xy(x: &[f64], y: &[f64], color: [u8; 3]) -> Self {
        Series {
            y: y.to_vec(),
            x: Some(x.to_vec()),
            color,
            line: true,
        }
    }
}

pub struct Plot {
    pub series: Vec<Series>,
}

const DIGITS: [[u8; 5]; 12] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
    [0, 0, 0, 0, 2], // .
    [0, 0, 7, 0, 0], // -
];

fn text(img: &mut Rgb, s: &str, x: i64, y: i64, c: [u8; 3]) {
    let scale = 2;
    for (k, ch) in s.chars().enumerate() {
        let g = match ch {
            '0'..='9' => DIGITS[ch as usize - '0' as usize],
            '.' => DIGITS[10],
            '-' => DIGITS[11],
            _ => continue,
        };
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            img.put(
                                x + (k as i64 * 4 + col) * scale + dx,
                                y + row as i64 * scale + dy,
                                c,
                            );
                        }
                    }
                }
            }
        }
    }
}

fn fmt(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

impl Plot {
    pub fn new() -> Self {
        Plot { series: Vec::new() }
    }

    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn render(&self) -> Rgb {
        let (w, h, m) = (800i64, 420i64, 50i64);
        let mut img = Rgb::new(w as u32, h as u32, [255, 255, 255]);
        let pts = |s: &Series| -> Vec<(f64, f64)> {
            s.y.iter()
                .enumerate()
                .map(|(i, &y)| (s.x.as_ref().map(|x| x[i]).unwrap_or(i as f64), y))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect()
        };
        let all: Vec<(f64, f64)> = self.series.iter().flat_map(pts).collect();
        if all.is_empty() {
            return img;
        }
        let (x0, x1) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let y1 = all.iter().fold(0.0f64, |a, p| a.max(p.1)).max(1e-9) * 1.05;
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        let to = |p: (f64, f64)| {
            (
                m as f64 + (p.0 - x0) / (x1 - x0) * (w - 2 * m) as f64,
                (h - m) as f64 - p.1 / y1 * (h - 2 * m) as f64,
            )
        };
        let axis = [60, 60, 60];
        img.line(to((x0, 0.0)), to((x1, 0.0)), axis, 1);
        img.line(to((x0, 0.0)), to((x0, y1)), axis, 1);
        for k in 0..=4 {
            let v = y1 * k as f64 / 4.0;
            let (px, py) = to((x0, v));
            img.line(
                (px - 4.0, py),
                (w as f64 - m as f64, py),
                [225, 225, 225],
                1,
            );
            text(&mut img, &fmt(v), 4, py as i64 - 5, axis);
            let xv = x0 + (x1 - x0) * k as f64 / 4.0;
            let (qx, qy) = to((xv, 0.0));
            text(&mut img, &fmt(xv), qx as i64 - 8, qy as i64 + 8, axis);
        }
        for s in &self.series {
            let p = pts(s);
            if s.line {
                for w2 in p.windows(2) {
                    img.line(to(w2[0]), to(w2[1]), s.color, 2);
                }
            }
            for q in &p {
                img.dot(to(*q), if s.line { 2 } else { 4 }, s.color);
            }
        }
        img
    }

    pub fn write_png(&self, path: &Path) -> Result<()> {
        self.render().write_png(path)?;
        Ok(())
    }
}
