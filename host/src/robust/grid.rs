//! A uniform grid over a cloud for the queries ICP, verification and the point descriptors
//! ask millions of times: the nearest point within a radius of a few voxels, the k nearest
//! points (normals), and the points within a radius (descriptors).
//!
//! Written here rather than taken from kiddo (whose kd-tree answers the unbounded nearest
//! neighbour, so a query with nothing in reach still descends the tree; it was most of the
//! dense registration's time): with cells about as large as the radius, a query reads at most
//! the 27 cells around it, skips those farther than its best pair so far, and a query with
//! nothing in reach (most source points when the reference is a few requested nodes) stops at
//! one flag. Answers are exact; ties go to the lower index.

use std::ops::Range;

use nalgebra::Point3;

/// Most cells a grid allocates; a cloud spread wider gets larger cells (still exact, slower).
const MAX_CELLS: usize = 1 << 22;

/// Points bucketed by cell, each bucket's points contiguous and in index order.
pub struct Grid {
    /// Cell edge, metres.
    cell: f64,
    /// Corner of cell (0, 0, 0), metres.
    origin: [f64; 3],
    /// Cells per axis.
    dims: [usize; 3],
    /// Bucket `c` is `items[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    /// `(point index, coordinates)` in cell order.
    items: Vec<(u32, [f64; 3])>,
    /// Per cell: it or one of its 26 neighbours holds a point (a query within one cell of
    /// reach in a cell without is answered at once).
    occupied_near: Vec<bool>,
}

