//! Regions of `Q` as `geo::MultiPolygon<f64>`, kept as a decomposition into
//! convex pieces.
//!
//! Every region is the union of the convex polygons of its multipolygon
//! (counter-clockwise, no holes, disjoint interiors). That is the shape the
//! update (6.14) produces naturally: the union of two regions is the
//! concatenation of their pieces, and the intersection with a half-plane
//! clips each convex piece. Both halves of a split are computed from the
//! same intersection points, so the two new regions share their border
//! exactly and their areas add up to the area of the union to rounding.
//!
//! The pieces of one region may share edges, so the multipolygon is not
//! "valid" in the OGC sense (which wants touching polygons dissolved); use
//! [`Region::dissolved`] for an OGC-valid outline (plots, exports).

use geo::{BooleanOps, Coord, LineString, MultiPolygon, Polygon};
use swarmtrack_core::{Area, Vec2};

/// `{g : normal . g <= offset}` with a unit `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Unit outward normal.
    pub normal: Vec2,
    /// Offset along the normal (m).
    pub offset: f64,
}

impl HalfPlane {
    /// The half-plane through `point` with outward normal `normal` (any
    /// length > 0). `None` for a zero or non-finite normal.
    pub fn new(normal: Vec2, offset: f64) -> Option<Self> {
        let n = normal.norm();
        if !(n > 0.0 && n.is_finite() && offset.is_finite()) {
            return None;
        }
        Some(Self { normal: normal / n, offset: offset / n })
    }

    /// The bisector half-space `B(y_i, y_j)` of (6.12): the points at least
    /// as close to `y_i` as to `y_j`. `None` when `y_i == y_j`.
    pub fn bisector(yi: &Vec2, yj: &Vec2) -> Option<Self> {
        Self::power_bisector(yi, 0.0, yj, 0.0)
    }

    /// The power bisector: `||g - y_i||^2 - w_i <= ||g - y_j||^2 - w_j`,
    /// i.e. `2 (y_j - y_i) . g <= ||y_j||^2 - ||y_i||^2 + w_i - w_j`. A
    /// straight line, so (6.14) carries over unchanged (DESIGN.md).
    pub fn power_bisector(yi: &Vec2, wi: f64, yj: &Vec2, wj: f64) -> Option<Self> {
        let normal = (yj - yi) * 2.0;
        let offset = yj.norm_squared() - yi.norm_squared() + wi - wj;
        Self::new(normal, offset)
    }

    /// The closed complement `{g : normal . g >= offset}`.
    pub fn complement(&self) -> Self {
        Self { normal: -self.normal, offset: -self.offset }
    }

