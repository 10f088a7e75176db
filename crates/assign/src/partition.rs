//! Partitions of `Q` (Definition 10), the Voronoi and power partitions
//! (Definitions 11, 12), neighbours (6.11), centroids (6.13), the energy
//! (6.9) and the pairwise update (6.14).

use crate::region::{HalfPlane, Region};
use swarmtrack_core::cost::{energy, target_centroids};
use swarmtrack_core::{Area, GridFrame, Vec2};

/// An ordered collection of regions, one per agent, whose union is `Q`.
#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    /// The rectangle being partitioned.
    pub area: Area,
    /// Region `v^i` of agent `i`.
    pub regions: Vec<Region>,
}

/// The regions' pieces bucketed in a grid over `Q`, for point queries in
/// near-constant time: each cell lists the `(region, piece)` pairs whose
/// bounding box meets it, in region order.
#[derive(Debug, Clone)]
pub struct RegionIndex {
    frame: GridFrame,
    start: Vec<usize>,
    items: Vec<(u32, u32)>,
    /// The indexed partition's area and its [`Partition::eps`], so that a
    /// query against it does not compute the tolerance again.
    area: Area,
    eps: f64,
}

impl RegionIndex {
    /// Indexes `partition` (about one cell per piece).
    pub fn build(partition: &Partition) -> Self {
        let area = &partition.area;
        let pieces: usize = partition.regions.iter().map(|r| r.piece_count()).sum::<usize>().max(1);
        let cell = (area.measure() / pieces as f64).sqrt().max(1e-9 * area.diameter());
        let cols = ((area.width() / cell).ceil() as usize).clamp(1, 4096);
        let rows = ((area.height() / cell).ceil() as usize).clamp(1, 4096);
        let cell = (area.width() / cols as f64).max(area.height() / rows as f64);
        let frame = GridFrame { origin: Vec2::new(area.e_min, area.n_min), cell, cols, rows };
        let eps = partition.eps();
        let mut index = RegionIndex { frame, start: vec![0; frame.len() + 1], items: Vec::new(), area: *area, eps };
        let mut spans = Vec::with_capacity(pieces);
        for (i, r) in partition.regions.iter().enumerate() {
            for (j, piece) in r.pieces().iter().enumerate() {
                let ring = crate::region::ring(piece);
                let (mut lo, mut hi) =
                    (Vec2::new(f64::INFINITY, f64::INFINITY), Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
                for c in ring {
                    lo = lo.inf(&Vec2::new(c.x, c.y));
                    hi = hi.sup(&Vec2::new(c.x, c.y));
                }
                let (x0, y0) = index.frame.coords(&Vec2::new(lo.x - eps, lo.y - eps));
                let (x1, y1) = index.frame.coords(&Vec2::new(hi.x + eps, hi.y + eps));
                spans.push((i as u32, j as u32, x0, y0, x1, y1));
            }
        }
        for &(_, _, x0, y0, x1, y1) in &spans {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    index.start[frame.index(x, y) + 1] += 1;
                }
            }
        }
        for c in 0..frame.len() {
            index.start[c + 1] += index.start[c];
        }
        index.items = vec![(0, 0); index.start[frame.len()]];
        let mut fill = index.start.clone();
        for &(i, j, x0, y0, x1, y1) in &spans {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let c = frame.index(x, y);
                    index.items[fill[c]] = (i, j);
                    fill[c] += 1;
                }
            }
        }
        index
    }

    /// `partition`'s tolerance: the one kept for the indexed partition's
    /// area.
    fn eps(&self, partition: &Partition) -> f64 {
        if partition.area == self.area { self.eps } else { partition.eps() }
    }

    /// The `(region, piece)` pairs of cell `cell`, in region order.
    fn cell_items(&self, cell: usize) -> &[(u32, u32)] {
        &self.items[self.start[cell]..self.start[cell + 1]]
    }

    fn candidates(&self, p: &Vec2) -> &[(u32, u32)] {
        self.cell_items(self.frame.cell_of(p))
    }

    /// [`Partition::owner_of`] through the index (the partition it was
    /// built from).
    pub fn owner_of(&self, partition: &Partition, p: &Vec2) -> Option<usize> {
        let eps = self.eps(partition);
        self.candidates(p)
            .iter()
            .find(|(i, j)| partition.regions[*i as usize].piece_contains(*j as usize, p, eps))
            .map(|(i, _)| *i as usize)
    }

    /// [`Partition::containing_count`] through the index.
    pub fn containing_count(&self, partition: &Partition, p: &Vec2) -> usize {
        self.owner_and_count(partition, p).1
    }

    /// [`RegionIndex::owner_of`] and [`RegionIndex::containing_count`] of
    /// `p` from one walk over its cell's pieces (the owner is the first
    /// region found, as the candidates are in region order).
    pub fn owner_and_count(&self, partition: &Partition, p: &Vec2) -> (Option<usize>, usize) {
        self.owner_and_count_in(partition, self.eps(partition), self.frame.cell_of(p), p)
    }

    /// [`RegionIndex::owner_and_count`] of `p` in its cell `cell`, with
    /// `partition`'s tolerance `eps`.
    fn owner_and_count_in(&self, partition: &Partition, eps: f64, cell: usize, p: &Vec2) -> (Option<usize>, usize) {
        let (mut owner, mut count) = (None, 0);
        let mut last = u32::MAX;
        for (i, j) in self.cell_items(cell) {
            if *i != last && partition.regions[*i as usize].piece_contains(*j as usize, p, eps) {
                owner.get_or_insert(*i as usize);
                count += 1;
                last = *i;
            }
        }
        (owner, count)
    }

    /// The grid the pieces are bucketed in.
    pub fn frame(&self) -> &GridFrame {
        &self.frame
    }

    /// [`RegionIndex::owner_and_count`] of every point of `points`, given
    /// to `found(k, owner, count)` for the `k`-th, in order. Consecutive
    /// points in one cell of [`RegionIndex::frame`] (from 8 up to 64) are
    /// asked together: each piece of the cell tests all of them at once
    /// ([`Region::piece_mask`]), so points that come cell by cell cost
    /// much less than one query each. The answers are those of the single
    /// query whatever the order.
    pub fn owners_and_counts(
        &self,
        partition: &Partition,
        points: &[Vec2],
        mut found: impl FnMut(usize, Option<usize>, usize),
    ) {
        let eps = self.eps(partition);
        let (mut xs, mut ys) = ([0.0f64; 64], [0.0f64; 64]);
        let mut from = 0;
        while from < points.len() {
            let cell = self.frame.cell_of(&points[from]);
            let mut to = from + 1;
            while to < points.len() && to - from < 64 && self.frame.cell_of(&points[to]) == cell {
                to += 1;
            }
            let run = &points[from..to];
            if run.len() < BATCH_FROM {
                // too few for the batch's set-up to pay
                for (k, p) in run.iter().enumerate() {
                    let (owner, count) = self.owner_and_count_in(partition, eps, cell, p);
                    found(from + k, owner, count);
                }
                from = to;
                continue;
            }
            for (k, p) in run.iter().enumerate() {
                (xs[k], ys[k]) = (p.x, p.y);
            }
            let (xs, ys) = (&xs[..run.len()], &ys[..run.len()]);
            let mut owner = [u32::MAX; 64];
            let mut count = [0usize; 64];
            // per point, the region last found to hold it: the candidates
            // are in region order, so a region's pieces come together and
            // a region is counted once, as the single query counts it
            let mut last = [u32::MAX; 64];
            for &(i, j) in self.cell_items(cell) {
                let mut held = partition.regions[i as usize].piece_mask(j as usize, xs, ys, eps);
                while held != 0 {
                    let k = held.trailing_zeros() as usize;
                    held &= held - 1;
                    if last[k] != i {
                        if owner[k] == u32::MAX {
                            owner[k] = i;
                        }
                        count[k] += 1;
                        last[k] = i;
                    }
                }
            }
            for k in 0..run.len() {
                found(from + k, (owner[k] != u32::MAX).then_some(owner[k] as usize), count[k]);
            }
            from = to;
        }
    }
}

