//! A uniform grid over the ground plane for neighbourhood queries: which
//! points lie within a disc, which is nearest. Built in `O(points)`, so it
//! can be rebuilt every time step as targets and agents move.
//!
//! Queries return candidates in increasing index order, so code that walks
//! them draws random numbers, breaks ties and sums in the same order as a
//! scan over all points would: indexed and unindexed runs agree bit for bit.

use crate::geometry::{Area, Vec2};

/// The cells of a uniform grid: `cols x rows` squares of side `cell`,
/// the first with its lower-left corner at `origin`, numbered row by row.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GridFrame {
    /// Lower-left corner of cell 0.
    pub origin: Vec2,
    /// Side of a cell (m).
    pub cell: f64,
    /// Number of columns (at least 1).
    pub cols: usize,
    /// Number of rows (at least 1).
    pub rows: usize,
}

impl GridFrame {
    /// Column and row of the cell holding `p`; points outside the grid are
    /// clamped into its border cells, and a non-finite coordinate goes to
    /// the first column or row.
    #[inline]
    pub fn coords(&self, p: &Vec2) -> (usize, usize) {
        // Clamped below at 0 before the cast truncates, so truncation is the
        // floor wherever it matters (no call to `floor`, which is a library
        // call on this target): the same cell as `floor` for every input.
        let clamp = |v: f64, n: usize| if v.is_finite() { v.clamp(0.0, (n - 1) as f64) as usize } else { 0 };
        let cx = (p.x - self.origin.x) / self.cell;
        let cy = (p.y - self.origin.y) / self.cell;
        (clamp(cx, self.cols), clamp(cy, self.rows))
    }

    /// Index of the cell at column `cx`, row `cy`.
    #[inline]
    pub fn index(&self, cx: usize, cy: usize) -> usize {
        cy * self.cols + cx
    }

