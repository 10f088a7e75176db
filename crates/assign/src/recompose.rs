//! Re-decomposition of a fragmented region into few convex pieces.
//!
//! Repeated splits by nearly parallel bisectors leave thin convex strips that
//! cannot be merged pairwise into convex unions. This rebuilds the region
//! from its outline: the pieces' vertices are identified within `eps`, edges
//! are split at T-junctions, shared edges cancel, what remains is the
//! outline (outer loops counter-clockwise, holes clockwise); each outline
//! polygon is triangulated on its own vertices (geo's earcut) and the
//! triangles are merged back greedily while their unions stay convex
//! (Hertel-Mehlhorn). Only existing vertices are used, so the border with
//! every neighbour is unchanged; the result is accepted only if its area
//! matches the old one to rounding.

use crate::region::{edge_box, merge_greedily_ids, ring_is_convex, ring_signed_area};
use geo::{Coord, LineString, Polygon, TriangulateEarcut};

/// The convex pieces of the region whose pieces are `rings`, or `None` when
/// the outline cannot be rebuilt reliably (then keep the old pieces).
pub(crate) fn recompose(rings: &[Vec<Coord<f64>>], eps: f64) -> Option<Vec<Vec<Coord<f64>>>> {
    // 1. identify vertices within eps
    let total: usize = rings.iter().map(Vec::len).sum();
    let mut pts: Vec<Coord<f64>> = Vec::with_capacity(total);
    let mut order: Vec<usize> = Vec::with_capacity(total);
    for r in rings {
        pts.extend_from_slice(r);
    }
    order.extend(0..pts.len());
    order.sort_unstable_by(|&a, &b| pts[a].x.total_cmp(&pts[b].x));
    let mut canon: Vec<usize> = (0..pts.len()).collect();
    for (k, &a) in order.iter().enumerate() {
        if canon[a] != a {
            continue;
        }
        for &b in order[k + 1..].iter() {
            if pts[b].x - pts[a].x > eps {
                break;
            }
            if canon[b] == b && (pts[b].y - pts[a].y).abs() <= eps {
                canon[b] = a;
            }
        }
    }
    let mut idx_rings: Vec<Vec<usize>> = Vec::with_capacity(rings.len());
    let mut offset = 0;
    for r in rings {
        let mut ir: Vec<usize> = (offset..offset + r.len()).map(|i| canon[i]).collect();
        ir.dedup();
        while ir.len() > 1 && ir.first() == ir.last() {
            ir.pop();
        }
        offset += r.len();
        if ir.len() >= 3 {
            idx_rings.push(ir);
        }
    }
    // the vertices the rings use
    let mut is_vertex = vec![false; pts.len()];
    for &c in idx_rings.iter().flatten() {
        is_vertex[c] = true;
    }

    // 2. split edges at T-junctions, 3. cancel shared edges. An edge looks
    // at the vertices in its box (by x, then y; 2 eps and rounding around
    // it: one farther out cannot lie on the edge within eps), in the order
    // of their indices, so `on` is filled alike whatever the order of
    // equal x in `by_x` (the finite vertices in `order`, which is by x)
    let by_x: Vec<(f64, usize)> = order
        .iter()
        .filter(|&&c| is_vertex[c] && pts[c].x.is_finite() && pts[c].y.is_finite())
        .map(|&c| (pts[c].x, c))
        .collect();
    let mut near: Vec<usize> = Vec::new();
    // the directed boundary edges, counted: an edge and its reverse cancel
    let mut directed: Vec<(usize, usize)> = Vec::with_capacity(2 * total);
    let mut on: Vec<(f64, usize)> = Vec::new();
    for ir in &idx_rings {
        let n = ir.len();
        for i in 0..n {
            let (a, b) = (ir[i], ir[(i + 1) % n]);
            let (pa, pb) = (pts[a], pts[b]);
            let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
            let l2 = dx * dx + dy * dy;
            let len = l2.sqrt();
            on.clear();
            if len > 2.0 * eps {
                let (x_lo, x_hi, y_lo, y_hi) = edge_box(&pa, &pb, eps);
                near.clear();
                let from = by_x.partition_point(|p| p.0 < x_lo);
                near.extend(
                    by_x[from..]
                        .iter()
                        .take_while(|p| p.0 <= x_hi)
                        .filter(|p| pts[p.1].y >= y_lo && pts[p.1].y <= y_hi)
                        .map(|p| p.1),
                );
                near.sort_unstable();
                for &c in &near {
                    if c == a || c == b {
                        continue;
                    }
                    let p = pts[c];
                    let t = ((p.x - pa.x) * dx + (p.y - pa.y) * dy) / l2;
                    if t * len <= eps || (1.0 - t) * len <= eps {
                        continue;
                    }
                    let dist = ((p.x - pa.x) * dy - (p.y - pa.y) * dx).abs() / len;
                    if dist <= eps {
                        on.push((t, c));
                    }
                }
                on.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
            }
            let mut prev = a;
            for &(_, c) in on.iter().chain(std::iter::once(&(1.0, b))) {
                if c != prev {
                    directed.push((prev, c));
                }
                prev = c;
            }
        }
    }
    // per pair of vertices, the edges one way less those the other way:
    // what is left over is boundary, that many times in the direction of
    // the surplus. Summed in the order of the pairs, so the boundary (and
    // the loops chained from it) does not depend on a hash's order
    let mut signed: Vec<((usize, usize), i32)> =
        directed.iter().map(|&(u, w)| if u < w { ((u, w), 1) } else { ((w, u), -1) }).collect();
    signed.sort_unstable_by_key(|e| e.0);
    // per vertex (an index into `pts`), the ends of its boundary edges
    let mut out_edges: Vec<Vec<usize>> = vec![Vec::new(); pts.len()];
    let mut n_edges = 0;
    let mut k = 0;
    while k < signed.len() {
        let (u, w) = signed[k].0;
        let mut net = 0;
        while k < signed.len() && signed[k].0 == (u, w) {
            net += signed[k].1;
            k += 1;
        }
        let (from, to) = if net > 0 { (u, w) } else { (w, u) };
        for _ in 0..net.unsigned_abs() {
            out_edges[from].push(to);
            n_edges += 1;
        }
    }
    if n_edges < 3 {
        return None;
    }

    // 4. chain the boundary into loops, leaving each vertex by the most
    // clockwise turn so pinched lobes close separately
    let mut loops: Vec<Vec<usize>> = Vec::new();
    let mut used = 0;
    let starts: Vec<usize> = (0..out_edges.len()).filter(|&v| !out_edges[v].is_empty()).collect();
    for &s in &starts {
        while !out_edges[s].is_empty() {
            let mut lp = vec![s];
            let mut prev = s;
            let mut cur = out_edges[s].pop()?;
            used += 1;
            let mut guard = 0;
            while cur != s {
                lp.push(cur);
                guard += 1;
                if guard > n_edges {
                    return None;
                }
                let outs = &mut out_edges[cur];
                if outs.is_empty() {
                    return None;
                }
                let (ip, ic) = (pts[prev], pts[cur]);
                let (inx, iny) = (ic.x - ip.x, ic.y - ip.y);
                // turn angle in (-pi, pi]: most negative = most clockwise
                // (the first of equal ones), each edge's angle once
                let ang = |w: usize| {
                    let pw = pts[w];
                    let (ox, oy) = (pw.x - ic.x, pw.y - ic.y);
                    (inx * oy - iny * ox).atan2(inx * ox + iny * oy)
                };
                let mut pick = 0;
                if outs.len() > 1 {
                    let mut best = ang(outs[0]);
                    for (k, &w) in outs.iter().enumerate().skip(1) {
                        let a = ang(w);
                        if a.total_cmp(&best).is_lt() {
                            (pick, best) = (k, a);
                        }
                    }
                }
                let next = outs.swap_remove(pick);
                used += 1;
                prev = cur;
                cur = next;
            }
            loops.push(lp);
        }
    }
    if used != n_edges {
        return None;
    }

    // 5. outer loops and holes
    let coords = |lp: &[usize]| -> Vec<Coord<f64>> { lp.iter().map(|&i| pts[i]).collect() };
    // (outer loop, its holes)
    type Outline = (Vec<Coord<f64>>, Vec<LineString<f64>>);
    let mut outers: Vec<Outline> = Vec::new();
    let mut holes: Vec<Vec<Coord<f64>>> = Vec::new();
    for lp in &loops {
        let c = coords(lp);
        let a = ring_signed_area(&c);
        if a > 0.0 {
            outers.push((c, Vec::new()));
        } else if a < 0.0 {
            holes.push(c);
        }
    }
    for h in holes {
        let p = h[0];
        let owner = outers.iter_mut().find(|(o, _)| winding_contains(o, &p))?;
        owner.1.push(LineString(h));
    }

    // 6. triangulate and merge
    // (a triangulation has two triangles fewer than its vertices per outline)
    let mut pieces: Vec<Vec<Coord<f64>>> = Vec::with_capacity(total);
    for (outer, interiors) in outers {
        let poly = Polygon::new(LineString(outer), interiors);
        for t in poly.earcut_triangles_iter() {
            let mut tri = vec![t.v1(), t.v2(), t.v3()];
            let a = ring_signed_area(&tri);
            if a < 0.0 {
                tri.reverse();
            }
            if a.abs() > 0.0 {
                pieces.push(tri);
            }
        }
    }
    let before: f64 = rings.iter().map(|r| ring_signed_area(r)).sum();
    let after: f64 = pieces.iter().map(|r| ring_signed_area(r)).sum();
    if (before - after).abs() > 1e-9 * before.abs().max(eps) {
        return None;
    }
    let triangles = pieces.len();
    let ids = merge_greedily_ids(&mut pieces, eps);
    // a merged piece passed `ring_is_convex` within eps when it was made,
    // so it passes within the wider 1000 eps too: only the triangles left
    // as they came are asked
    pieces.iter().zip(&ids).all(|(p, &id)| id >= triangles || ring_is_convex(p, 1000.0 * eps)).then_some(pieces)
}