/// From this many consecutive points in one cell,
/// [`RegionIndex::owners_and_counts`] asks them together; a shorter run
/// asks [`RegionIndex::owner_and_count`] point by point.
const BATCH_FROM: usize = 8;

/// The neighbour pairs (6.11) of a partition that changes a little from
/// one call to the next: a pair of regions neither of which changed keeps
/// what it was; every pair with a changed region is tested again, with the
/// same bounding-box test and the same [`Region::touches`] as
/// [`Partition::neighbours`], so the list is that function's, exactly. A
/// region's change is seen by comparing it with the copy kept at the last
/// call (regions that did not change are not copied again).
#[derive(Debug, Clone, Default)]
pub struct NeighbourCache {
    area: Option<Area>,
    regions: Vec<Region>,
    pairs: Vec<(usize, usize)>,
}

impl NeighbourCache {
    /// [`Partition::neighbours`] of `partition`.
    pub fn neighbours(&mut self, partition: &Partition) -> &[(usize, usize)] {
        let n = partition.len();
        if self.area != Some(partition.area) || self.regions.len() != n {
            self.area = Some(partition.area);
            self.regions.clone_from(&partition.regions);
            self.pairs = partition.neighbours();
            return &self.pairs;
        }
        let changed: Vec<bool> = partition.regions.iter().zip(&self.regions).map(|(a, b)| a != b).collect();
        let count = changed.iter().filter(|c| **c).count();
        if count == 0 {
            return &self.pairs;
        }
        if count * 2 > n {
            // most changed: the sweep over all of them is cheaper
            self.regions.clone_from(&partition.regions);
            self.pairs = partition.neighbours();
            return &self.pairs;
        }
        let tol = partition.touch_tolerance();
        let boxes: Vec<Option<(Vec2, Vec2)>> = partition.regions.iter().map(|r| r.bounding_box()).collect();
        self.pairs.retain(|&(i, j)| !changed[i] && !changed[j]);
        for i in (0..n).filter(|&i| changed[i]) {
            let Some((lo_i, hi_i)) = boxes[i] else { continue };
            // each pair once: a changed j only from the lower of the two
            for j in (0..n).filter(|&j| j != i && (!changed[j] || j > i)) {
                let Some((lo_j, hi_j)) = boxes[j] else { continue };
                if lo_j.x > hi_i.x + tol || lo_i.x > hi_j.x + tol || lo_j.y > hi_i.y + tol || lo_i.y > hi_j.y + tol {
                    continue;
                }
                if partition.regions[i].touches(&partition.regions[j], tol) {
                    self.pairs.push((i.min(j), i.max(j)));
                }
            }
        }
        self.pairs.sort_unstable();
        for (i, r) in partition.regions.iter().enumerate() {
            if changed[i] {
                self.regions[i].clone_from(r);
            }
        }
        &self.pairs
    }
}

