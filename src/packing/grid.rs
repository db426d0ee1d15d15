//! Uniform-grid neighbour search (counting sort of cells into buckets), the
//! same structure the GPU path builds with a prefix scan.
//!
//! Buckets are cubes of side `h` (at least the interaction reach), so all
//! neighbours of a point lie in its 27 surrounding buckets. Within a bucket,
//! cells keep ascending index order (a stable counting sort), so every
//! gather visits candidates in a reproducible order.

use glam::DVec3;

/// Cells bucketed on a regular grid.
#[derive(Clone, Debug, Default)]
pub struct UniformGrid {
    origin: DVec3,
    h: f64,
    dims: [i64; 3],
    /// `start[b]..start[b + 1]` indexes `items` for bucket `b`.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl UniformGrid {
    /// Buckets `points` into cubes of side `h`, or larger where `h` would
    /// give more than eight buckets a point over the points' box (a small
    /// `h` over a sparse box would allocate mostly empty buckets). Larger
    /// buckets keep every guarantee: the 27 around a point still hold all
    /// points within `h` of it.
    pub fn build(points: &[DVec3], h: f64) -> Self {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in points {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if lo.x > hi.x {
            return Self::default();
        }
        let ext = hi - lo;
        let floor = (ext.x * ext.y * ext.z / (8.0 * points.len() as f64)).cbrt();
        let h = h.max(floor).max(1e-12);
        let dims = [((hi.x - lo.x) / h).floor() as i64 + 1, ((hi.y - lo.y) / h).floor() as i64 + 1, ((hi.z - lo.z) / h).floor() as i64 + 1];
        let nb = (dims[0] * dims[1] * dims[2]) as usize;
        let mut grid = UniformGrid { origin: lo, h, dims, start: vec![0; nb + 1], items: Vec::new() };
        let mut keys = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            let b = grid.bucket_of(*p);
            keys.push((b, i as u32));
            grid.start[b + 1] += 1;
        }
        for b in 0..nb {
            grid.start[b + 1] += grid.start[b];
        }
        let mut fill = grid.start.clone();
        grid.items = vec![0; keys.len()];
        for (b, i) in keys {
            grid.items[fill[b] as usize] = i;
            fill[b] += 1;
        }
        grid
    }

    fn coord(&self, p: DVec3) -> [i64; 3] {
        let c = ((p - self.origin) / self.h).floor();
        [(c.x as i64).clamp(0, self.dims[0] - 1), (c.y as i64).clamp(0, self.dims[1] - 1), (c.z as i64).clamp(0, self.dims[2] - 1)]
    }