/// Winding-number point-in-polygon for a closed ring (no repeat).
fn winding_contains(r: &[Coord<f64>], p: &Coord<f64>) -> bool {
    let n = r.len();
    let mut w = 0i32;
    for i in 0..n {
        let (a, b) = (r[i], r[(i + 1) % n]);
        let c = (b.x - a.x) * (p.y - a.y) - (p.x - a.x) * (b.y - a.y);
        if a.y <= p.y {
            if b.y > p.y && c > 0.0 {
                w += 1;
            }
        } else if b.y <= p.y && c < 0.0 {
            w -= 1;
        }
    }
    w != 0
}

#[cfg(test)]
mod tests {
    use crate::region::{HalfPlane, Region};
    use geo::Coord;
    use swarmtrack_core::Vec2;

    fn c(x: f64, y: f64) -> Coord<f64> {
        Coord { x, y }
    }

    #[test]
    fn a_sliced_l_shape_recomposes_into_two_pieces() {
        let mut r = Region::from_convex_pieces([
            vec![c(0.0, 0.0), c(2.0, 0.0), c(2.0, 1.0), c(0.0, 1.0)],
            vec![c(0.0, 1.0), c(1.0, 1.0), c(1.0, 2.0), c(0.0, 2.0)],
        ]);
        // slice into thin strips by slanted lines, as repeated bisector cuts do
        for k in 1..20 {
            let h = HalfPlane::new(Vec2::new(1.0, 0.01 * k as f64), 0.1 * k as f64).unwrap();
            let (a, b) = r.split(&h, 1e-12, 1e-12);
            r = a.union_disjoint(&b);
        }
        assert!(r.piece_count() > 30, "{}", r.piece_count());
        let area = r.area();
        r.merge_pieces(1e-12);
        assert!(r.piece_count() <= 3, "{} pieces left", r.piece_count());
        assert!((r.area() - area).abs() < 1e-12);
        assert!(r.pieces_are_convex(1e-9));
        for p in [Vec2::new(0.5, 1.5), Vec2::new(1.5, 0.5), Vec2::new(0.2, 0.2)] {
            assert!(r.contains(&p, 0.0));
        }
        assert!(!r.contains(&Vec2::new(1.5, 1.5), 1e-12));
    }