/// What [`Partition::check`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartitionCheck {
    /// `|sum_i |v^i| - |Q|| / |Q|`.
    pub area_error: f64,
    /// Largest pairwise intersection area, relative to `|Q|`.
    pub max_overlap: f64,
    /// Number of empty regions.
    pub empty_regions: usize,
    /// Largest excess of a piece's convex hull over its area, relative to
    /// `|Q|`: how far the pieces are from the representation's invariant
    /// (convex pieces), in the same units as the other measures.
    pub convexity_defect: f64,
}

/// What [`Partition::cover_check`] measured, relative to `|Q|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverCheck {
    /// Area of `Q` in no region.
    pub gap: f64,
    /// Area in two regions (summed over pairs).
    pub overlap: f64,
    /// Area in three regions (an agent that took in a neighbour's piece can
    /// pass it on before that neighbour has let go of it).
    pub triple_overlap: f64,
}

impl PartitionCheck {
    /// Whether the regions cover `Q` with disjoint interiors to `tol`
    /// (relative to `|Q|`) and none is empty.
    pub fn is_valid(&self, tol: f64) -> bool {
        self.area_error <= tol && self.max_overlap <= tol && self.empty_regions == 0 && self.convexity_defect <= tol
    }
}

impl Partition {
    /// Length below which two points are the same (m): 1e-12 of the scale
    /// of `Q`'s coordinates.
    pub fn eps(&self) -> f64 {
        eps_for(&self.area)
    }

    /// How far inside the chord of its neighbours a corner of a piece may
    /// lie and the piece still count as convex (m): 1e-9 of the scale of `Q`
    /// (rounding of short edges; 1e-7 m for the default `Q`).
    pub fn convexity_tolerance(&self) -> f64 {
        1000.0 * self.eps()
    }

    /// Distance below which two region boundaries touch (m): 1e-9 of the
    /// diagonal of `Q` (DESIGN.md, "Neighbours").
    pub fn touch_tolerance(&self) -> f64 {
        Self::touch_tolerance_for(&self.area)
    }

    /// [`Partition::touch_tolerance`] of a partition of `area`.
    pub fn touch_tolerance_for(area: &Area) -> f64 {
        1e-9 * area.diameter()
    }

