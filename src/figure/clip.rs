//! Clipping lines to a panel's box, so that a curve leaving the shown range (a fixed
//! `y_range`) is cut at the border instead of drawn over the axes.

/// The part of the segment `a`-`b` inside the box (Liang-Barsky), in display coordinates.
pub(super) fn clip(
    a: (f64, f64),
    b: (f64, f64),
    bx: (f64, f64),
    by: (f64, f64),
) -> Option<[(f64, f64); 2]> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - bx.0),
        (dx, bx.1 - a.0),
        (-dy, a.1 - by.0),
        (dy, by.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some([
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ])
}

/// Pieces of a polyline inside the box, in display coordinates.
pub(super) fn clipped_pieces(
    points: &[(f64, f64)],
    bx: (f64, f64),
    by: (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
            if current.len() > 1 {
                pieces.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        match clip(a, b, bx, by) {
            Some([p, q]) => {
                if current.last() != Some(&p) {
                    if current.len() > 1 {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current = vec![p];
                }
                current.push(q);
            }
            None => {
                if current.len() > 1 {
                    pieces.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() > 1 {
        pieces.push(current);
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_clipped_to_the_box() {
        let b = ((0.0, 1.0), (0.0, 1.0));
        assert_eq!(
            clip((-1.0, 0.5), (2.0, 0.5), b.0, b.1),
            Some([(0.0, 0.5), (1.0, 0.5)])
        );
        assert_eq!(clip((0.0, 2.0), (1.0, 3.0), b.0, b.1), None);
        let pieces = clipped_pieces(&[(0.1, 0.5), (0.2, 5.0), (0.3, 0.5)], b.0, b.1);
        assert_eq!(pieces.len(), 2, "{pieces:?}");
    }
}
