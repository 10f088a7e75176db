//! Exact pruning of coverage constraints.
//!
//! For any agent position `p`, `max_q ||p - t*_q||` over a finite set of
//! ground points is attained at a vertex of their convex hull (the squared
//! distance is convex in `t*`), so constraints of interior points are implied
//! by those of the hull vertices. And a point `w` with
//! `max_{p in B} ||p - w|| <= R` over a box `B` that contains every reachable
//! `x_{k+2}` can never be violated. Dropping both kinds leaves the feasible
//! set, hence the optimum, unchanged.

use swarmtrack_core::Vec2;

/// Indices of the vertices of the convex hull of `points`, counter-clockwise
/// (Andrew's monotone chain). Collinear boundary points are dropped;
/// duplicates appear once. `order` and `out` are work buffers.
pub fn convex_hull_indices(points: &[Vec2], order: &mut Vec<usize>, out: &mut Vec<usize>) {
    out.clear();
    order.clear();
    order.extend(0..points.len());
    if points.len() <= 2 {
        out.extend(order.iter().copied());
        if out.len() == 2 && points[out[0]] == points[out[1]] {
            out.pop();
        }
        return;
    }
    order.sort_unstable_by(|&a, &b| {
        let (pa, pb) = (points[a], points[b]);
        pa.x.total_cmp(&pb.x).then(pa.y.total_cmp(&pb.y))
    });
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    // lower hull
    for &i in order.iter() {
        while out.len() >= 2 && cross(points[out[out.len() - 2]], points[out[out.len() - 1]], points[i]) <= 0.0 {
            out.pop();
        }
        out.push(i);
    }
    // upper hull
    let lower_len = out.len() + 1;
    for &i in order.iter().rev().skip(1) {
        while out.len() >= lower_len && cross(points[out[out.len() - 2]], points[out[out.len() - 1]], points[i]) <= 0.0
        {
            out.pop();
        }
        out.push(i);
    }
    out.pop(); // the first point again
    if out.len() == 2 && points[out[0]] == points[out[1]] {
        out.pop();
    }
}

/// Whether the constraint `||p - (w, 0)|| <= range` holds for every `p` in
/// the box `[lo, hi]` (3-D), i.e. can never bind. Conservative by a relative
/// margin of 1e-9 so that rounding never drops a constraint that could bind.
pub fn never_binds(w: &Vec2, lo: &[f64; 3], hi: &[f64; 3], range: f64) -> bool {
    let far = |lo: f64, hi: f64, c: f64| (lo - c).abs().max((hi - c).abs());
    let de = far(lo[0], hi[0], w.x);
    let dn = far(lo[1], hi[1], w.y);
    let dh = far(lo[2], hi[2], 0.0);
    let r = range * (1.0 - 1e-9);
    de * de + dn * dn + dh * dh <= r * r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_interior_points() {
        let pts = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.5, 0.5),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(0.5, 0.0), // collinear on an edge
            Vec2::new(1.0, 1.0), // duplicate
        ];
        let (mut order, mut out) = (Vec::new(), Vec::new());
        convex_hull_indices(&pts, &mut order, &mut out);
        let mut got: Vec<usize> = out.clone();
        got.sort();
        got.dedup();
        assert_eq!(got.len(), 4);
        for i in got {
            assert!([0, 1, 3, 4, 6].contains(&i));
        }
    }

    #[test]
    fn hull_degenerate_cases() {
        let (mut order, mut out) = (Vec::new(), Vec::new());
        convex_hull_indices(&[], &mut order, &mut out);
        assert!(out.is_empty());
        convex_hull_indices(&[Vec2::new(1.0, 1.0)], &mut order, &mut out);
        assert_eq!(out, vec![0]);
        let same = [Vec2::new(1.0, 1.0); 4];
        convex_hull_indices(&same, &mut order, &mut out);
        assert_eq!(out.len(), 1);
        let line = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(2.0, 2.0)];
        convex_hull_indices(&line, &mut order, &mut out);
        let mut got = out.clone();
        got.sort();
        assert_eq!(got, vec![0, 2]);
    }

    #[test]
    fn reachability_test_is_exact_on_the_box_corner() {
        let lo = [-1.0, -1.0, 10.0];
        let hi = [1.0, 1.0, 12.0];
        let w = Vec2::new(0.0, 0.0);
        let far = (1.0f64 + 1.0 + 144.0).sqrt();
        assert!(never_binds(&w, &lo, &hi, far * 1.001));
        assert!(!never_binds(&w, &lo, &hi, far * 0.999));
    }
}