    /// Number of regions `n`.
    pub fn len(&self) -> usize {
        self.regions.len()
    }

    /// Whether there is no region.
    pub fn is_empty(&self) -> bool {
        self.regions.is_empty()
    }

    /// The Voronoi partition (6.2) of `Q` by `generators` (Definition 11).
    pub fn voronoi(area: &Area, generators: &[Vec2]) -> Partition {
        Self::power(area, generators, &vec![0.0; generators.len()])
    }

    /// The power partition of `Q` by `generators` with weights `weights`:
    /// `v^i = {g : ||g - y_i||^2 - w_i <= ||g - y_j||^2 - w_j for all j}`
    /// (Definition 12 with squared distances, DESIGN.md). Equal weights give
    /// the Voronoi partition. Coincident generators are separated by a tiny
    /// deterministic nudge (1e-7 of the diagonal of `Q`, or ten times the
    /// snapping distance when `Q` lies far from the origin; towards the
    /// inside of `Q`) so every cell keeps an interior.
    ///
    /// # Panics
    /// If `weights` and `generators` differ in length (a caller bug).
    pub fn power(area: &Area, generators: &[Vec2], weights: &[f64]) -> Partition {
        assert_eq!(generators.len(), weights.len(), "one weight per generator");
        let eps = eps_for(area);
        let snap = snap_for(area);
        let mut ys: Vec<Vec2> = generators.to_vec();
        // (at least ten times the snapping distance, or the snap would
        // merge the copies again: this bites only for a Q far from the
        // origin, where the tolerances, relative to the coordinates, grow)
        let nudge = (1e-7 * area.diameter()).max(10.0 * snap);
        let centre = area.centre();
        for i in 1..ys.len() {
            let mut turn = 0;
            // (bounded: a nudge is at least ten times the test distance, so
            // a few turns separate any copy)
            while turn < 64 && (0..i).any(|j| (ys[j] - ys[i]).norm() <= 10.0 * eps) {
                // towards the inside of Q (so the nudged cell is not empty),
                // turned by up to 45 degrees so several copies separate
                let inward = centre - ys[i];
                let base = if inward.norm() > 0.0 { inward.y.atan2(inward.x) } else { 0.0 };
                let frac = ((i + turn) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                let a = base + frac * std::f64::consts::FRAC_PI_2;
                ys[i] += Vec2::new(a.cos(), a.sin()) * nudge;
                turn += 1;
            }
        }
        let w_max = weights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut order: Vec<usize> = Vec::with_capacity(ys.len());
        let regions = (0..ys.len())
            .map(|i| {
                order.clear();
                order.extend((0..ys.len()).filter(|&j| j != i));
                order.sort_unstable_by(|&a, &b| {
                    (ys[a] - ys[i]).norm_squared().total_cmp(&(ys[b] - ys[i]).norm_squared())
                });
                let mut cell = Region::rectangle(area);
                for &j in order.iter() {
                    // no farther generator can cut the cell once
                    // (d - rho)^2 - w_max >= rho^2 - w_i, with rho the cell's
                    // farthest point from y_i
                    let d = (ys[j] - ys[i]).norm();
                    let rho = cell
                        .pieces()
                        .iter()
                        .flat_map(|p| crate::region::ring(p).iter())
                        .map(|c| (Vec2::new(c.x, c.y) - ys[i]).norm())
                        .fold(0.0, f64::max);
                    if d >= rho && (d - rho).powi(2) - w_max >= rho * rho - weights[i] + eps {
                        break;
                    }
                    if let Some(h) = HalfPlane::power_bisector(&ys[i], weights[i], &ys[j], weights[j]) {
                        cell = cell.clip(&h, snap, eps);
                        if cell.is_empty() {
                            break;
                        }
                    }
                }
                cell
            })
            .collect();
        Partition { area: *area, regions }
    }

    /// Index of the region holding `p`: the lowest index among the regions
    /// whose closed set contains it (a point on a shared border goes to the
    /// lower index), so every point of `Q` has exactly one owner.
    pub fn owner_of(&self, p: &Vec2) -> Option<usize> {
        let eps = self.eps();
        self.regions.iter().position(|r| r.contains(p, eps))
    }

    /// [`Partition::owner_of`] for every point (through a [`RegionIndex`]
    /// when there are many).
    pub fn owners(&self, points: &[Vec2]) -> Vec<Option<usize>> {
        if points.len() * self.regions.len() <= 4096 {
            return points.iter().map(|p| self.owner_of(p)).collect();
        }
        let index = self.index();
        points.iter().map(|p| index.owner_of(self, p)).collect()
    }

    /// Number of regions whose closed set contains `p`.
    pub fn containing_count(&self, p: &Vec2) -> usize {
        let eps = self.eps();
        self.regions.iter().filter(|r| r.contains(p, eps)).count()
    }

    /// A grid index of the regions' pieces for fast point queries.
    pub fn index(&self) -> RegionIndex {
        RegionIndex::build(self)
    }

    /// Neighbour pairs `(i, j)`, `i < j`, whose boundaries touch (6.11),
    /// in lexicographic order. Only pairs whose bounding boxes meet are
    /// tested (sweep along East).
    pub fn neighbours(&self) -> Vec<(usize, usize)> {
        let tol = self.touch_tolerance();
        let n = self.regions.len();
        let boxes: Vec<Option<(Vec2, Vec2)>> = self.regions.iter().map(|r| r.bounding_box()).collect();
        let mut order: Vec<usize> = (0..n).filter(|&i| boxes[i].is_some()).collect();
        order.sort_unstable_by(|&a, &b| boxes[a].expect("some").0.x.total_cmp(&boxes[b].expect("some").0.x));
        let mut out = Vec::new();
        for (k, &i) in order.iter().enumerate() {
            let (lo_i, hi_i) = boxes[i].expect("some");
            for &j in &order[k + 1..] {
                let (lo_j, hi_j) = boxes[j].expect("some");
                if lo_j.x > hi_i.x + tol {
                    break;
                }
                if lo_j.y > hi_i.y + tol || lo_i.y > hi_j.y + tol {
                    continue;
                }
                if self.regions[i].touches(&self.regions[j], tol) {
                    out.push((i.min(j), i.max(j)));
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Whether regions `i` and `j` are neighbours.
    pub fn are_neighbours(&self, i: usize, j: usize) -> bool {
        self.regions[i].touches(&self.regions[j], self.touch_tolerance())
    }

    /// The neighbours of region `i`.
    pub fn neighbours_of(&self, i: usize) -> Vec<usize> {
        let tol = self.touch_tolerance();
        (0..self.regions.len()).filter(|&j| j != i && self.regions[i].touches(&self.regions[j], tol)).collect()
    }

    /// The centroid (6.13) of region `i` from the measured target positions
    /// `observed` (an agent's own observations): the mean of those inside
    /// the region; a region holding none uses its area centroid
    /// (DESIGN.md); an empty region `None`.
    pub fn centroid(&self, i: usize, observed: &[Vec2]) -> Option<Vec2> {
        region_centroid(&self.regions[i], observed, self.eps())
    }

    /// The energy `H(v, C(v))` of (6.9) for the true target positions:
    /// every target is charged to the centre of mass of the targets in its
    /// region.
    pub fn energy(&self, targets: &[Vec2]) -> f64 {
        let owner = self.owners(targets);
        let centres: Vec<Vec2> = target_centroids(&owner, targets, self.regions.len())
            .into_iter()
            .map(|c| c.unwrap_or_else(Vec2::zeros))
            .collect();
        energy(&owner, &centres, targets)
    }

    /// The update (6.14) of regions `i` and `j` with centres `c_i`, `c_j`
    /// and power weights `w_i`, `w_j`:
    ///
    /// ```text
    /// v_i' = (v_i ∪ v_j) ∩ B(c_i, c_j),   v_j' = (v_i ∪ v_j) ∩ B(c_j, c_i)
    /// ```
    ///
    /// Returns whether the regions changed. It is not applied when
    /// `c_i == c_j` (no bisector) or when it would leave one region without
    /// area (possible only for a non-convex region whose centroid lies
    /// outside it); either way the partition stays a partition.
    pub fn pairwise_update(&mut self, i: usize, j: usize, ci: &Vec2, wi: f64, cj: &Vec2, wj: f64) -> bool {
        match self.pairwise_split(i, j, ci, wi, cj, wj) {
            Some((a, b)) => {
                self.regions[i] = a;
                self.regions[j] = b;
                true
            }
            None => false,
        }
    }

    /// The two regions (6.14) would produce, without applying them.
    pub fn pairwise_split(
        &self,
        i: usize,
        j: usize,
        ci: &Vec2,
        wi: f64,
        cj: &Vec2,
        wj: f64,
    ) -> Option<(Region, Region)> {
        split_pair(&self.regions[i], &self.regions[j], ci, wi, cj, wj, &self.area)
    }

    /// Measures how far the regions are from covering `Q` when they may
    /// overlap (gossip): the uncovered area (exact: the union is the sum of
    /// each region minus those before it), the area in two regions summed
    /// over pairs, and the area in three.
    pub fn cover_check(&self) -> CoverCheck {
        let q = self.area.measure();
        let eps = self.eps();
        let n = self.regions.len();
        let mut union = 0.0;
        let mut before = Region::empty();
        for r in &self.regions {
            union += r.difference(&before, eps).area();
            before = before.union_disjoint(r);
        }
        let mut overlap = 0.0;
        let mut triple = 0.0;
        for i in 0..n {
            for j in (i + 1)..n {
                let both = self.regions[i].intersection(&self.regions[j]);
                let a = both.area();
                if a <= 0.0 {
                    continue;
                }
                overlap += a;
                for k in (j + 1)..n {
                    triple += both.intersection_area(&self.regions[k]);
                }
            }
        }
        CoverCheck { gap: ((q - union) / q).max(0.0), overlap: overlap / q, triple_overlap: triple / q }
    }

    /// Symmetric-difference area between this partition and `other`,
    /// region by region, relative to `|Q|`.
    pub fn symmetric_difference(&self, other: &Partition) -> f64 {
        let total: f64 = self
            .regions
            .iter()
            .zip(&other.regions)
            .map(|(a, b)| (a.area() + b.area() - 2.0 * a.intersection_area(b)).max(0.0))
            .sum();
        total / self.area.measure()
    }

    /// Measures how far the regions are from a partition of `Q`.
    pub fn check(&self) -> PartitionCheck {
        let q = self.area.measure();
        let total: f64 = self.regions.iter().map(|r| r.area()).sum();
        let mut max_overlap: f64 = 0.0;
        for i in 0..self.regions.len() {
            for j in (i + 1)..self.regions.len() {
                max_overlap = max_overlap.max(self.regions[i].intersection_area(&self.regions[j]));
            }
        }
        PartitionCheck {
            area_error: (total - q).abs() / q,
            max_overlap: max_overlap / q,
            empty_regions: self.regions.iter().filter(|r| r.area() <= 0.0).count(),
            convexity_defect: self.regions.iter().map(|r| r.convexity_defect()).fold(0.0, f64::max) / q,
        }
    }
}

/// The centroid (6.13) of `region` from measured target positions: the mean
/// of those inside it (within `eps`); its area centroid when none is;
/// `None` for an empty region.
pub fn region_centroid(region: &Region, observed: &[Vec2], eps: f64) -> Option<Vec2> {
    let masks = observed.chunks(64).map(|block| region.contains_mask(block.len(), |k| block[k], eps));
    centroid_of_inside(region, observed, masks)
}

/// [`region_centroid`] from the masks that say which of `observed` lie in
/// `region`: `masks` yields [`Region::contains_mask`] of each block of 64
/// points in order (a caller that needs the masks for more than the
/// centroid computes them once). The same points summed in the same order.
pub fn centroid_of_inside(region: &Region, observed: &[Vec2], masks: impl IntoIterator<Item = u64>) -> Option<Vec2> {
    let (mut sum, mut count) = (Vec2::zeros(), 0usize);
    for (block, mut inside) in observed.chunks(64).zip(masks) {
        while inside != 0 {
            sum += block[inside.trailing_zeros() as usize];
            count += 1;
            inside &= inside - 1;
        }
    }
    if count > 0 { Some(sum / count as f64) } else { region.area_centroid() }
}

/// The outcome of (6.14) for an exchange between `i` and `j`, with what each
/// side gains (so each can take in its gains before giving anything up).
#[derive(Debug, Clone, PartialEq)]
pub struct ExchangeSplit {
    /// `v_i'`.
    pub vi: Region,
    /// `v_j'`.
    pub vj: Region,
    /// `v_i' ∩ v_j` (what `i` takes from `j`).
    pub gains_i: Region,
    /// `v_j' ∩ v_i` (what `j` takes from `i`).
    pub gains_j: Region,
}

/// (6.14) for `v_i`, `v_j` with their gains; `None` when the update does not
/// apply (see [`Partition::pairwise_update`]). Both sides of an exchange
/// compute it from the same inputs (the regions as sent over the network),
/// so they get the same result bit for bit. A side that needs only part of
/// it computes that part alone, with the same arithmetic: the initiator
/// `v_i'` ([`initiator_split`]), the responder `v_j'` and its gains
/// ([`responder_split`]).
pub fn exchange_split(
    vi: &Region,
    ci: &Vec2,
    wi: f64,
    vj: &Region,
    cj: &Vec2,
    wj: f64,
    area: &Area,
) -> Option<ExchangeSplit> {
    let (h, mut new_i, mut new_j) = split_unmerged(vi, vj, ci, wi, cj, wj, area)?;
    let eps = eps_for(area);
    new_i.merge_pieces(eps);
    new_j.merge_pieces(eps);
    Some(ExchangeSplit {
        vi: new_i,
        vj: new_j,
        gains_i: gains(vj, &h, area),
        gains_j: gains(vi, &h.complement(), area),
    })
}

/// The responder's part of [`exchange_split`]: `(v_j', gains_j)`, equal to
/// those fields of the whole split, without the initiator's half and gains.
pub fn responder_split(
    vi: &Region,
    ci: &Vec2,
    wi: f64,
    vj: &Region,
    cj: &Vec2,
    wj: f64,
    area: &Area,
) -> Option<(Region, Region)> {
    let (h, _, mut new_j) = split_unmerged(vi, vj, ci, wi, cj, wj, area)?;
    new_j.merge_pieces(eps_for(area));
    Some((new_j, gains(vi, &h.complement(), area)))
}

/// The initiator's part of [`exchange_split`]: `v_i'`, and `v_j'` with its
/// pieces as the split left them (the responder merges them in its own
/// copy; [`Region::merge_pieces`] with [`eps_for`] gives the whole split's
/// `v_j'`).
pub fn initiator_split(
    vi: &Region,
    ci: &Vec2,
    wi: f64,
    vj: &Region,
    cj: &Vec2,
    wj: f64,
    area: &Area,
) -> Option<(Region, Region)> {
    let (_, mut new_i, new_j) = split_unmerged(vi, vj, ci, wi, cj, wj, area)?;
    new_i.merge_pieces(eps_for(area));
    Some((new_i, new_j))
}

/// What the side of `h` takes of `from`: its clip by `h`, pieces merged.
fn gains(from: &Region, h: &HalfPlane, area: &Area) -> Region {
    let eps = eps_for(area);
    let mut g = from.clip(h, snap_for(area), eps);
    g.merge_pieces(eps);
    g
}

/// The split (6.14) of `v_i ∪ v_j` by the (power) bisector of the centres;
/// `None` when there is no bisector or one side would be empty.
pub fn split_pair(
    vi: &Region,
    vj: &Region,
    ci: &Vec2,
    wi: f64,
    cj: &Vec2,
    wj: f64,
    area: &Area,
) -> Option<(Region, Region)> {
    let (_, mut a, mut b) = split_unmerged(vi, vj, ci, wi, cj, wj, area)?;
    let eps = eps_for(area);
    a.merge_pieces(eps);
    b.merge_pieces(eps);
    Some((a, b))
}

/// The bisector and the two sides of [`split_pair`] before their pieces
/// are merged (each side's merging depends on that side alone).
fn split_unmerged(
    vi: &Region,
    vj: &Region,
    ci: &Vec2,
    wi: f64,
    cj: &Vec2,
    wj: f64,
    area: &Area,
) -> Option<(HalfPlane, Region, Region)> {
    let eps = eps_for(area);
    let h = HalfPlane::power_bisector(ci, wi, cj, wj)?;
    let (a, b) = vi.split_union(vj, &h, snap_for(area), eps);
    let tiny = 1e-14 * area.measure();
    if a.area() <= tiny || b.area() <= tiny {
        return None;
    }
    Some((h, a, b))
}

/// Distance along an edge below which a cut is moved onto the edge's end:
/// 1e-8 of the scale of `Q`'s coordinates (1e-6 m for the default `Q`).
/// Borders then deviate from the bisector by at most this much.
pub fn snap_for(area: &Area) -> f64 {
    1e4 * eps_for(area)
}

/// Length below which two points of `area` are the same.
pub fn eps_for(area: &Area) -> f64 {
    1e-12 * area.magnitude().max(area.diameter())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voronoi_of_two_points_splits_in_half() {
        let q = Area::default();
        let p = Partition::voronoi(&q, &[Vec2::new(25.0, 50.0), Vec2::new(75.0, 50.0)]);
        assert!((p.regions[0].area() - 5000.0).abs() < 1e-9);
        assert!(p.check().is_valid(1e-12));
        assert_eq!(p.neighbours(), vec![(0, 1)]);
        assert_eq!(p.owner_of(&Vec2::new(10.0, 10.0)), Some(0));
        assert_eq!(p.owner_of(&Vec2::new(90.0, 10.0)), Some(1));
        assert_eq!(p.owner_of(&Vec2::new(50.0, 10.0)), Some(0), "border goes to the lower index");
    }

    #[test]
    fn coincident_generators_get_cells() {
        let q = Area::default();
        let g = [Vec2::new(50.0, 50.0), Vec2::new(50.0, 50.0), Vec2::new(10.0, 10.0)];
        let p = Partition::voronoi(&q, &g);
        let c = p.check();
        assert!(c.is_valid(1e-9), "{c:?}");
        // at the extremes of a valid Q too: five copies in the smallest,
        // in one far from the origin (UTM-like), and in the largest
        for q in [
            Area { e_min: 0.0, e_max: Area::MIN_SIDE, n_min: 0.0, n_max: Area::MIN_SIDE },
            Area { e_min: 5e5, e_max: 5e5 + 1000.0, n_min: 5e6, n_max: 5e6 + 1000.0 },
            Area { e_min: -Area::MAX_COORDINATE, e_max: Area::MAX_COORDINATE, n_min: -1e5, n_max: 1e5 },
        ] {
            assert!(q.validate().is_ok());
            let p = Partition::voronoi(&q, &[q.centre(); 5]);
            assert_eq!(p.regions.iter().filter(|r| !r.is_empty()).count(), 5, "{q:?}");
            let c = p.check();
            assert!(c.is_valid(1e-6), "{q:?}: {c:?}");
        }
    }

    #[test]
    fn pairwise_update_keeps_partition() {
        let q = Area::default();
        let g: Vec<Vec2> = (0..6).map(|i| Vec2::new(10.0 + 15.0 * i as f64, 20.0 + 11.0 * (i % 3) as f64)).collect();
        let mut p = Partition::voronoi(&q, &g);
        let (i, j) = p.neighbours()[0];
        assert!(p.pairwise_update(i, j, &Vec2::new(30.0, 60.0), 0.0, &Vec2::new(20.0, 10.0), 0.0));
        assert!(p.check().is_valid(1e-12));
    }

    #[test]
    fn each_side_of_an_exchange_computes_its_part_of_the_whole_split() {
        let q = Area::default();
        let g: Vec<Vec2> = (0..9).map(|i| Vec2::new(8.0 + 10.0 * i as f64, 15.0 + 23.0 * (i % 4) as f64)).collect();
        let p = Partition::voronoi(&q, &g);
        let mut applied = 0;
        for &(i, j) in &p.neighbours() {
            // centres off the generators, so the bisector moves the border
            // and the regions gain and lose pieces of each other
            let ci = g[i] + Vec2::new(3.0, -2.0);
            let cj = g[j] + Vec2::new(-1.5, 4.0);
            let (vi, vj) = (&p.regions[i], &p.regions[j]);
            let whole = exchange_split(vi, &ci, 0.5, vj, &cj, 0.0, &q);
            let pair = split_pair(vi, vj, &ci, 0.5, &cj, 0.0, &q);
            let initiator = initiator_split(vi, &ci, 0.5, vj, &cj, 0.0, &q).map(|(a, mut b)| {
                b.merge_pieces(eps_for(&q));
                (a, b)
            });
            let responder = responder_split(vi, &ci, 0.5, vj, &cj, 0.0, &q);
            match whole {
                Some(w) => {
                    assert_eq!(pair, Some((w.vi.clone(), w.vj.clone())), "pair {i}, {j}");
                    assert_eq!(initiator, Some((w.vi.clone(), w.vj.clone())), "pair {i}, {j}");
                    assert_eq!(responder, Some((w.vj.clone(), w.gains_j.clone())), "pair {i}, {j}");
                    assert!(w.gains_j.area() > 0.0 || w.gains_i.area() > 0.0, "pair {i}, {j} moved no border");
                    applied += 1;
                }
                None => assert!(pair.is_none() && initiator.is_none() && responder.is_none(), "pair {i}, {j}"),
            }
        }
        assert!(applied >= 5, "{applied} of the pairs' splits applied");
    }
}