impl Grid {
    /// Buckets `points` into cells of at least `cell` metres (larger when the cloud would need
    /// more than `MAX_CELLS`).
    pub fn new(points: &[Point3<f64>], cell: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in points {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if points.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        let count = |cell: f64| [0, 1, 2].map(|a| ((hi[a] - lo[a]) / cell).floor() as usize + 1);
        let mut cell = cell;
        let cells = |cell: f64| count(cell).iter().fold(1usize, |n, &d| n.saturating_mul(d));
        while cells(cell) > MAX_CELLS {
            cell *= 2.0;
        }
        let dims = count(cell);
        let mut grid = Self {
            cell,
            origin: lo,
            dims,
            starts: Vec::new(),
            items: Vec::new(),
            occupied_near: Vec::new(),
        };
        let cells: Vec<usize> = points.iter().map(|p| grid.flat(grid.key(p))).collect();
        // Counting sort by cell: stable, so each bucket keeps index order.
        let mut starts = vec![0u32; dims.iter().product::<usize>() + 1];
        for &c in &cells {
            starts[c + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut next = starts.clone();
        let mut items = vec![(0u32, [0.0; 3]); points.len()];
        for (i, (&c, p)) in cells.iter().zip(points).enumerate() {
            items[next[c] as usize] = (i as u32, [p.x, p.y, p.z]);
            next[c] += 1;
        }
        // Each occupied cell marks its 27-cell neighbourhood once (cells hold several points).
        let mut occupied_near = vec![false; starts.len() - 1];
        let clamp = |v: i64, a: usize| v.clamp(0, dims[a] as i64 - 1);
        let [_, dy, dz] = dims.map(|d| d as i64);
        for (c, w) in starts.windows(2).enumerate() {
            if w[1] == w[0] {
                continue;
            }
            let c = c as i64;
            let k = [c / (dy * dz), c / dz % dy, c % dz];
            for x in clamp(k[0] - 1, 0)..=clamp(k[0] + 1, 0) {
                for y in clamp(k[1] - 1, 1)..=clamp(k[1] + 1, 1) {
                    for z in clamp(k[2] - 1, 2)..=clamp(k[2] + 1, 2) {
                        occupied_near[grid.flat([x, y, z])] = true;
                    }
                }
            }
        }
        grid.starts = starts;
        grid.items = items;
        grid.occupied_near = occupied_near;
        grid
    }

    /// Cell coordinates of `p` (may lie outside the grid).
    fn key(&self, p: &Point3<f64>) -> [i64; 3] {
        // Written out: `[0, 1, 2].map(..)` stayed a call per element in the hot queries.
        let axis = |a: usize| ((p[a] - self.origin[a]) / self.cell).floor() as i64;
        [axis(0), axis(1), axis(2)]
    }

    fn flat(&self, k: [i64; 3]) -> usize {
        let [x, y, z] = k.map(|v| v as usize);
        (x * self.dims[1] + y) * self.dims[2] + z
    }

    /// Index and squared distance of the point nearest to `p` within `max_distance` metres.
    pub fn nearest_within(&self, p: &Point3<f64>, max_distance: f64) -> Option<(usize, f64)> {
        let q = [p.x, p.y, p.z];
        let mut best: Option<(u32, f64)> = None;
        self.scan(p, max_distance, |i, r, bound| {
            let d2 = (r[0] - q[0]).powi(2) + (r[1] - q[1]).powi(2) + (r[2] - q[2]).powi(2);
            let better = match best {
                None => d2 <= bound,
                Some((j, b)) => d2 < b || (d2 == b && i < j),
            };
            if better {
                best = Some((i, d2));
                return d2;
            }
            bound
        });
        best.map(|(i, d2)| (i as usize, d2))
    }

    /// The `k` points nearest to `p`, `(index, squared distance)` nearest first (ties: the lower
    /// index); fewer when the cloud has fewer. Searches a ball of two thirds of a cell (two
    /// voxels on the clouds' three-voxel cells: about a dozen points of a surface, enough for
    /// a normal's ten, with half the candidates of a whole cell), doubled until it holds `k`
    /// points or covers the grid: every point outside the ball is farther than all inside, so
    /// the answer is exact.
    pub fn nearest_n(&self, p: &Point3<f64>, k: usize) -> Vec<(usize, f64)> {
        let q = [p.x, p.y, p.z];
        // A ball this large holds the whole grid, wherever `p` is (inside it or not).
        let covering = (0..3)
            .map(|a| {
                let (lo, hi) = (self.origin[a], self.origin[a] + self.dims[a] as f64 * self.cell);
                (q[a] - lo).abs().max((q[a] - hi).abs()).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        let mut radius = self.cell * 2.0 / 3.0;
        // One buffer for every attempt, sized for a first ball's few dozen points (growing it
        // push by push was a quarter of the normals' neighbour searches).
        let mut found: Vec<(usize, f64)> = Vec::with_capacity(64);
        loop {
            found.clear();
            let r2 = radius * radius;
            self.scan(p, radius, |i, r, bound| {
                let d2 = (r[0] - q[0]).powi(2) + (r[1] - q[1]).powi(2) + (r[2] - q[2]).powi(2);
                if d2 <= r2 {
                    found.push((i as usize, d2));
                }
                bound
            });
            if found.len() >= k || radius >= covering || covering.is_nan() {
                let order =
                    |a: &(usize, f64), b: &(usize, f64)| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0));
                // A total order: the k smallest are the same whichever way they are found.
                if found.len() > k && k > 0 {
                    found.select_nth_unstable_by(k - 1, order);
                }
                found.truncate(k);
                found.sort_unstable_by(order);
                return found;
            }
            radius *= 2.0;
        }
    }

    /// The ranges of [`Self::order`] positions of the cells that come within `radius` of `p`:
    /// a superset of the points within `radius`, in a fixed cell order (the query's own cell
    /// first), for a caller that keeps its own copy of the points in that order and measures
    /// (and so rounds) distances its own way.
    pub fn cells_near(&self, p: &Point3<f64>, radius: f64, mut visit: impl FnMut(Range<usize>)) {
        self.scan_cells(p, radius, |cell, bound| {
            visit(cell);
            bound
        });
    }

    /// The point index at each position of the grid's cell order.
    pub fn order(&self) -> impl ExactSizeIterator<Item = usize> + '_ {
        self.items.iter().map(|&(i, _)| i as usize)
    }

    /// Walks the points of the cells within `max_distance` of `p`, skipping cells farther than
    /// the current bound; `visit(index, point, bound)` returns the new bound (squared metres).
    fn scan(
        &self,
        p: &Point3<f64>,
        max_distance: f64,
        mut visit: impl FnMut(u32, &[f64; 3], f64) -> f64,
    ) {
        self.scan_cells(p, max_distance, |cell, mut bound| {
            for (i, r) in &self.items[cell] {
                bound = visit(*i, r, bound);
            }
            bound
        });
    }

    /// Walks the cells within `max_distance` of `p`, skipping those farther than the current
    /// bound; `visit(item range, bound)` returns the new bound (squared metres).
    fn scan_cells(
        &self,
        p: &Point3<f64>,
        max_distance: f64,
        mut visit: impl FnMut(Range<usize>, f64) -> f64,
    ) {
        let q = [p.x, p.y, p.z];
        let key = self.key(p);
        let reach = (max_distance / self.cell).ceil().max(1.0) as i64;
        let inside = (0..3).all(|a| (0..self.dims[a] as i64).contains(&key[a]));
        if reach == 1 && inside && !self.occupied_near[self.flat(key)] {
            return;
        }
        let bucket = |c: usize| self.starts[c] as usize..self.starts[c + 1] as usize;
        let mut bound = max_distance * max_distance;
        // The query's own cell first: its nearest point there usually bounds the search so
        // tightly that the neighbouring cells are skipped by their gap.
        let centre = inside.then(|| self.flat(key));
        if let Some(c) = centre {
            bound = visit(bucket(c), bound);
        }
        // Squared gap along axis `a` between `q` and cell row `k`.
        let gap = |a: usize, k: i64| {
            let start = self.origin[a] + k as f64 * self.cell;
            let end = self.origin[a] + (k + 1) as f64 * self.cell;
            let d = if q[a] < start {
                start - q[a]
            } else if q[a] > end {
                q[a] - end
            } else {
                0.0
            };
            d * d
        };
        let range = |a: usize| {
            let lo = key[a].saturating_sub(reach).max(0);
            let hi = key[a].saturating_add(reach).min(self.dims[a] as i64 - 1);
            lo..=hi
        };
        // Each axis's gaps once (the nested loops below would recompute the inner ones for
        // every outer cell); cells beyond the cached span (wide searches) compute theirs.
        const CACHED: usize = 8;
        let mut gaps = [[0.0; CACHED]; 3];
        for (a, cached) in gaps.iter_mut().enumerate() {
            for (g, k) in cached.iter_mut().zip(range(a)) {
                *g = gap(a, k);
            }
        }
        let gap_of = |a: usize, k: i64| {
            let offset = (k - *range(a).start()) as usize;
            if offset < CACHED { gaps[a][offset] } else { gap(a, k) }
        };
        for x in range(0) {
            let gx = gap_of(0, x);
            if gx > bound {
                continue;
            }
            for y in range(1) {
                let gxy = gx + gap_of(1, y);
                if gxy > bound {
                    continue;
                }
                for z in range(2) {
                    if gxy + gap_of(2, z) > bound {
                        continue;
                    }
                    let c = self.flat([x, y, z]);
                    if centre != Some(c) {
                        bound = visit(bucket(c), bound);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the lowest index among the nearest points within reach.
    fn brute(points: &[Point3<f64>], q: &Point3<f64>, r: f64) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, p) in points.iter().enumerate() {
            let d2 = (p - q).norm_squared();
            if d2 <= r * r && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((i, d2));
            }
        }
        best
    }

    #[test]
    fn answers_equal_a_brute_force_search() {
        // A deterministic scatter: a lattice with irrational offsets, plus duplicates for ties.
        let mut points: Vec<Point3<f64>> = (0..600)
            .map(|i| {
                let f = i as f64;
                Point3::new(
                    (f * 0.618_034).fract() * 3.0,
                    (f * 0.414_214).fract() * 2.0,
                    (f * 0.732_051).fract(),
                )
            })
            .collect();
        points.extend(points[..20].to_vec());
        let grid = Grid::new(&points, 0.15);
        for i in 0..500 {
            let f = i as f64;
            let q = Point3::new(
                (f * 0.3).sin() * 2.0 + 1.5,
                (f * 0.7).cos() * 1.5 + 1.0,
                (f * 0.11).fract() * 1.4 - 0.2,
            );
            for r in [0.05, 0.15, 0.4] {
                assert_eq!(grid.nearest_within(&q, r), brute(&points, &q, r), "{q} {r}");
            }
        }
    }

    #[test]
    fn k_nearest_equal_a_brute_force_sort() {
        let points: Vec<Point3<f64>> = (0..300)
            .map(|i| {
                let f = f64::from(i);
                Point3::new((f * 0.618_034).fract() * 2.0, (f * 0.414_214).fract(), 0.3)
            })
            .collect();
        let grid = Grid::new(&points, 0.05);
        for q in [Point3::new(0.3, 0.2, 0.3), Point3::new(5.0, -3.0, 1.0), points[7]] {
            let mut all: Vec<(usize, f64)> =
                points.iter().enumerate().map(|(i, p)| (i, (p - q).norm_squared())).collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            all.truncate(10);
            assert_eq!(grid.nearest_n(&q, 10), all, "{q}");
        }
        assert_eq!(grid.nearest_n(&points[0], 1000).len(), points.len());
    }

    #[test]
    fn visiting_covers_every_point_within_the_radius() {
        let points: Vec<Point3<f64>> = (0..400)
            .map(|i| {
                let f = f64::from(i);
                Point3::new((f * 0.618_034).fract(), (f * 0.414_214).fract(), (f * 0.1).fract())
            })
            .collect();
        let grid = Grid::new(&points, 0.1);
        let q = Point3::new(0.5, 0.5, 0.5);
        let order: Vec<usize> = grid.order().collect();
        let mut seen = Vec::new();
        grid.cells_near(&q, 0.25, |cell| seen.extend(&order[cell]));
        let within = (0..points.len()).filter(|&i| (points[i] - q).norm() <= 0.25);
        assert!(within.clone().count() > 10);
        assert!(within.into_iter().all(|i| seen.contains(&i)));
    }

    #[test]
    fn a_wide_cloud_gets_larger_cells_and_stays_exact() {
        let points = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1e4, 1e4, 1e3),
            Point3::new(0.1, 0.0, 0.0),
        ];
        let grid = Grid::new(&points, 0.15);
        assert!(grid.starts.len() <= MAX_CELLS + 1);
        let q = Point3::new(0.09, 0.0, 0.0);
        assert_eq!(grid.nearest_within(&q, 0.15), brute(&points, &q, 0.15));
        assert_eq!(grid.nearest_within(&q, 0.15).map(|n| n.0), Some(2));
        assert_eq!(grid.nearest_within(&Point3::new(5e3, 5e3, 5e2), 0.15), None);
        assert_eq!(Grid::new(&[], 0.1).nearest_within(&Point3::origin(), 1.0), None);
    }
}