    fn bucket_of(&self, p: DVec3) -> usize {
        let c = self.coord(p);
        (c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])) as usize
    }

    /// Calls `visit(j)` for every bucketed cell in the 27 buckets around `p`
    /// (a superset of the cells within `h` of `p`), in a fixed order.
    pub fn for_each_candidate(&self, p: DVec3, mut visit: impl FnMut(u32)) {
        if self.items.is_empty() {
            return;
        }
        let c = ((p - self.origin) / self.h).floor();
        let c = [c.x as i64, c.y as i64, c.z as i64];
        for z in (c[2] - 1).max(0)..=(c[2] + 1).min(self.dims[2] - 1) {
            for y in (c[1] - 1).max(0)..=(c[1] + 1).min(self.dims[1] - 1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let x0 = (c[0] - 1).max(0);
                let x1 = (c[0] + 1).min(self.dims[0] - 1);
                if x0 > x1 {
                    continue;
                }
                let (b0, b1) = ((row + x0) as usize, (row + x1) as usize);
                for &j in &self.items[self.start[b0] as usize..self.start[b1 + 1] as usize] {
                    visit(j);
                }
            }
        }
    }

    /// Number of buckets.
    pub fn bucket_count(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// The cells of bucket `b`, ascending.
    pub fn bucket(&self, b: usize) -> &[u32] {
        &self.items[self.start[b] as usize..self.start[b + 1] as usize]
    }

    /// Appends to `out` the cells of the (up to) 27 buckets around bucket
    /// `b`, itself included: every cell within `h` of a point of bucket `b`.
    pub fn around_bucket(&self, b: usize, out: &mut Vec<u32>) {
        let (nx, ny) = (self.dims[0] as usize, self.dims[1] as usize);
        let c = [(b % nx) as i64, ((b / nx) % ny) as i64, (b / (nx * ny)) as i64];
        for z in (c[2] - 1).max(0)..=(c[2] + 1).min(self.dims[2] - 1) {
            for y in (c[1] - 1).max(0)..=(c[1] + 1).min(self.dims[1] - 1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (b0, b1) = ((row + (c[0] - 1).max(0)) as usize, (row + (c[0] + 1).min(self.dims[0] - 1)) as usize);
                out.extend_from_slice(&self.items[self.start[b0] as usize..self.start[b1 + 1] as usize]);
            }
        }
    }

    /// Calls `visit(j)` for every bucketed cell in the buckets that meet
    /// the cube of half-side `r` around `p` (a superset of the cells within
    /// `r` of `p`), in a fixed order. With buckets of half the reach this
    /// visits about 0.58 of the candidates of [`Self::for_each_candidate`]
    /// at that reach (125 buckets of side r / 2 against 27 of side r).
    pub fn for_each_candidate_within(&self, p: DVec3, r: f64, mut visit: impl FnMut(u32)) {
        if self.items.is_empty() {
            return;
        }
        let lo = ((p - DVec3::splat(r) - self.origin) / self.h).floor();
        let hi = ((p + DVec3::splat(r) - self.origin) / self.h).floor();
        let clamp = |v: f64, k: usize| (v.max(-1.0) as i64).clamp(0, self.dims[k] - 1);
        let (x0, y0, z0) = (clamp(lo.x, 0), clamp(lo.y, 1), clamp(lo.z, 2));
        let (x1, y1, z1) = (clamp(hi.x, 0), clamp(hi.y, 1), clamp(hi.z, 2));
        if hi.x < 0.0
            || hi.y < 0.0
            || hi.z < 0.0
            || lo.x >= self.dims[0] as f64
            || lo.y >= self.dims[1] as f64
            || lo.z >= self.dims[2] as f64
        {
            return;
        }
        for z in z0..=z1 {
            for y in y0..=y1 {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (b0, b1) = ((row + x0) as usize, (row + x1) as usize);
                for &j in &self.items[self.start[b0] as usize..self.start[b1 + 1] as usize] {
                    visit(j);
                }
            }
        }
    }
}

/// Seeded numbers in [0, 1) for the tests' point sets: a 64-bit linear
/// congruential generator (Knuth's MMIX constants), top 53 bits.
#[cfg(test)]
pub(super) fn unit_random(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_cover_all_neighbours() {
        let mut rnd = unit_random(3);
        let pts: Vec<DVec3> = (0..3000).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 10.0 - 5.0).collect();
        let h = 0.9;
        let grid = UniformGrid::build(&pts, h);
        for p in pts.iter().step_by(7) {
            let mut got = Vec::new();
            grid.for_each_candidate(*p, |j| got.push(j));
            let within: Vec<u32> = (0..pts.len() as u32).filter(|&j| pts[j as usize].distance(*p) < h).collect();
            for j in within {
                assert!(got.contains(&j));
            }
            let mut sorted = got.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), got.len(), "no duplicates");
        }
        // The cube walk at a radius over a finer grid finds the same.
        let fine = UniformGrid::build(&pts, 0.5 * h);
        for p in pts.iter().step_by(5).chain([DVec3::splat(-5.4), DVec3::splat(5.3)].iter()) {
            let mut got = Vec::new();
            fine.for_each_candidate_within(*p, h, |j| got.push(j));
            for j in (0..pts.len() as u32).filter(|&j| pts[j as usize].distance(*p) < h) {
                assert!(got.contains(&j));
            }
        }
        let mut far = 0;
        fine.for_each_candidate_within(DVec3::splat(100.0), h, |_| far += 1);
        assert_eq!(far, 0);
        // Points outside the bucketed box see the border buckets only.
        let mut n = 0;
        grid.for_each_candidate(DVec3::splat(100.0), |_| n += 1);
        assert_eq!(n, 0);
    }
}