    /// Signed distance of `p` to the border (negative inside).
    #[inline]
    pub fn signed_distance(&self, p: &Vec2) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

#[inline]
fn v(c: &Coord<f64>) -> Vec2 {
    Vec2::new(c.x, c.y)
}

#[inline]
fn cross(o: &Coord<f64>, a: &Coord<f64>, b: &Coord<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// The box `[x_min, y_min, x_max, y_max]` of a ring's vertices.
fn ring_box(r: &[Coord<f64>]) -> [f64; 4] {
    r.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, c| {
        [b[0].min(c.x), b[1].min(c.y), b[2].max(c.x), b[3].max(c.y)]
    })
}

#[inline]
fn is_finite(p: &Coord<f64>) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

/// The edges of an open ring in order, `(r[i], r[i + 1])` for each `i`,
/// the last closing back to `r[0]` (none for an empty ring).
#[inline]
fn ring_edges<T>(r: &[T]) -> impl Iterator<Item = (&T, &T)> {
    let n = r.len();
    (0..n).map(move |i| (&r[i], &r[if i + 1 == n { 0 } else { i + 1 }]))
}

/// The corners of an open ring in order, `(r[i], r[i + 1], r[i + 2])`
/// for each `i`, wrapping round.
#[inline]
fn ring_corners<T>(r: &[T]) -> impl Iterator<Item = (&T, &T, &T)> {
    let n = r.len();
    (0..n).map(move |i| {
        let j = if i + 1 >= n { i + 1 - n } else { i + 1 };
        let k = if j + 1 >= n { j + 1 - n } else { j + 1 };
        (&r[i], &r[j], &r[k])
    })
}

/// The open ring of a piece (without the closing repeat).
#[inline]
pub fn ring(p: &Polygon<f64>) -> &[Coord<f64>] {
    let c = &p.exterior().0;
    if c.len() > 1 && c.first() == c.last() { &c[..c.len() - 1] } else { c }
}

/// Signed area of an open ring (positive counter-clockwise).
pub fn ring_signed_area(r: &[Coord<f64>]) -> f64 {
    let n = r.len();
    if n < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for (a, b) in ring_edges(r) {
        s += a.x * b.y - b.x * a.y;
    }
    0.5 * s
}

fn make_piece(mut pts: Vec<Coord<f64>>, eps: f64) -> Option<Polygon<f64>> {
    // drop consecutive duplicates (within eps)
    pts.dedup_by(|a, b| (a.x - b.x).abs() <= eps && (a.y - b.y).abs() <= eps);
    while pts.len() > 1 {
        let (f, l) = (pts[0], pts[pts.len() - 1]);
        if (f.x - l.x).abs() <= eps && (f.y - l.y).abs() <= eps {
            pts.pop();
        } else {
            break;
        }
    }
    if pts.len() < 3 {
        return None;
    }
    // drop slivers narrower than eps (area <= eps * perimeter / 2): they
    // carry no area worth counting and their near-reversing turns would
    // break convexity; points in them are within eps of the neighbours
    let n = pts.len();
    let area = ring_signed_area(&pts);
    // the perimeter's square roots only when an upper bound (|dx| + |dy|
    // per edge, with room for rounding) does not already decide: the test
    // is the same, only cheaper
    let bound: f64 =
        (0..n).map(|i| (pts[(i + 1) % n].x - pts[i].x).abs() + (pts[(i + 1) % n].y - pts[i].y).abs()).sum();
    let surely_wide = area > 0.5 * eps * (bound * (1.0 + 1e-9));
    if !surely_wide {
        let perimeter: f64 = (0..n).map(|i| (pts[(i + 1) % n].x - pts[i].x).hypot(pts[(i + 1) % n].y - pts[i].y)).sum();
        if area <= 0.5 * eps * perimeter {
            return None;
        }
    }
    Some(Polygon::new(LineString(pts), vec![]))
}

/// Splits a convex ring by `h`: `(inside, outside)` with shared intersection
/// points. Vertices within `eps` of the border count as on it (in both).
/// A crossing closer than `weld` to an end of its edge is moved onto that end
/// (both halves alike): both halves then consist of old vertices and points on
/// old edges, so they stay convex, and no new vertex lands next to an old one
/// (the source of needle-thin pieces where three regions meet).
fn split_ring(r: &[Coord<f64>], h: &HalfPlane, eps: f64, weld: f64) -> (Vec<Coord<f64>>, Vec<Coord<f64>>) {
    let n = r.len();
    let mut inside = Vec::with_capacity(n + 2);
    let mut outside = Vec::with_capacity(n + 2);
    let sd = |c: &Coord<f64>| {
        let s = h.signed_distance(&v(c));
        if s.abs() <= eps { 0.0 } else { s }
    };
    let mut s_prev = sd(&r[n - 1]);
    let mut p_prev = r[n - 1];
    for cur in r {
        let s_cur = sd(cur);
        if (s_prev < 0.0 && s_cur > 0.0) || (s_prev > 0.0 && s_cur < 0.0) {
            let t = s_prev / (s_prev - s_cur);
            let len = (cur.x - p_prev.x).hypot(cur.y - p_prev.y);
            let x = if t * len <= weld {
                p_prev
            } else if (1.0 - t) * len <= weld {
                *cur
            } else {
                Coord { x: p_prev.x + t * (cur.x - p_prev.x), y: p_prev.y + t * (cur.y - p_prev.y) }
            };
            inside.push(x);
            outside.push(x);
        }
        if s_cur <= 0.0 {
            inside.push(*cur);
        }
        if s_cur >= 0.0 {
            outside.push(*cur);
        }
        s_prev = s_cur;
        p_prev = *cur;
    }
    (inside, outside)
}

/// Whether `p` is in the closed convex ring (within `eps`).
fn ring_contains(r: &[Coord<f64>], p: &Coord<f64>, eps: f64) -> bool {
    // cross(a, b, p) >= -eps |b - a| for every edge; the square root is only
    // needed when p lies (slightly) outside an edge's line
    let n = r.len();
    (0..n).all(|i| {
        let (a, b) = (&r[i], &r[if i + 1 == n { 0 } else { i + 1 }]);
        let c = cross(a, b, p);
        c >= 0.0 || c * c <= eps * eps * ((b.x - a.x).powi(2) + (b.y - a.y).powi(2))
    })
}

fn point_segment_distance(p: &Vec2, a: &Vec2, b: &Vec2) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 { ((p - a).dot(&ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).norm()
}

fn segments_cross(a: &Coord<f64>, b: &Coord<f64>, c: &Coord<f64>, d: &Coord<f64>) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

/// Whether two convex rings are within `tol` of each other (touch or
/// overlap).
fn rings_touch(a: &[Coord<f64>], b: &[Coord<f64>], tol: f64) -> bool {
    let na = a.len();
    let nb = b.len();
    let vertex_near_edge = |p: &[Coord<f64>], q: &[Coord<f64>]| {
        let nq = q.len();
        p.iter().any(|c| {
            let x = v(c);
            (0..nq).any(|j| point_segment_distance(&x, &v(&q[j]), &v(&q[(j + 1) % nq])) <= tol)
        })
    };
    if vertex_near_edge(a, b) || vertex_near_edge(b, a) {
        return true;
    }
    if ring_contains(a, &b[0], 0.0) || ring_contains(b, &a[0], 0.0) {
        return true;
    }
    (0..na).any(|i| (0..nb).any(|j| segments_cross(&a[i], &a[(i + 1) % na], &b[j], &b[(j + 1) % nb])))
}

/// Whether an open ring is a convex counter-clockwise polygon within `tol`
/// metres: it has positive area, every vertex lies at most `tol` outside the
/// line of every edge longer than `tol` (a global test: a bend split over a
/// few nanometre-long edges passes every local corner test but not this
/// one), and it winds once.
pub(crate) fn ring_is_convex(r: &[Coord<f64>], tol: f64) -> bool {
    if r.len() < 3 {
        return false;
    }
    // a corner that fails says false whatever the area
    match corners_decide(r, tol) {
        Corners::Fail => false,
        Corners::Left { turns } => ring_signed_area(r) > 0.0 && turns == 1,
        Corners::Undecided => ring_signed_area(r) > 0.0 && edges_pass(r, tol) && winds_once(r),
    }
}

/// What the corners of a ring say of [`ring_is_convex`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Corners {
    /// A vertex lies more than `tol` outside the line of the edge before
    /// it (an edge longer than `tol`): [`edges_pass`] is false.
    Fail,
    /// Every corner turns left by more than rounding, in both products
    /// below, and `tol` exceeds the rounding of every product of
    /// [`edges_pass`]. The ring's edge directions then turn round `turns`
    /// times exactly, and [`winds_once`] is whether `turns` is 1; when it
    /// is, the ring is convex, so every vertex is on or left of every
    /// edge's line and [`edges_pass`] is true.
    Left { turns: usize },
    /// Neither: ask [`edges_pass`] and [`winds_once`].
    Undecided,
}

/// Unit roundoff of f64.
const UNIT_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// The corners' test of [`ring_is_convex`], linear in the ring's length.
///
/// Corner `p, q, v` (consecutive) is `cross(p, q, v)`, the product
/// [`edges_pass`] forms for edge `p`-`q` and vertex `v`, and
/// `(q - p) x (v - q)`, the one [`winds_once`] forms. Computed from
/// rounded differences, each is within `4 u` (`u` the unit roundoff) of
/// the sum of its two terms' magnitudes of the exact value, so a corner
/// above `8 u` of that sum turns left exactly. When every corner does, the
/// edge directions turn round a whole number of times, once for each
/// corner where the direction passes from the lower half-plane (angle in
/// `[pi, 2 pi)`) to the upper one (the signs of rounded differences are
/// exact). Each angle of [`winds_once`] then has a positive sine and lies
/// within `20 u` of the exact one, so its sum is within 1e-6 of one turn
/// exactly when `turns` is 1. A ring turning left at every corner and
/// round once is convex; then each exact `cross(p, q, v)` of
/// [`edges_pass`] is at least 0 and its computed value at least
/// `-8 u w len(p, q)` (`w` the ring's width or height), which is above
/// `-tol len` when `tol > 32 u w`.
fn corners_decide(r: &[Coord<f64>], tol: f64) -> Corners {
    let upper = |x: f64, y: f64| y > 0.0 || (y == 0.0 && x > 0.0);
    let mut left = r.len() <= 1 << 20;
    let mut turns = 0;
    // from the corner at r[0]: where `try_merge` joins the two rings, so
    // where a merged ring that is not convex most often bends (the order
    // does not change the outcome)
    let n = r.len();
    for k in 0..n {
        let (p, q, v) = (&r[if k == 0 { n - 1 } else { k - 1 }], &r[k], &r[if k + 1 == n { 0 } else { k + 1 }]);
        let c = cross(p, q, v);
        if c < 0.0 {
            let len = (q.x - p.x).hypot(q.y - p.y);
            if len > tol && c < -tol * len {
                return Corners::Fail;
            }
        }
        if !left {
            continue;
        }
        let terms = ((q.x - p.x) * (v.y - p.y)).abs() + ((q.y - p.y) * (v.x - p.x)).abs();
        let (e1x, e1y) = (q.x - p.x, q.y - p.y);
        let (e2x, e2y) = (v.x - q.x, v.y - q.y);
        let turn = e1x * e2y - e1y * e2x;
        // both also false for NaN
        left = c > 8.0 * UNIT_ROUNDOFF * terms && turn > 8.0 * UNIT_ROUNDOFF * ((e1x * e2y).abs() + (e1y * e2x).abs());
        turns += usize::from(!upper(e1x, e1y) && upper(e2x, e2y));
    }
    if !left {
        return Corners::Undecided;
    }
    // (every coordinate is finite here: a corner with one that is not fails
    // the test above)
    let b = ring_box(r);
    let width = (b[2] - b[0]).max(b[3] - b[1]);
    if tol > 32.0 * UNIT_ROUNDOFF * width { Corners::Left { turns } } else { Corners::Undecided }
}

/// Whether every vertex of `r` lies at most `tol` outside the line of
/// every edge longer than `tol` (quadratic in the ring's length).
fn edges_pass(r: &[Coord<f64>], tol: f64) -> bool {
    for (p, q) in ring_edges(r) {
        // every vertex on or left of the edge's line passes whatever the
        // edge's length: its square root only when one is right of it
        if tol >= 0.0 && r.iter().all(|v| cross(p, q, v) >= 0.0) {
            continue;
        }
        let len = (q.x - p.x).hypot(q.y - p.y);
        if len <= tol {
            continue;
        }
        if r.iter().any(|v| cross(p, q, v) < -tol * len) {
            return false;
        }
    }
    true
}

/// Whether the ring's turning (each corner's signed angle) sums to one
/// counter-clockwise turn, within 1e-6 rad.
fn winds_once(r: &[Coord<f64>]) -> bool {
    let mut total = 0.0;
    for (a, b, c) in ring_corners(r) {
        let (e1x, e1y) = (b.x - a.x, b.y - a.y);
        let (e2x, e2y) = (c.x - b.x, c.y - b.y);
        total += (e1x * e2y - e1y * e2x).atan2(e1x * e2x + e1y * e2y);
    }
    (total - std::f64::consts::TAU).abs() <= 1e-6
}

/// Merges two convex rings that share a chain of edges (same end points
/// within `eps`, opposite directions) when their union is convex. The whole
/// shared chain is removed, so pieces whose common border was split into
/// several collinear edges merge without leaving a spike.
pub(crate) fn try_merge(a: &[Coord<f64>], b: &[Coord<f64>], eps: f64) -> Option<Vec<Coord<f64>>> {
    let close = |p: &Coord<f64>, q: &Coord<f64>| (p.x - q.x).abs() <= eps && (p.y - q.y).abs() <= eps;
    let (na, nb) = (a.len(), b.len());
    for i in 0..na {
        let (a_i, a_next) = (&a[i], &a[if i + 1 == na { 0 } else { i + 1 }]);
        for j in 0..nb {
            // edge a[i] -> a[i+1] is edge b[j+1] -> b[j] reversed
            if !(close(&b[j], a_next) && close(&b[if j + 1 == nb { 0 } else { j + 1 }], a_i)) {
                continue;
            }
            // grow the shared chain: forward along a (backward along b) ...
            let mut fwd = 1;
            while fwd < na.min(nb) - 1 && close(&a[(i + 1 + fwd) % na], &b[(j + nb * 2 - fwd) % nb]) {
                fwd += 1;
            }
            // ... and backward along a (forward along b)
            let mut back = 0;
            while fwd + back < na.min(nb) - 1 && close(&a[(i + na * 2 - 1 - back) % na], &b[(j + 2 + back) % nb]) {
                back += 1;
            }
            let first = (i + na - back) % na; // chain start on a
            let len = fwd + back; // edges in the chain
            let last = (first + len) % na; // chain end on a
            // a from the chain end round to the chain start ...
            let mut out = Vec::with_capacity(na + nb);
            for k in 0..=(na - len) {
                out.push(a[(last + k) % na]);
            }
            // ... then b between the chain's ends: b after a[first] up to
            // before a[last]
            let b_after_start = (j + 2 + back) % nb;
            for k in 0..(nb - len - 1) {
                out.push(b[(b_after_start + k) % nb]);
            }
            if !ring_is_convex(&out, eps) {
                return None;
            }
            return Some(out);
        }
    }
    None
}

/// Merges rings pairwise while some pair merges ([`try_merge`]): the first
/// pair in the order `(0, 1), (0, 2), ..., (1, 2), ...` that merges becomes
/// one ring at the first's place, the last ring moves to the second's, and
/// the scan starts again from the first pair. A pair of rings that did not
/// merge is not tried again while both are unchanged (the result would be
/// the same: `try_merge` depends on the two rings alone), so the merges and
/// their order are those of trying every pair on every scan, at the cost of
/// trying each new pair once. Returns whether any pair merged.
pub(crate) fn merge_greedily(rings: &mut Vec<Vec<Coord<f64>>>, eps: f64) -> bool {
    let start = rings.len();
    merge_greedily_ids(rings, eps).iter().any(|&id| id >= start)
}

/// [`merge_greedily`], returning each ring's identity: below the starting
/// count for a ring as it came, at least that for one that merged.
pub(crate) fn merge_greedily_ids(rings: &mut Vec<Vec<Coord<f64>>>, eps: f64) -> Vec<usize> {
    // each ring's identity; a merged ring gets a new one. Identities stay
    // below twice the starting count (one per merge, fewer merges than rings)
    let mut ids: Vec<usize> = (0..rings.len()).collect();
    let mut next = rings.len();
    let mut failed = FailedPairs::new(2 * rings.len());
    'scan: loop {
        for i in 0..rings.len() {
            for j in (i + 1)..rings.len() {
                if failed.contains(ids[i], ids[j]) {
                    continue;
                }
                match try_merge(&rings[i], &rings[j], eps) {
                    Some(m) => {
                        rings[i] = m;
                        rings.swap_remove(j);
                        ids[i] = next;
                        ids.swap_remove(j);
                        next += 1;
                        continue 'scan;
                    }
                    None => failed.insert(ids[i], ids[j]),
                }
            }
        }
        return ids;
    }
}