    /// Index of the cell holding `p` (as [`GridFrame::coords`] places it).
    #[inline]
    pub fn cell_of(&self, p: &Vec2) -> usize {
        let (cx, cy) = self.coords(p);
        self.index(cx, cy)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the frame has no cell (only the default frame).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A point of a [`Blocks`] run.
#[derive(Debug, Clone, Copy)]
struct BlockEntry {
    point: Vec2,
    extra: f64,
    index: usize,
}

/// Per cell of a [`PointGrid`], the points of the 3 x 3 block around it
/// with an additive cost each, in one packed run
/// ([`PointGrid::blocks`]).
#[derive(Debug, Clone, Default)]
pub struct Blocks {
    start: Vec<usize>,
    entries: Vec<BlockEntry>,
}

/// Points of the ground plane bucketed by grid cell.
#[derive(Debug, Clone, Default)]
pub struct PointGrid {
    frame: GridFrame,
    /// `start[c]..start[c + 1]` indexes `items` for cell `c`.
    start: Vec<usize>,
    /// Point indices, grouped by cell, increasing within a cell.
    items: Vec<usize>,
    /// The points in the order of `items`: a run of cells reads its
    /// points in sequence.
    points: Vec<Vec2>,
}

impl PointGrid {
    /// A grid over `area` (points outside are clamped into the border cells)
    /// with square cells of side `cell` (at least 1e-9 of the area's size),
    /// holding `points`.
    pub fn build(area: &Area, cell: f64, points: &[Vec2]) -> Self {
        let mut g = PointGrid::default();
        g.rebuild(area, cell, points);
        g
    }

    /// Rebuilds in place, reusing the buffers.
    pub fn rebuild(&mut self, area: &Area, cell: f64, points: &[Vec2]) {
        let size = area.width().max(area.height());
        let mut cell = if cell.is_finite() && cell > 0.0 { cell.max(1e-9 * size) } else { size };
        // bound the cell count by the number of points (and at least 1)
        let max_cells = (4 * points.len()).max(1) as f64;
        let mut cols = (area.width() / cell).ceil().max(1.0);
        let mut rows = (area.height() / cell).ceil().max(1.0);
        if cols * rows > max_cells {
            let f = (cols * rows / max_cells).sqrt();
            cols = (cols / f).ceil().max(1.0);
            rows = (rows / f).ceil().max(1.0);
            cell = (area.width() / cols).max(area.height() / rows);
        }
        self.frame =
            GridFrame { origin: Vec2::new(area.e_min, area.n_min), cell, cols: cols as usize, rows: rows as usize };
        let n_cells = self.frame.len();
        self.start.clear();
        self.start.resize(n_cells + 1, 0);
        for p in points {
            let c = self.frame.cell_of(p);
            self.start[c + 1] += 1;
        }
        for c in 0..n_cells {
            self.start[c + 1] += self.start[c];
        }
        self.items.clear();
        self.items.resize(points.len(), 0);
        self.points.clear();
        self.points.resize(points.len(), Vec2::zeros());
        let mut fill = self.start.clone();
        for (i, p) in points.iter().enumerate() {
            let c = self.frame.cell_of(p);
            self.items[fill[c]] = i;
            self.points[fill[c]] = *p;
            fill[c] += 1;
        }
    }

    /// Number of points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is held.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Indices of the points within `radius` of `centre` (closed disc),
    /// increasing, appended to `out` after clearing it.
    pub fn within(&self, centre: &Vec2, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        // the points of in_disc's rows, each written and kept or not by the
        // count alone (a branch per point that the processor could not
        // predict costs more than the write)
        let r2 = radius * radius;
        for run in self.disc_rows(centre, radius) {
            let (items, points) = (&self.items[run.clone()], &self.points[run]);
            let mut kept = out.len();
            out.resize(kept + items.len(), 0);
            for (&i, p) in items.iter().zip(points) {
                out[kept] = i;
                kept += usize::from((p - centre).norm_squared() <= r2);
            }
            out.truncate(kept);
        }
        sort_distinct(out);
    }

    /// Whether some point within `radius` of `centre` (closed disc)
    /// satisfies `pred`, asked of the candidates cell by cell until one
    /// does. For a predicate that implies the disc (for example a 3-D
    /// range test whose ground part is within `radius`), the answer is the
    /// predicate's `any` over all points.
    pub fn any_within(&self, centre: &Vec2, radius: f64, pred: impl FnMut(usize) -> bool) -> bool {
        self.in_disc(centre, radius).any(pred)
    }

    /// The points within `radius` of `centre` (closed disc), in the order
    /// of the cells' rows (increasing within a cell); none for an empty
    /// grid or a radius that is NaN or negative. A row's cells are
    /// consecutive in `items`, so each row of the disc's box is one run of
    /// points.
    fn in_disc<'a>(&'a self, centre: &'a Vec2, radius: f64) -> impl Iterator<Item = usize> + 'a {
        let r2 = radius * radius;
        self.disc_rows(centre, radius)
            .flat_map(move |run| self.items[run.clone()].iter().zip(&self.points[run]))
            .filter(move |(_, p)| (*p - centre).norm_squared() <= r2)
            .map(|(&i, _)| i)
    }

    /// The runs of `items` (and `points`) of the rows of cells that the
    /// disc's box meets, one run per row, in row order.
    fn disc_rows(&self, centre: &Vec2, radius: f64) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        // no rows to visit (1..1) for an empty grid, which may have no
        // cell to take coordinates in, or a NaN or negative radius
        let ((x0, y0), (x1, y1)) = if !self.points.is_empty() && radius >= 0.0 {
            (
                self.frame.coords(&Vec2::new(centre.x - radius, centre.y - radius)),
                self.frame.coords(&Vec2::new(centre.x + radius, centre.y + radius)),
            )
        } else {
            ((0, 1), (0, 0))
        };
        (y0..y1 + 1).map(move |cy| self.start[self.frame.index(x0, cy)]..self.start[self.frame.index(x1, cy) + 1])
    }

    /// The point minimising `cost(i, ground distance^2)` where `cost` is at
    /// least the squared ground distance (for example the 3-D squared
    /// distance to a point at a height): the search widens ring by ring and
    /// stops once no farther cell can beat the best. Ties go to the lower
    /// index. `None` when empty.
    pub fn nearest_by(&self, centre: &Vec2, cost: impl Fn(usize, f64) -> f64) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let (cx, cy) = self.frame.coords(centre);
        let (cols, rows) = (self.frame.cols, self.frame.rows);
        let mut best: Option<(usize, f64)> = None;
        // Rings 0 and 1 (no test can stop the search before them: a point
        // of ring 1 may be as close as one of ring 0) as the 3 x 3 block of
        // cells around the centre's, row by row: a row's cells are
        // consecutive in `items`, so each row is one run of points.
        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(cols - 1));
        for y in cy.saturating_sub(1)..=(cy + 1).min(rows - 1) {
            self.scan_cells(y, x0, x1, centre, &cost, &mut best);
        }
        let max_ring = cols.max(rows);
        for ring in 2..=max_ring {
            // any point in this ring is at least (ring - 1) cells away
            if let Some((_, b)) = best {
                let gap = (ring - 1) as f64 * self.frame.cell;
                if gap * gap > b {
                    break;
                }
            }
            // the ring's border cells only, clipped to the grid: O(ring)
            // cells per ring, so a search costs at most O(cells)
            let (lo_x, hi_x) = (cx as isize - ring as isize, cx as isize + ring as isize);
            let (lo_y, hi_y) = (cy as isize - ring as isize, cy as isize + ring as isize);
            let (x0, x1) = (lo_x.max(0) as usize, hi_x.min(cols as isize - 1) as usize);
            for y in [lo_y, hi_y] {
                if (0..rows as isize).contains(&y) {
                    self.scan_cells(y as usize, x0, x1, centre, &cost, &mut best);
                }
            }
            for x in [lo_x, hi_x] {
                if (0..cols as isize).contains(&x) {
                    for y in (lo_y + 1).max(0) as usize..=(hi_y - 1).min(rows as isize - 1) as usize {
                        self.scan_cells(y, x as usize, x as usize, centre, &cost, &mut best);
                    }
                }
            }
        }
        best
    }

    /// Per cell, the points of the 3 x 3 block of cells around it (the
    /// first two rings of [`PointGrid::nearest_by`], clipped to the grid)
    /// packed with `extra(i)`, for [`PointGrid::nearest_plus`].
    pub fn blocks(&self, extra: impl Fn(usize) -> f64) -> Blocks {
        // every point is visited from at most the 9 cells around its own
        let mut entries = Vec::with_capacity(9 * self.points.len());
        let start = self.block_runs(|i, point| entries.push(BlockEntry { point: *point, extra: extra(i), index: i }));
        Blocks { start, entries }
    }

    /// Walks the cells row by row and, for each, the points of the 3 x 3
    /// block of cells around it (clipped to the grid) in the order
    /// [`PointGrid::nearest_by`] scans its first two rings, calling
    /// `visit(point index, point)` for each; returns per cell `c` the count of
    /// visits before it, with the total at the end (`cells + 1` numbers),
    /// so that whatever `visit` packs per point, cell `c`'s run is
    /// `start[c]..start[c + 1]` of it. With no points, `[0]`.
    pub fn block_runs(&self, mut visit: impl FnMut(usize, &Vec2)) -> Vec<usize> {
        let (cols, rows) = (self.frame.cols, self.frame.rows);
        let mut start = Vec::with_capacity(self.frame.len() + 1);
        start.push(0);
        let mut count = 0;
        if !self.points.is_empty() {
            for cy in 0..rows {
                for cx in 0..cols {
                    let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(cols - 1));
                    for y in cy.saturating_sub(1)..=(cy + 1).min(rows - 1) {
                        let run = self.start[self.frame.index(x0, y)]..self.start[self.frame.index(x1, y) + 1];
                        for (&i, p) in self.items[run.clone()].iter().zip(&self.points[run]) {
                            visit(i, p);
                            count += 1;
                        }
                    }
                    start.push(count);
                }
            }
        }
        start
    }

    /// The grid's cells.
    pub fn frame(&self) -> &GridFrame {
        &self.frame
    }

    /// [`PointGrid::nearest_by`] for the cost `ground distance^2 +
    /// extra(i)` with `extra` non-negative, `blocks` this grid's
    /// [`PointGrid::blocks`] of the same `extra`: the centre's block is
    /// scanned as one packed run, and when a point of it is nearer than a
    /// cell (so the search would stop there) that is the answer; otherwise
    /// the ring-by-ring search gives it. Either way the same point and cost
    /// as `nearest_by`.
    pub fn nearest_plus(&self, blocks: &Blocks, centre: &Vec2, extra: impl Fn(usize) -> f64) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let c = self.frame.cell_of(centre);
        let mut best: Option<(usize, f64)> = None;
        for e in &blocks.entries[blocks.start[c]..blocks.start[c + 1]] {
            offer(&mut best, e.index, (e.point - centre).norm_squared() + e.extra);
        }
        // what nearest_by would do at ring 2 with this best
        let cell = self.frame.cell;
        if self.frame.cols.max(self.frame.rows) < 2 || best.is_some_and(|(_, b)| cell * cell > b) {
            return best;
        }
        self.nearest_by(centre, |i, d2| d2 + extra(i))
    }

    /// Offers the points of cells `x0..=x1` of row `y` to `best` (lowest
    /// cost, ties to the lower index).
    #[inline(always)]
    fn scan_cells(
        &self,
        y: usize,
        x0: usize,
        x1: usize,
        centre: &Vec2,
        cost: &impl Fn(usize, f64) -> f64,
        best: &mut Option<(usize, f64)>,
    ) {
        let run = self.start[self.frame.index(x0, y)]..self.start[self.frame.index(x1, y) + 1];
        for (&i, p) in self.items[run.clone()].iter().zip(&self.points[run]) {
            offer(best, i, cost(i, (p - centre).norm_squared()));
        }
    }
}