    #[test]
    fn a_region_with_a_hole_keeps_it() {
        // a square ring: outer 0..3, hole 1..2, as four convex pieces
        let mut r = Region::from_convex_pieces([
            vec![c(0.0, 0.0), c(3.0, 0.0), c(2.0, 1.0), c(1.0, 1.0)],
            vec![c(3.0, 0.0), c(3.0, 3.0), c(2.0, 2.0), c(2.0, 1.0)],
            vec![c(3.0, 3.0), c(0.0, 3.0), c(1.0, 2.0), c(2.0, 2.0)],
            vec![c(0.0, 3.0), c(0.0, 0.0), c(1.0, 1.0), c(1.0, 2.0)],
        ]);
        for k in 1..8 {
            let h = HalfPlane::new(Vec2::new(0.3, 1.0), 0.37 * k as f64).unwrap();
            let (a, b) = r.split(&h, 1e-12, 1e-12);
            r = a.union_disjoint(&b);
        }
        let area = r.area();
        r.merge_pieces(1e-12);
        assert!((r.area() - area).abs() < 1e-12 && (area - 8.0).abs() < 1e-12);
        assert!(r.pieces_are_convex(1e-9));
        assert!(!r.contains(&Vec2::new(1.5, 1.5), 1e-12), "the hole stays empty");
        assert!(r.contains(&Vec2::new(0.5, 1.5), 0.0));
    }
}