/// The ordered pairs of ring identities (below `width`) that did not merge:
/// a bit matrix, or a set when the matrix would be large.
enum FailedPairs {
    Bits { width: usize, words: Vec<u64> },
    Set(std::collections::HashSet<(usize, usize)>),
}

impl FailedPairs {
    /// Up to 2,048 identities as bits (at most 512 KiB).
    fn new(width: usize) -> Self {
        if width <= 2048 {
            Self::Bits { width, words: vec![0; (width * width).div_ceil(64)] }
        } else {
            Self::Set(Default::default())
        }
    }

    fn contains(&self, a: usize, b: usize) -> bool {
        match self {
            Self::Bits { width, words } => {
                let k = a * width + b;
                words[k / 64] >> (k % 64) & 1 == 1
            }
            Self::Set(set) => set.contains(&(a, b)),
        }
    }

    fn insert(&mut self, a: usize, b: usize) {
        match self {
            Self::Bits { width, words } => {
                let k = a * *width + b;
                words[k / 64] |= 1 << (k % 64);
            }
            Self::Set(set) => {
                set.insert((a, b));
            }
        }
    }
}

/// The box `(x_lo, x_hi, y_lo, y_hi)` around edge `a`-`b`, widened by
/// 2 `eps` and rounding: a point outside it cannot lie on the edge within
/// `eps` (the T-junction searches skip it without computing its distance).
pub(crate) fn edge_box(a: &Coord<f64>, b: &Coord<f64>, eps: f64) -> (f64, f64, f64, f64) {
    let margin = 2.0 * eps + 1e-12 * (a.x.abs() + a.y.abs() + b.x.abs() + b.y.abs());
    (a.x.min(b.x) - margin, a.x.max(b.x) + margin, a.y.min(b.y) - margin, a.y.max(b.y) + margin)
}

/// Splits every edge of every ring at the vertices of the other rings that
/// lie on it (within `eps`), inserting their projections, so that pieces
/// meeting along part of an edge (a T-junction) share whole edges and can be
/// merged. The shapes are unchanged up to `eps`. `all` holds the rings'
/// finite vertices sorted by x (repeats may be among them: a repeat finds
/// what its first copy found); a vertex that is not finite is never on an
/// edge.
fn insert_t_junctions(rings: &mut [Vec<Coord<f64>>], all: &[Coord<f64>], eps: f64) {
    if rings.len() < 2 {
        return;
    }
    // an edge looks only at the vertices in its box's x range (which ones
    // lie on it does not depend on the order they are looked at: equal t
    // give equal points, and `on` is sorted by t and rid of repeats)
    let mut on: Vec<(f64, Coord<f64>)> = Vec::new();
    for r in rings.iter_mut() {
        let mut out = Vec::with_capacity(r.len() + 4);
        for (&a, &b) in ring_edges(r) {
            out.push(a);
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let l2 = dx * dx + dy * dy;
            if l2 <= 4.0 * eps * eps {
                continue;
            }
            let len = l2.sqrt();
            let (x_lo, x_hi, y_lo, y_hi) = edge_box(&a, &b, eps);
            on.clear();
            let from = all.partition_point(|p| p.x < x_lo);
            for p in all[from..].iter().take_while(|p| p.x <= x_hi) {
                if p.y < y_lo || p.y > y_hi {
                    continue;
                }
                let t = ((p.x - a.x) * dx + (p.y - a.y) * dy) / l2;
                if t * len <= eps || (1.0 - t) * len <= eps {
                    continue;
                }
                let q = Coord { x: a.x + t * dx, y: a.y + t * dy };
                if (q.x - p.x).hypot(q.y - p.y) <= eps {
                    on.push((t, q));
                }
            }
            on.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
            on.dedup_by(|x, y| (x.0 - y.0) * len <= eps);
            out.extend(on.iter().map(|(_, q)| *q));
        }
        *r = out;
    }
}

/// Removes vertices where the ring goes straight on (within `eps`).
fn drop_collinear(mut r: Vec<Coord<f64>>, eps: f64) -> Vec<Coord<f64>> {
    let mut k = 0;
    while k < r.len() && r.len() > 3 {
        let n = r.len();
        let prev = r[(k + n - 1) % n];
        let next = r[(k + 1) % n];
        // the same test as `|cross| <= eps max(|next - prev|, eps)` and
        // going on (not back): the square root only when an upper bound of
        // the length (|dx| + |dy|, with room for rounding) does not decide
        let ahead = ((r[k].x - prev.x) * (next.x - r[k].x) + (r[k].y - prev.y) * (next.y - r[k].y)) >= 0.0;
        let c = cross(&prev, &r[k], &next).abs();
        let (dx, dy) = (next.x - prev.x, next.y - prev.y);
        let surely_bent = c > eps * ((dx.abs() + dy.abs()) * (1.0 + 1e-9)).max(eps);
        let straight = ahead && !surely_bent && c <= eps * dx.hypot(dy).max(eps);
        if straight {
            r.remove(k);
        } else {
            k += 1;
        }
    }
    r
}

/// Clips convex ring `subject` by convex ring `clip` (both CCW).
fn clip_convex(subject: &[Coord<f64>], clip: &[Coord<f64>], eps: f64) -> Vec<Coord<f64>> {
    let mut out: Vec<Coord<f64>> = subject.to_vec();
    let n = clip.len();
    for i in 0..n {
        if out.len() < 3 {
            return Vec::new();
        }
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        // inside = left of a->b: normal = (dy, -dx) pointing right (outside)
        let normal = Vec2::new(b.y - a.y, -(b.x - a.x));
        let Some(h) = HalfPlane::new(normal, normal.dot(&v(&a))) else { continue };
        out = split_ring(&out, &h, eps, 0.0).0;
    }
    out
}