/// Point `i` at cost `d` into `best`: the lower cost, ties to the lower
/// index (so the answer does not depend on the order points are offered).
#[inline(always)]
fn offer(best: &mut Option<(usize, f64)>, i: usize, d: f64) {
    if best.is_none_or(|(bi, b)| d < b || (d == b && i < bi)) {
        *best = Some((i, d));
    }
}

/// Sorts `v`, whose values are distinct, increasing. Distinct values
/// have one sorted order, so any sort gives the same result; from a few
/// hundred values a least-significant-digit radix sort (8 bits a pass,
/// as many passes as the largest value has bytes, the upper half of `v`
/// as its second buffer, kept with `v`'s capacity) costs less than a
/// comparison sort, whose branches the processor cannot predict.
fn sort_distinct(v: &mut Vec<usize>) {
    const RADIX_FROM: usize = 192;
    let n = v.len();
    if n < RADIX_FROM {
        v.sort_unstable();
        return;
    }
    let max = v.iter().copied().max().unwrap_or(0);
    let bits = usize::BITS - max.leading_zeros();
    v.resize(2 * n, 0);
    let (mut from, mut to) = v.split_at_mut(n);
    let mut in_upper = false;
    for shift in (0..bits).step_by(8) {
        let mut start = [0usize; 256];
        for &x in from.iter() {
            start[(x >> shift) & 0xff] += 1;
        }
        let mut sum = 0;
        for c in start.iter_mut() {
            (*c, sum) = (sum, sum + *c);
        }
        for &x in from.iter() {
            let d = (x >> shift) & 0xff;
            to[start[d]] = x;
            start[d] += 1;
        }
        std::mem::swap(&mut from, &mut to);
        in_upper = !in_upper;
    }
    if in_upper {
        v.copy_within(n.., 0);
    }
    v.truncate(n);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};
    use rand::Rng;

    #[test]
    fn a_frame_places_points_in_cells_and_clamps_the_rest_to_its_border() {
        let f = GridFrame { origin: Vec2::new(-10.0, 0.0), cell: 5.0, cols: 4, rows: 3 };
        assert_eq!(f.len(), 12);
        assert_eq!(f.coords(&Vec2::new(-10.0, 0.0)), (0, 0));
        assert_eq!(f.coords(&Vec2::new(-0.1, 14.9)), (1, 2));
        assert_eq!(f.cell_of(&Vec2::new(-0.1, 14.9)), 9);
        // a point on a cell's lower-left edge belongs to that cell
        assert_eq!(f.coords(&Vec2::new(0.0, 5.0)), (2, 1));
        assert_eq!(f.coords(&Vec2::new(-1e9, 1e9)), (0, 2));
        assert_eq!(f.coords(&Vec2::new(1e300, -1e300)), (3, 0));
        assert_eq!(f.coords(&Vec2::new(f64::NAN, f64::INFINITY)), (0, 0));
    }

    #[test]
    fn distinct_values_sort_as_a_comparison_sort_sorts_them() {
        let mut rng = stream_rng(4, RngStream::Study);
        for (n, bound) in [(0, 10), (5, 10), (191, 1 << 17), (192, 1 << 17), (700, 1 << 8), (1000, 1 << 20)]
            .into_iter()
            .chain([(300, usize::MAX), (257, 1 << 40)])
        {
            let mut seen = std::collections::BTreeSet::new();
            while seen.len() < n.min(bound) {
                seen.insert(rng.random_range(0..bound));
            }
            // shuffled, as the grid's rows give them
            let mut v: Vec<usize> = seen.iter().copied().collect();
            for k in (1..v.len()).rev() {
                v.swap(k, rng.random_range(0..=k));
            }
            let capacity = v.capacity();
            sort_distinct(&mut v);
            assert_eq!(v, seen.iter().copied().collect::<Vec<_>>(), "{n} values below {bound}");
            if n >= 192 {
                assert!(v.capacity() >= capacity);
            }
        }
    }

    #[test]
    fn queries_match_a_full_scan() {
        let area = Area::default();
        let mut rng = stream_rng(4, RngStream::Study);
        let points: Vec<Vec2> =
            (0..2000).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        let h: Vec<f64> = (0..points.len()).map(|i| (i % 7) as f64).collect();
        for cell in [1.0, 7.5, 40.0, 500.0] {
            let g = PointGrid::build(&area, cell, &points);
            let blocks = g.blocks(|i| h[i] * h[i]);
            let mut out = Vec::new();
            for _ in 0..50 {
                let c = Vec2::new(rng.random_range(-10.0..110.0), rng.random_range(-10.0..110.0));
                let r = rng.random_range(0.0..30.0);
                g.within(&c, r, &mut out);
                let scan: Vec<usize> = (0..points.len()).filter(|&i| (points[i] - c).norm() <= r).collect();
                assert_eq!(out, scan);
                let (bi, bd) = g.nearest_by(&c, |i, d2| d2 + h[i] * h[i]).unwrap();
                // the packed block gives the same, whether it decides or not
                assert_eq!(g.nearest_plus(&blocks, &c, |i| h[i] * h[i]), Some((bi, bd)));
                let hit = |i: usize| (points[i] - c).norm_squared() + h[i] * h[i] <= r * r;
                assert_eq!(g.any_within(&c, r, hit), (0..points.len()).any(hit));
                let (si, sd) = (0..points.len())
                    .map(|i| (i, (points[i] - c).norm_squared() + h[i] * h[i]))
                    .fold((usize::MAX, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                assert_eq!((bi, bd), (si, sd));
            }
        }
    }

    #[test]
    fn the_nearest_point_is_a_scan_s_beyond_the_grid_and_on_ties() {
        // points outside the area (clamped into border cells) and on an
        // integer lattice, so that many distances tie exactly
        let area = Area::default();
        let mut rng = stream_rng(9, RngStream::Study);
        let points: Vec<Vec2> =
            (0..600).map(|_| Vec2::new(rng.random_range(-30..130) as f64, rng.random_range(-30..130) as f64)).collect();
        for cell in [3.0, 10.0, 33.0] {
            let g = PointGrid::build(&area, cell, &points);
            let blocks = g.blocks(|_| 0.0);
            for _ in 0..300 {
                let c = Vec2::new(rng.random_range(-40..140) as f64, rng.random_range(-40..140) as f64);
                let scan = (0..points.len())
                    .map(|i| (i, (points[i] - c).norm_squared()))
                    .fold((usize::MAX, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                assert_eq!(g.nearest_by(&c, |_, d2| d2), Some(scan));
                assert_eq!(g.nearest_plus(&blocks, &c, |_| 0.0), Some(scan));
            }
        }
    }
}
