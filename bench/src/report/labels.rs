//! Placing point labels so that they overlap neither each other nor the points:
//! greedy, in pixel space. Each label tries rings of growing radius around its point
//! (12 directions per ring) and takes the first box that is free and inside the plot;
//! a label put away from its point gets a leader line.

/// A box in pixels: `x0 <= x < x1`, `y0 <= y < y1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixBox {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl PixBox {
    fn around(p: (i32, i32), r: i32) -> PixBox {
        PixBox {
            x0: p.0 - r,
            y0: p.1 - r,
            x1: p.0 + r + 1,
            y1: p.1 + r + 1,
        }
    }
    fn overlaps(&self, o: &PixBox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    fn inside(&self, o: &PixBox) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }
    /// The point of the box nearest to `p` (where a leader line ends).
    pub fn nearest(&self, p: (i32, i32)) -> (i32, i32) {
        (
            p.0.clamp(self.x0, self.x1 - 1),
            p.1.clamp(self.y0, self.y1 - 1),
        )
    }
}

/// Where a label goes: its box (top-left is where the text starts) and whether it
/// needs a leader line back to its point.
#[derive(Clone, Copy, Debug)]
pub struct Placed {
    pub b: PixBox,
    pub leader: bool,
}

/// Places one label of `sizes[i]` (width, height in pixels) per point `points[i]`
/// inside `area`, keeping clear of every point (a `marker` radius around it) and of the
/// labels placed before. Labels that find no free place go to their first candidate
/// (they may then overlap; with the rings used here that needs hundreds of points in a
/// few pixels).
pub fn place(
    points: &[(i32, i32)],
    sizes: &[(i32, i32)],
    marker: i32,
    area: PixBox,
) -> Vec<Placed> {
    let obstacles: Vec<PixBox> = points.iter().map(|&p| PixBox::around(p, marker)).collect();
    let mut placed: Vec<PixBox> = Vec::with_capacity(points.len());
    let mut out = Vec::with_capacity(points.len());
    const RINGS: [i32; 9] = [4, 9, 15, 22, 32, 44, 60, 80, 110];
    for (&p, &(w, h)) in points.iter().zip(sizes) {
        let mut first: Option<PixBox> = None;
        let mut found = None;
        'rings: for (ri, &r) in RINGS.iter().enumerate() {
            for k in 0..12 {
                let a = std::f64::consts::PI * 2.0 * k as f64 / 12.0;
                let (dx, dy) = (a.cos(), -a.sin());
                // The box sits beside the point in direction (dx, dy), `r` pixels off
                // the marker, so a label to the right starts right of the point.
                let cx = p.0 as f64 + dx * (r + marker) as f64 + dx * w as f64 / 2.0;
                let cy = p.1 as f64 + dy * (r + marker) as f64 + dy * h as f64 / 2.0;
                let b = PixBox {
                    x0: (cx - w as f64 / 2.0).round() as i32,
                    y0: (cy - h as f64 / 2.0).round() as i32,
                    x1: (cx + w as f64 / 2.0).round() as i32,
                    y1: (cy + h as f64 / 2.0).round() as i32,
                };
                if !b.inside(&area) {
                    continue;
                }
                first.get_or_insert(b);
                if placed.iter().chain(&obstacles).all(|o| !o.overlaps(&b)) {
                    found = Some((b, ri >= 2));
                    break 'rings;
                }
            }
        }
        let (b, leader) = found.unwrap_or_else(|| {
            let b = first.unwrap_or(PixBox {
                x0: p.0 + marker,
                y0: p.1 - h / 2,
                x1: p.0 + marker + w,
                y1: p.1 - h / 2 + h,
            });
            (b, false)
        });
        placed.push(b);
        out.push(Placed { b, leader });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_of_a_dense_cluster_do_not_overlap() {
        let area = PixBox {
            x0: 0,
            y0: 0,
            x1: 800,
            y1: 600,
        };
        // 40 points within 20 pixels of each other
        let pts: Vec<(i32, i32)> = (0..40)
            .map(|i| (400 + (i % 5) * 4, 300 + (i / 5) * 3))
            .collect();
        let sizes = vec![(14, 12); pts.len()];
        let placed = place(&pts, &sizes, 4, area);
        for (i, a) in placed.iter().enumerate() {
            assert!(a.b.inside(&area));
            for b in &placed[i + 1..] {
                assert!(!a.b.overlaps(&b.b), "{a:?} overlaps {b:?}");
            }
            for &p in &pts {
                assert!(!a.b.overlaps(&PixBox::around(p, 4)), "{a:?} covers {p:?}");
            }
        }
        assert!(placed.iter().any(|p| p.leader));
    }
}