/// A region with more pieces than this after pairwise merging is rebuilt
/// from its outline ([`crate::recompose`]).
const RECOMPOSE_ABOVE: usize = 3;

/// A region of `Q`: a union of convex pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    shape: MultiPolygon<f64>,
    /// Each piece's bounding box `[e_lo, n_lo, e_hi, n_hi]`, so containment
    /// tests skip far pieces without touching their edges.
    boxes: Vec<[f64; 4]>,
    /// The box around all of them (a point outside it, with the same
    /// slack, is in no piece).
    bounds: [f64; 4],
}

/// How far beyond a piece's bounding box (in units of `eps`) a point is
/// still tested against its edges. The edge test accepts points within
/// `eps` of every edge line, which near a vertex of angle `a` reaches
/// `eps / sin(a / 2)` beyond it; the box keeps that to this many `eps`
/// (vertex angles above about 0.1 degree are unaffected).
const BOX_SLACK: f64 = 1e3;

/// Box `b` widened by `slack` on every side.
fn widen(b: &[f64; 4], slack: f64) -> [f64; 4] {
    [b[0] - slack, b[1] - slack, b[2] + slack, b[3] + slack]
}

/// Whether `p` lies in the closed box `b` (`[e_lo, n_lo, e_hi, n_hi]`);
/// false for NaN. Every containment test asks it first, of a box widened
/// by [`BOX_SLACK`] `eps` (a NaN point is in no piece either way).
#[inline]
fn in_box(b: &[f64; 4], p: &Vec2) -> bool {
    (p.x >= b[0]) & (p.y >= b[1]) & (p.x <= b[2]) & (p.y <= b[3])
}

/// Sets `ok[k]` to 1 when point `(px[k], py[k])` passes every edge test of
/// [`ring_contains`] for ring `r` (`e2` the square of its `eps`), else 0:
/// every edge against all the points in one loop without a branch, which
/// the compiler can run on several points at once (the same products and
/// comparisons, only not stopped at the first failing edge).
fn edges_hold(r: &[Coord<f64>], px: &[f64], py: &[f64], e2: f64, ok: &mut [u64]) {
    ok.fill(1);
    for (e, a) in r.iter().enumerate() {
        let b = &r[if e + 1 == r.len() { 0 } else { e + 1 }];
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let reach = e2 * (dx.powi(2) + dy.powi(2));
        for ((o, x), y) in ok.iter_mut().zip(px).zip(py) {
            // cross(a, b, p), as ring_contains takes it
            let c = dx * (y - a.y) - dy * (x - a.x);
            *o &= u64::from(c >= 0.0) | u64::from(c * c <= reach);
        }
    }
}

/// Bit `k` set for each of the `len` points `point(k)` inside `b` widened
/// by `slack`, without a branch per point.
fn boxed_mask(b: &[f64; 4], slack: f64, len: usize, point: &impl Fn(usize) -> Vec2) -> u64 {
    let b = widen(b, slack);
    let mut boxed = 0u64;
    for k in 0..len {
        boxed |= u64::from(in_box(&b, &point(k))) << k;
    }
    boxed
}

impl Default for Region {
    fn default() -> Self {
        Self::empty()
    }
}

impl Region {
    /// The empty region.
    pub fn empty() -> Self {
        Self::from_shape(MultiPolygon(Vec::new()))
    }

    /// The whole rectangle `Q`.
    pub fn rectangle(area: &Area) -> Self {
        let pts = vec![
            Coord { x: area.e_min, y: area.n_min },
            Coord { x: area.e_max, y: area.n_min },
            Coord { x: area.e_max, y: area.n_max },
            Coord { x: area.e_min, y: area.n_max },
        ];
        Self::from_shape(MultiPolygon(vec![Polygon::new(LineString(pts), vec![])]))
    }

    /// A region from convex pieces (counter-clockwise rings). Pieces that
    /// are degenerate are dropped; clockwise ones are reversed.
    pub fn from_convex_pieces(pieces: impl IntoIterator<Item = Vec<Coord<f64>>>) -> Self {
        let shape = pieces
            .into_iter()
            .filter_map(|mut r| {
                if ring_signed_area(&r) < 0.0 {
                    r.reverse();
                }
                make_piece(r, 0.0)
            })
            .collect();
        Self::from_shape(MultiPolygon(shape))
    }

    fn from_shape(shape: MultiPolygon<f64>) -> Self {
        let boxes = shape.0.iter().map(|p| ring_box(ring(p))).collect::<Vec<_>>();
        let bounds = boxes.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, c| {
            [b[0].min(c[0]), b[1].min(c[1]), b[2].max(c[2]), b[3].max(c[3])]
        });
        Self { shape, boxes, bounds }
    }

    /// The multipolygon of convex pieces.
    pub fn shape(&self) -> &MultiPolygon<f64> {
        &self.shape
    }

    /// The convex pieces.
    pub fn pieces(&self) -> &[Polygon<f64>] {
        &self.shape.0
    }

    /// Number of convex pieces.
    pub fn piece_count(&self) -> usize {
        self.shape.0.len()
    }

    /// Total number of vertices over the pieces.
    pub fn vertex_count(&self) -> usize {
        self.shape.0.iter().map(|p| ring(p).len()).sum()
    }

    /// Whether the region has no piece.
    pub fn is_empty(&self) -> bool {
        self.shape.0.is_empty()
    }

    /// Area (m^2).
    pub fn area(&self) -> f64 {
        self.shape.0.iter().map(|p| ring_signed_area(ring(p))).sum()
    }

    /// The area centroid, `None` for an empty region.
    pub fn area_centroid(&self) -> Option<Vec2> {
        let mut a = 0.0;
        let mut c = Vec2::zeros();
        for p in &self.shape.0 {
            let r = ring(p);
            let n = r.len();
            for i in 0..n {
                let (p0, p1) = (r[i], r[(i + 1) % n]);
                let w = p0.x * p1.y - p1.x * p0.y;
                a += w;
                c += Vec2::new((p0.x + p1.x) * w, (p0.y + p1.y) * w);
            }
        }
        (a.abs() > 0.0).then(|| c / (3.0 * a))
    }

    /// Whether `p` lies in the closed region (within `eps` of a piece).
    pub fn contains(&self, p: &Vec2, eps: f64) -> bool {
        in_box(&widen(&self.bounds, BOX_SLACK * eps), p)
            && (0..self.shape.0.len()).any(|j| self.piece_contains(j, p, eps))
    }

    /// What [`Region::contains`] says of each of `len` points (at most
    /// 64; `point(k)` the `k`-th), as bit `k` of the mask. The box tests
    /// (the region's, then each piece's) are taken for all the points at
    /// once without a branch per point (which the processor could not
    /// predict); a piece's edges are tested only for the points in its box
    /// that no earlier piece holds. A point is in the mask when some piece
    /// holds it, as in `contains`, whatever the order the pieces are asked.
    pub fn contains_mask(&self, len: usize, point: impl Fn(usize) -> Vec2, eps: f64) -> u64 {
        let len = len.min(64);
        let open = boxed_mask(&self.bounds, BOX_SLACK * eps, len, &point);
        self.contains_boxed(open, point, eps)
    }

    /// [`Region::contains_mask`] of the points of `open` (bits `k` of up
    /// to 64 points `point(k)`), each of which lies in the region's box
    /// widened by the slack: the bits of those that some piece holds.
    ///
    /// Piece by piece, the points in its box that no earlier piece holds
    /// are gathered into arrays and every edge is tested against all of
    /// them in one loop without a branch, which the compiler can run on
    /// several points at once; a point's verdict is that of
    /// [`ring_contains`] (the same products, the same comparisons, only
    /// not stopped at the first failing edge).
    fn contains_boxed(&self, open: u64, point: impl Fn(usize) -> Vec2, eps: f64) -> u64 {
        let slack = BOX_SLACK * eps;
        let e2 = eps * eps;
        // the open points, gathered
        let (mut xs, mut ys) = ([0.0f64; 64], [0.0f64; 64]);
        let mut count = 0;
        let mut bits = open;
        while bits != 0 {
            let p = point(bits.trailing_zeros() as usize);
            bits &= bits - 1;
            (xs[count], ys[count]) = (p.x, p.y);
            count += 1;
        }
        let mut held = [false; 64];
        let mut left = count;
        // per piece, those of them in its box and not yet held
        let (mut px, mut py, mut at) = ([0.0f64; 64], [0.0f64; 64], [0u8; 64]);
        let mut ok = [0u64; 64];
        let single = self.shape.0.len() == 1;
        for (piece, b) in self.shape.0.iter().zip(&self.boxes) {
            if left == 0 {
                break;
            }
            let b = widen(b, slack);
            let mut n = 0;
            for q in 0..count {
                // one piece: its box is the region's, which every open point is in
                let take = !held[q] & (single || in_box(&b, &Vec2::new(xs[q], ys[q])));
                (px[n], py[n], at[n]) = (xs[q], ys[q], q as u8);
                n += usize::from(take);
            }
            if n == 0 {
                continue;
            }
            let ok = &mut ok[..n];
            edges_hold(ring(piece), &px[..n], &py[..n], e2, ok);
            for (o, &q) in ok.iter().zip(&at[..n]) {
                held[q as usize] |= *o != 0;
                left -= *o as usize;
            }
        }
        // the gathered points are `open`'s bits in increasing order
        let mut mask = 0u64;
        let mut bits = open;
        for held in &held[..count] {
            let k = bits.trailing_zeros();
            bits &= bits - 1;
            mask |= u64::from(*held) << k;
        }
        mask
    }

    /// What [`Region::piece_contains`] says of piece `j` and each of the
    /// points `(xs[k], ys[k])` (at most 64), as bit `k` of the mask: the box
    /// test for all of them without a branch per point, then every edge
    /// against those in the box in one loop (the products and comparisons
    /// of [`ring_contains`], only not stopped at the first failing edge).
    pub fn piece_mask(&self, j: usize, xs: &[f64], ys: &[f64], eps: f64) -> u64 {
        let (Some(piece), Some(b)) = (self.shape.0.get(j), self.boxes.get(j)) else { return 0 };
        let len = xs.len().min(ys.len()).min(64);
        let b = widen(b, BOX_SLACK * eps);
        let (mut px, mut py, mut at) = ([0.0f64; 64], [0.0f64; 64], [0u8; 64]);
        let mut n = 0;
        for (k, (&x, &y)) in xs[..len].iter().zip(&ys[..len]).enumerate() {
            (px[n], py[n], at[n]) = (x, y, k as u8);
            n += usize::from(in_box(&b, &Vec2::new(x, y)));
        }
        if n == 0 {
            return 0;
        }
        let mut ok = [0u64; 64];
        let ok = &mut ok[..n];
        edges_hold(ring(piece), &px[..n], &py[..n], eps * eps, ok);
        ok.iter().zip(&at[..n]).fold(0u64, |mask, (o, &k)| mask | o << k)
    }

    /// Whether piece `j` contains `p` (within `eps`).
    pub fn piece_contains(&self, j: usize, p: &Vec2, eps: f64) -> bool {
        let (Some(piece), Some(b)) = (self.shape.0.get(j), self.boxes.get(j)) else { return false };
        in_box(&widen(b, BOX_SLACK * eps), p) && ring_contains(ring(piece), &Coord { x: p.x, y: p.y }, eps)
    }

    /// Axis-aligned bounding box `(min, max)`, `None` when empty.
    ///
    /// The box kept since construction when it is finite: the least and
    /// greatest coordinates of the vertices, as walking them finds (but
    /// for the sign of a zero, which no comparison or difference sees).
    pub fn bounding_box(&self) -> Option<(Vec2, Vec2)> {
        let [x0, y0, x1, y1] = self.bounds;
        if !self.is_empty() && [x0, y0, x1, y1].iter().all(|c| c.is_finite()) {
            Some((Vec2::new(x0, y0), Vec2::new(x1, y1)))
        } else {
            self.walked_box()
        }
    }

    /// [`Region::bounding_box`] from the vertices.
    fn walked_box(&self) -> Option<(Vec2, Vec2)> {
        let mut it = self.shape.0.iter().flat_map(|p| ring(p).iter());
        let first = it.next()?;
        let (mut lo, mut hi) = (v(first), v(first));
        for c in it {
            lo = lo.inf(&v(c));
            hi = hi.sup(&v(c));
        }
        Some((lo, hi))
    }

    /// The union with a region whose interior is disjoint from this one:
    /// the pieces of both.
    pub fn union_disjoint(&self, other: &Region) -> Region {
        let mut shape = self.shape.clone();
        shape.0.extend(other.shape.0.iter().cloned());
        Region::from_shape(shape)
    }

    /// `(self ∩ h, self ∩ complement(h))`, sharing their border exactly.
    /// Vertices within `eps` of the line count as on it; a crossing within
    /// `snap` of a vertex is moved onto the vertex (the border then passes
    /// through it, off the line by at most `snap`, on both sides alike);
    /// pieces narrower than `eps` are dropped.
    pub fn split(&self, h: &HalfPlane, snap: f64, eps: f64) -> (Region, Region) {
        Self::split_pieces(self.shape.0.iter(), h, snap, eps)
    }

    /// `self.union_disjoint(other).split(h, snap, eps)`, without building
    /// the union: the same pieces in the same order.
    pub fn split_union(&self, other: &Region, h: &HalfPlane, snap: f64, eps: f64) -> (Region, Region) {
        Self::split_pieces(self.shape.0.iter().chain(&other.shape.0), h, snap, eps)
    }

    /// [`Region::split`] of the region made of `pieces`.
    fn split_pieces<'a>(
        pieces: impl Iterator<Item = &'a Polygon<f64>>,
        h: &HalfPlane,
        snap: f64,
        eps: f64,
    ) -> (Region, Region) {
        let mut inside = Vec::with_capacity(pieces.size_hint().0);
        let mut outside = Vec::with_capacity(pieces.size_hint().0);
        for p in pieces {
            let r = ring(p);
            let (a, b) = split_ring(r, h, eps, snap);
            if let Some(pa) = make_piece(a, eps) {
                inside.push(pa);
            }
            if let Some(pb) = make_piece(b, eps) {
                outside.push(pb);
            }
        }
        (Region::from_shape(MultiPolygon(inside)), Region::from_shape(MultiPolygon(outside)))
    }

    /// `self ∩ h`, with the tolerances of [`Region::split`].
    pub fn clip(&self, h: &HalfPlane, snap: f64, eps: f64) -> Region {
        let pieces = self.shape.0.iter().filter_map(|p| make_piece(split_ring(ring(p), h, eps, snap).0, eps)).collect();
        Region::from_shape(MultiPolygon(pieces))
    }

    /// Merges pieces so repeated updates do not fragment the region: a
    /// region whose pieces fill their convex hull (hull area within
    /// `eps^2`-scale rounding of the region's area) becomes that one hull;
    /// otherwise pieces sharing a whole edge are merged when their union is
    /// convex. The point set is unchanged up to rounding.
    pub fn merge_pieces(&mut self, eps: f64) {
        if self.shape.0.len() < 2 {
            return;
        }
        // the vertices by x, then y, without repeats: for the hull, then
        // for the T-junctions
        let mut pts: Vec<Coord<f64>> = Vec::with_capacity(self.vertex_count());
        pts.extend(self.shape.0.iter().flat_map(|p| ring(p).iter().copied()));
        pts.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        pts.dedup();
        if let Some(hull) = self.convex_hull_if_filled(&pts, eps) {
            *self = Region::from_shape(MultiPolygon(vec![hull]));
            return;
        }
        let mut rings: Vec<Vec<Coord<f64>>> = self.shape.0.iter().map(|p| ring(p).to_vec()).collect();
        pts.retain(is_finite);
        insert_t_junctions(&mut rings, &pts, eps);
        let mut merged_any = merge_greedily(&mut rings, eps);
        if rings.len() > RECOMPOSE_ABOVE
            && let Some(fewer) = crate::recompose::recompose(&rings, eps)
            && fewer.len() < rings.len()
        {
            rings = fewer;
            merged_any = true;
        }
        if merged_any {
            let mut pieces = Vec::with_capacity(rings.len());
            pieces.extend(rings.into_iter().filter_map(|r| make_piece(drop_collinear(r, eps), eps)));
            *self = Region::from_shape(MultiPolygon(pieces));
        }
    }

    /// The convex hull of the region's vertices `pts` (sorted by x, then
    /// y, without repeats), when the pieces fill it.
    fn convex_hull_if_filled(&self, pts: &[Coord<f64>], eps: f64) -> Option<Polygon<f64>> {
        if pts.len() < 3 {
            return None;
        }
        let mut hull: Vec<Coord<f64>> = Vec::with_capacity(pts.len() + 1);
        for p in pts.iter() {
            while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        let lower = hull.len() + 1;
        for p in pts.iter().rev().skip(1) {
            while hull.len() >= lower && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
        let hull_area = ring_signed_area(&hull);
        let (lo, hi) = self.bounding_box()?;
        let size = (hi - lo).norm().max(eps);
        // filled: the pieces leave no gap wider than rounding in the hull
        if hull_area - self.area() <= 10.0 * eps * size { make_piece(hull, eps) } else { None }
    }

    /// The largest amount, over the pieces, by which a piece's convex hull
    /// exceeds its area (m^2): 0 for convex pieces up to rounding. Unlike
    /// [`Region::pieces_are_convex`] it does not mind the rounding of
    /// corners a few nanometres apart, which decides nothing.
    pub fn convexity_defect(&self) -> f64 {
        self.shape
            .0
            .iter()
            .map(|p| {
                let r = ring(p);
                let a = ring_signed_area(r);
                if a < 0.0 {
                    return f64::INFINITY;
                }
                let mut pts: Vec<Coord<f64>> = r.to_vec();
                pts.sort_unstable_by(|x, y| x.x.total_cmp(&y.x).then(x.y.total_cmp(&y.y)));
                let mut hull: Vec<Coord<f64>> = Vec::with_capacity(pts.len() + 1);
                for q in pts.iter() {
                    while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0 {
                        hull.pop();
                    }
                    hull.push(*q);
                }
                let lower = hull.len() + 1;
                for q in pts.iter().rev().skip(1) {
                    while hull.len() >= lower && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0 {
                        hull.pop();
                    }
                    hull.push(*q);
                }
                hull.pop();
                (ring_signed_area(&hull) - a).max(0.0)
            })
            .fold(0.0, f64::max)
    }

    /// Whether every piece is convex and counter-clockwise within `tol`
    /// metres (no corner more than `tol` inside the chord of its
    /// neighbours).
    pub fn pieces_are_convex(&self, tol: f64) -> bool {
        self.shape.0.iter().all(|p| ring_is_convex(ring(p), tol))
    }

    /// Whether the two regions are within `tol` of each other (their
    /// boundaries touch, Definition 16, or they overlap).
    pub fn touches(&self, other: &Region, tol: f64) -> bool {
        let (Some((alo, ahi)), Some((blo, bhi))) = (self.bounding_box(), other.bounding_box()) else {
            return false;
        };
        if alo.x > bhi.x + tol || blo.x > ahi.x + tol || alo.y > bhi.y + tol || blo.y > ahi.y + tol {
            return false;
        }
        // pieces whose boxes lie more than 2 tol (and rounding) apart cannot
        // touch within tol: no vertex is that near an edge, and neither
        // contains or crosses the other
        let margin = 2.0 * tol + 1e-12 * (alo.abs().max() + ahi.abs().max() + blo.abs().max() + bhi.abs().max());
        let apart = |a: &[f64; 4], b: &[f64; 4]| {
            a[0] > b[2] + margin || b[0] > a[2] + margin || a[1] > b[3] + margin || b[1] > a[3] + margin
        };
        self.shape.0.iter().zip(&self.boxes).any(|(p, pb)| {
            other.shape.0.iter().zip(&other.boxes).any(|(q, qb)| !apart(pb, qb) && rings_touch(ring(p), ring(q), tol))
        })
    }

    /// The intersection with another region, as convex pieces.
    pub fn intersection(&self, other: &Region) -> Region {
        let mut pieces = Vec::new();
        for p in &self.shape.0 {
            for q in &other.shape.0 {
                if let Some(piece) = make_piece(clip_convex(ring(p), ring(q), 0.0), 0.0) {
                    pieces.push(piece);
                }
            }
        }
        Region::from_shape(MultiPolygon(pieces))
    }

    /// `self` minus `other`, as convex pieces: each piece of `self` is cut
    /// along the edges of each piece of `other` and the parts outside kept.
    pub fn difference(&self, other: &Region, eps: f64) -> Region {
        let mut current: Vec<Vec<Coord<f64>>> = self.shape.0.iter().map(|p| ring(p).to_vec()).collect();
        for q in &other.shape.0 {
            let qr = ring(q);
            let n = qr.len();
            let mut next = Vec::with_capacity(current.len());
            for p in current {
                // walk the edges of q: what lies outside an edge is kept,
                // what lies inside goes on to the next edge; what is inside
                // every edge is in q and dropped
                let mut rest = p;
                for i in 0..n {
                    let (a, b) = (qr[i], qr[(i + 1) % n]);
                    let normal = Vec2::new(b.y - a.y, -(b.x - a.x));
                    let Some(h) = HalfPlane::new(normal, normal.dot(&v(&a))) else { continue };
                    let (inside, outside) = split_ring(&rest, &h, eps, 0.0);
                    if outside.len() >= 3 && ring_signed_area(&outside) > 0.0 {
                        next.push(outside);
                    }
                    rest = inside;
                    if rest.len() < 3 {
                        break;
                    }
                }
            }
            current = next;
        }
        Region::from_shape(MultiPolygon(current.into_iter().filter_map(|r| make_piece(r, eps)).collect()))
    }

    /// Area of the intersection with another region (m^2).
    pub fn intersection_area(&self, other: &Region) -> f64 {
        let mut total = 0.0;
        for p in &self.shape.0 {
            for q in &other.shape.0 {
                total += ring_signed_area(&clip_convex(ring(p), ring(q), 0.0)).max(0.0);
            }
        }
        total
    }

    /// The region as an OGC-valid multipolygon (touching pieces dissolved),
    /// for plots and exports. geo's overlay snaps coordinates to a grid, so
    /// the outline matches the pieces to about 1e-9 relative: use the pieces,
    /// not the outline, for areas and containment.
    pub fn dissolved(&self) -> MultiPolygon<f64> {
        let mut acc = MultiPolygon(Vec::new());
        for p in &self.shape.0 {
            acc = acc.union(&MultiPolygon(vec![p.clone()]));
        }
        acc
    }

    /// The pieces as plain coordinate rings `[[E, N], ...]` (for messages
    /// and traces).
    pub fn to_rings(&self) -> Vec<Vec<[f64; 2]>> {
        self.shape.0.iter().map(|p| ring(p).iter().map(|c| [c.x, c.y]).collect()).collect()
    }

    /// A region from rings as produced by [`Region::to_rings`].
    pub fn from_rings(rings: &[Vec<[f64; 2]>]) -> Region {
        Region::from_convex_pieces(rings.iter().map(|r| r.iter().map(|p| Coord { x: p[0], y: p[1] }).collect()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::Area as _;

    /// Every pair tried on every scan, the first that merges merged: what
    /// [`merge_greedily`] must give without trying a pair twice.
    fn merge_naively(rings: &mut Vec<Vec<Coord<f64>>>, eps: f64) -> bool {
        let mut any = false;
        'scan: loop {
            for i in 0..rings.len() {
                for j in (i + 1)..rings.len() {
                    if let Some(m) = try_merge(&rings[i], &rings[j], eps) {
                        rings[i] = m;
                        rings.swap_remove(j);
                        any = true;
                        continue 'scan;
                    }
                }
            }
            return any;
        }
    }

    #[test]
    fn a_ring_convex_within_a_tolerance_is_convex_within_a_wider_one() {
        // what recompose leans on to skip asking merged pieces again:
        // polygons on a circle with corners pushed in and out by about the
        // tolerance, some of them convex within it and some not
        use rand::Rng;
        let mut rng = swarmtrack_core::stream_rng(5, swarmtrack_core::RngStream::Study);
        let (mut convex, mut not) = (0, 0);
        for _ in 0..4000 {
            let n = rng.random_range(3..60);
            let tol = 10f64.powi(rng.random_range(-6..-1));
            let ring: Vec<Coord<f64>> = (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * (k as f64 + rng.random_range(-0.3..0.3)) / n as f64;
                    let r = 1.0 + tol * rng.random_range(-3.0..3.0) * f64::from(rng.random_range(0..2));
                    Coord { x: r * a.cos(), y: r * a.sin() }
                })
                .collect();
            if ring_is_convex(&ring, tol) {
                convex += 1;
                assert!(ring_is_convex(&ring, 1000.0 * tol), "{ring:?}");
            } else {
                not += 1;
            }
        }
        assert!(convex > 100 && not > 100, "{convex} convex, {not} not");
    }

    #[test]
    fn the_corner_test_decides_as_every_edge_against_every_vertex() {
        // ring_is_convex against its definition (positive area, every
        // vertex within tol of every edge line, one turn), on rings of
        // every kind the corner test sorts: convex ones, ones bent in or
        // out by about the tolerance, ones wound twice, stars, clockwise
        // ones, ones with repeated or collinear vertices and spikes, far
        // from the origin and near it, at tolerances down to rounding
        use rand::Rng;
        let by_definition = |r: &[Coord<f64>], tol: f64| {
            r.len() >= 3 && ring_signed_area(r) > 0.0 && edges_pass(r, tol) && winds_once(r)
        };
        let mut rng = swarmtrack_core::stream_rng(6, swarmtrack_core::RngStream::Study);
        let mut seen = [0usize; 4];
        let mut agree = [0usize; 2];
        for case in 0..20_000 {
            let n = rng.random_range(3..24);
            let tol = 10f64.powi(rng.random_range(-16..-1));
            let (cx, cy) = [(0.0, 0.0), (5e5, 5e6), (-3e3, 1e2)][case % 3];
            let scale = 10f64.powi(rng.random_range(-2..4));
            let mut ring: Vec<Coord<f64>> = (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * (k as f64 + rng.random_range(-0.3..0.3)) / n as f64;
                    let bend = tol / scale * rng.random_range(-3.0..3.0) * f64::from(rng.random_range(0..2));
                    let r = 1.0 + bend;
                    Coord { x: cx + scale * r * a.cos(), y: cy + scale * r * a.sin() }
                })
                .collect();
            match case % 8 {
                // wound twice
                1 => ring = ring.iter().chain(ring.iter()).copied().collect(),
                // a star: every second vertex
                2 if n % 2 == 1 => ring = (0..n).map(|k| ring[(2 * k) % n]).collect(),
                // clockwise
                3 => ring.reverse(),
                // a repeated vertex
                4 => ring.insert(1, ring[1]),
                // a vertex on the middle of an edge
                5 => ring.insert(1, Coord { x: 0.5 * (ring[0].x + ring[1].x), y: 0.5 * (ring[0].y + ring[1].y) }),
                // a spike out and back
                6 => ring.insert(1, Coord { x: ring[0].x + scale, y: ring[0].y }),
                // a sliver: corners turning by nearly half a turn
                7 => {
                    let h = scale * 10f64.powi(rng.random_range(-15..-3));
                    ring = vec![
                        Coord { x: cx, y: cy },
                        Coord { x: cx + scale, y: cy },
                        Coord { x: cx + 0.5 * scale, y: cy + h },
                    ];
                }
                _ => {}
            }
            let decided = corners_decide(&ring, tol);
            seen[match decided {
                Corners::Fail => 0,
                Corners::Left { turns: 1 } => 1,
                Corners::Left { .. } => 2,
                Corners::Undecided => 3,
            }] += 1;
            let want = by_definition(&ring, tol);
            assert_eq!(ring_is_convex(&ring, tol), want, "{decided:?} at tol {tol}: {ring:?}");
            agree[usize::from(want)] += 1;
        }
        assert!(seen.iter().all(|&k| k > 100), "fail, one turn, more turns, undecided: {seen:?}");
        assert!(agree.iter().all(|&k| k > 1000), "not convex, convex: {agree:?}");
    }

    #[test]
    fn the_kept_box_is_the_walked_one_and_unions_split_alike() {
        // what bounding_box gives instead of walking the vertices again: Voronoi
        // cells of random points, unions of two split by a line, and
        // the empty region
        use rand::Rng;
        let mut rng = swarmtrack_core::stream_rng(8, swarmtrack_core::RngStream::Study);
        let area = swarmtrack_core::Area::default();
        let mut regions = vec![Region::empty()];
        for _ in 0..20 {
            let points: Vec<Vec2> =
                (0..12).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
            let p = crate::Partition::voronoi(&area, &points);
            let h = HalfPlane::power_bisector(&points[0], 0.0, &points[1], 0.0).expect("distinct points");
            for (r, s) in p.regions.iter().zip(p.regions.iter().skip(1)) {
                let (a, b) = r.union_disjoint(s).split(&h, 1e-8, 1e-10);
                // the split of the union, without building it
                assert_eq!(r.split_union(s, &h, 1e-8, 1e-10), (a.clone(), b.clone()));
                regions.extend([r.clone(), a, b]);
            }
        }
        for r in &regions {
            assert_eq!(r.bounding_box(), r.walked_box());
        }
        assert!(regions.iter().filter(|r| r.pieces().len() > 1).count() > 10);
    }

    #[test]
    fn t_junctions_do_not_depend_on_the_vertex_list_order_or_repeats() {
        // what merge_pieces leans on to hand the hull's sorted vertices to
        // the T-junction search: the x-sorted vertices with their repeats,
        // and those sorted by x then y without repeats, split the same
        // edges at the same points; unions of two Voronoi cells cut by a
        // line, one side cut again by another
        use rand::Rng;
        let mut rng = swarmtrack_core::stream_rng(9, swarmtrack_core::RngStream::Study);
        let area = swarmtrack_core::Area::default();
        let eps = 1e-10;
        let mut inserted = 0;
        for _ in 0..30 {
            let points: Vec<Vec2> =
                (0..10).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
            let p = crate::Partition::voronoi(&area, &points);
            let h = HalfPlane::power_bisector(&points[0], 0.0, &points[1], 0.0).expect("distinct points");
            let g = HalfPlane::power_bisector(&points[2], 0.0, &points[3], 0.0).expect("distinct points");
            for (r, s) in p.regions.iter().zip(p.regions.iter().skip(1)) {
                // one side of the cut by h cut again by g: g's crossings of
                // the first cut lie on the other side's whole edge
                let (inside, outside) = r.split_union(s, &h, 1e-8, eps);
                let (o1, o2) = outside.split(&g, 1e-8, eps);
                let a = inside.union_disjoint(&o1).union_disjoint(&o2);
                let rings: Vec<Vec<Coord<f64>>> = a.pieces().iter().map(|q| ring(q).to_vec()).collect();
                let mut by_x: Vec<Coord<f64>> = rings.iter().flatten().copied().collect();
                by_x.sort_unstable_by(|p, q| p.x.total_cmp(&q.x));
                let mut by_xy = by_x.clone();
                by_xy.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
                by_xy.dedup();
                let (mut one, mut other) = (rings.clone(), rings.clone());
                insert_t_junctions(&mut one, &by_x, eps);
                insert_t_junctions(&mut other, &by_xy, eps);
                assert_eq!(one, other);
                inserted += one.iter().map(Vec::len).sum::<usize>() - rings.iter().map(Vec::len).sum::<usize>();
            }
        }
        assert!(inserted > 10, "{inserted} vertices inserted");
    }

    #[test]
    fn greedy_merging_skips_only_pairs_that_cannot_merge() {
        // grids of unit squares and of squares cut into triangles, and a
        // strip sliced by slanted lines: many merges in a chain, many pairs
        // that never merge
        let c = |x: f64, y: f64| Coord { x, y };
        let mut cases: Vec<Vec<Vec<Coord<f64>>>> = Vec::new();
        for n in [2usize, 3, 5] {
            let mut squares = Vec::new();
            let mut triangles = Vec::new();
            for i in 0..n {
                for j in 0..n {
                    let (x, y) = (i as f64, j as f64);
                    squares.push(vec![c(x, y), c(x + 1.0, y), c(x + 1.0, y + 1.0), c(x, y + 1.0)]);
                    triangles.push(vec![c(x, y), c(x + 1.0, y), c(x + 1.0, y + 1.0)]);
                    triangles.push(vec![c(x, y), c(x + 1.0, y + 1.0), c(x, y + 1.0)]);
                }
            }
            cases.push(squares);
            cases.push(triangles);
        }
        let mut strip = Region::from_convex_pieces([vec![c(0.0, 0.0), c(4.0, 0.0), c(4.0, 1.0), c(0.0, 1.0)]]);
        for k in 1..12 {
            let h = HalfPlane::new(Vec2::new(1.0, 0.05 * k as f64), 0.3 * k as f64).unwrap();
            let (a, b) = strip.split(&h, 1e-12, 1e-12);
            strip = a.union_disjoint(&b);
        }
        cases.push(strip.pieces().iter().map(|p| ring(p).to_vec()).collect());
        for rings in cases {
            let (mut fast, mut slow) = (rings.clone(), rings.clone());
            let (a, b) = (merge_greedily(&mut fast, 1e-12), merge_naively(&mut slow, 1e-12));
            assert_eq!((a, &fast), (b, &slow), "{} rings", rings.len());
            assert!(fast.len() < rings.len(), "something merged");
        }
    }

    #[test]
    fn split_preserves_area_and_shares_the_border() {
        let q = Area::default();
        let r = Region::rectangle(&q);
        let h = HalfPlane::bisector(&Vec2::new(20.0, 30.0), &Vec2::new(70.0, 55.0)).unwrap();
        let (a, b) = r.split(&h, 1e-12, 1e-12);
        assert!((a.area() + b.area() - 1e4).abs() < 1e-9);
        assert!(a.intersection_area(&b) < 1e-9);
        assert!(a.contains(&Vec2::new(20.0, 30.0), 0.0));
        assert!(b.contains(&Vec2::new(70.0, 55.0), 0.0));
        assert!((a.shape().unsigned_area() - a.area()).abs() < 1e-9);
        assert!(a.touches(&b, 1e-9));
    }

    #[test]
    fn the_mask_says_what_contains_says_of_each_point() {
        use rand::Rng;
        let q = Area::default();
        let mut rng = swarmtrack_core::stream_rng(3, swarmtrack_core::RngStream::Study);
        // a convex region, and one of two pieces (a split put together)
        let h = HalfPlane::bisector(&Vec2::new(20.0, 30.0), &Vec2::new(70.0, 55.0)).unwrap();
        let (a, b) = Region::rectangle(&q).split(&h, 1e-12, 1e-12);
        let g = HalfPlane::new(Vec2::new(0.2, 1.0), 60.0).unwrap();
        let (c, _) = b.split(&g, 1e-12, 1e-12);
        let two = a.union_disjoint(&c);
        assert_eq!(two.piece_count(), 2);
        // four pieces, the whole of Q, whose shared borders and corners lie
        // in two or more pieces (each piece's box is asked)
        let (c, d) = b.split(&g, 1e-12, 1e-12);
        let f = HalfPlane::new(Vec2::new(1.0, -0.4), 50.0).unwrap();
        let (e, d) = d.split(&f, 1e-12, 1e-12);
        let four = a.union_disjoint(&c).union_disjoint(&e).union_disjoint(&d);
        assert_eq!(four.piece_count(), 4);
        let corners: Vec<Vec2> = four.to_rings().iter().flatten().map(|p| Vec2::new(p[0], p[1])).collect();
        for region in [&a, &c, &two, &four] {
            for len in [1, 17, 64] {
                let mut points: Vec<Vec2> = (0..len)
                    .map(|_| Vec2::new(rng.random_range(-20.0..120.0), rng.random_range(-20.0..120.0)))
                    .collect();
                // corners of the pieces, on the borders they share
                for (p, corner) in points.iter_mut().skip(1).step_by(3).zip(&corners) {
                    *p = *corner;
                }
                points[0] = Vec2::new(f64::NAN, 50.0);
                let mask = region.contains_mask(len, |k| points[k], 1e-9);
                for (k, p) in points.iter().enumerate() {
                    assert_eq!(mask >> k & 1 == 1, region.contains(p, 1e-9), "point {k} of {len}");
                }
                if len < 64 {
                    assert_eq!(mask >> len, 0, "no bit beyond the points");
                }
            }
        }
    }

    #[test]
    fn merge_recombines_a_split() {
        let q = Area::default();
        let r = Region::rectangle(&q);
        let h = HalfPlane::new(Vec2::new(1.0, 0.3), 40.0).unwrap();
        let (a, b) = r.split(&h, 1e-12, 1e-12);
        let mut u = a.union_disjoint(&b);
        assert_eq!(u.piece_count(), 2);
        u.merge_pieces(1e-9);
        assert_eq!(u.piece_count(), 1);
        assert_eq!(u.vertex_count(), 4);
        assert!((u.area() - 1e4).abs() < 1e-9);
    }

    #[test]
    fn non_convex_union_is_not_merged() {
        // an L: two squares sharing half an edge would need a T-junction;
        // two squares sharing a full edge but forming a non-convex shape are
        // impossible, so take a square and a triangle making a non-convex
        // pentagon
        let sq = vec![
            Coord { x: 0.0, y: 0.0 },
            Coord { x: 1.0, y: 0.0 },
            Coord { x: 1.0, y: 1.0 },
            Coord { x: 0.0, y: 1.0 },
        ];
        let tri = vec![Coord { x: 1.0, y: 0.0 }, Coord { x: 1.2, y: 1.5 }, Coord { x: 1.0, y: 1.0 }];
        // the triangle shares edge (1,0)-(1,1) reversed and bulges out past
        // the square's top: the union has a reflex vertex at (1,1)
        let mut r = Region::from_convex_pieces([sq, tri]);
        r.merge_pieces(1e-12);
        assert_eq!(r.piece_count(), 2);
        let d = r.dissolved();
        // geo's overlay snaps to an integer grid: the outline is exact to
        // about 1e-9 relative, good for plots, not for the partition itself
        let diff = (d.unsigned_area() - r.area()).abs();
        assert!(diff < 1e-8 * r.area(), "{diff:e}");
    }

    #[test]
    fn merge_removes_the_whole_shared_chain() {
        // two halves of the unit square whose common border (x = 0.5) is
        // split at y = 0.3 in one piece and at y = 0.6 in the other: after
        // T-junction insertion the border is a chain of three edges
        let left = vec![
            Coord { x: 0.0, y: 0.0 },
            Coord { x: 0.5, y: 0.0 },
            Coord { x: 0.5, y: 0.3 },
            Coord { x: 0.5, y: 1.0 },
            Coord { x: 0.0, y: 1.0 },
        ];
        let right = vec![
            Coord { x: 0.5, y: 0.0 },
            Coord { x: 1.0, y: 0.0 },
            Coord { x: 1.0, y: 1.0 },
            Coord { x: 0.5, y: 1.0 },
            Coord { x: 0.5, y: 0.6 },
        ];
        let mut r = Region::from_convex_pieces([left, right]);
        assert!(r.pieces_are_convex(1e-12));
        r.merge_pieces(1e-12);
        assert_eq!(r.piece_count(), 1, "{:?}", r.to_rings());
        assert_eq!(r.vertex_count(), 4);
        assert!(r.pieces_are_convex(1e-12));
        assert!((r.area() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_doubled_back_ring_is_not_convex() {
        // a pentagram: every turn is to the left, yet it winds twice
        let star: Vec<Coord<f64>> = [0usize, 2, 4, 1, 3]
            .iter()
            .map(|&k| {
                let a = std::f64::consts::TAU * k as f64 / 5.0;
                Coord { x: a.cos(), y: a.sin() }
            })
            .collect();
        assert!(!ring_is_convex(&star, 1e-12));
        // a bend hidden in a nanometre-long edge: each corner alone looks
        // convex, the ring is not
        let bent = [
            Coord { x: 0.0, y: 0.0 },
            Coord { x: 10.0, y: 0.0 },
            Coord { x: 10.0, y: 5.0 },
            Coord { x: 5.0, y: 5.0 - 1e-5 },
            Coord { x: 5.0 - 1e-9, y: 5.0 - 1e-5 },
            Coord { x: 0.0, y: 5.0 },
        ];
        assert!(!ring_is_convex(&bent, 1e-10));
        let square =
            [Coord { x: 0.0, y: 0.0 }, Coord { x: 1.0, y: 0.0 }, Coord { x: 1.0, y: 1.0 }, Coord { x: 0.0, y: 1.0 }];
        assert!(ring_is_convex(&square, 1e-12));
    }

    #[test]
    fn power_bisector_moves_towards_the_weaker_agent() {
        let yi = Vec2::new(0.0, 0.0);
        let yj = Vec2::new(10.0, 0.0);
        let h = HalfPlane::power_bisector(&yi, 20.0, &yj, 0.0).unwrap();
        // border where g^2 - 20 = (g-10)^2  ->  g = 6
        assert!(h.signed_distance(&Vec2::new(6.0, 3.0)).abs() < 1e-12);
    }
}
