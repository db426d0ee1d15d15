//! The flips themselves, on the mesh's arrays shared by the workers of a
//! sub-pass. A worker owns a cell of a grid over the nodes and flips only
//! tets whose four corners lie in its cell ([`Owner::owns`]); as in the
//! Delaunay kernel's insertion, a tet it reads but does not own has a face
//! in its cell, so no other worker owns it or writes its words, and the
//! only words written outside the owned tets are one back-link a face of
//! the flip's outer faces. A flip that would need a tet it does not own,
//! or more slots than its arena holds, waits for the next sub-pass.

use super::super::predicates::orient3d;
use super::super::quality::radius_ratio;
use super::super::spatial::prefetch;
use super::super::{face_of, sorted3, NONE};
use super::{polygon_triangulations, MAX_RING};
use glam::DVec3;

/// The arrays of the flip state (raw pointers: the ownership rule keeps
/// the workers' accesses apart).
#[derive(Clone, Copy)]
pub(super) struct View {
    pub x: *const DVec3,
    pub tets: *mut [u32; 4],
    pub nbr: *mut [u32; 4],
    pub alive: *mut bool,
    pub ratio: *mut f64,
    /// When each slot's tet was made ([`Stamp`]; 0: before the flips).
    pub born: *mut u32,
    /// When each slot's tet last came to nothing ([`Stamp`]; 0: never).
    pub failed: *mut u32,
}

/// Times in the flips, for [`Flipper::visit`] to skip the tries that
/// failed before on tets that have not changed since: the sub-pass
/// (counted over all passes, from 1) in the top bits, then the visit
/// within the worker (saturating, which only skips less). A worker owns
/// every tet its failed visit read, so any later change to them is made
/// by that worker later in its sub-pass or in a later sub-pass: a later
/// time.
pub(super) struct Stamp;

impl Stamp {
    const VISIT_BITS: u32 = 26;

    /// The time of visit 0 of sub-pass `sub` (counted from 0).
    pub fn base(sub: u32) -> u32 {
        (sub + 1).min((1 << (32 - Self::VISIT_BITS)) - 1) << Self::VISIT_BITS
    }

    /// The time after `now` in the same sub-pass (`now` itself once the
    /// visit count is full).
    fn next(now: u32) -> u32 {
        let visit = (1 << Self::VISIT_BITS) - 1;
        if now & visit == visit {
            now
        } else {
            now + 1
        }
    }
}

// SAFETY: dereferenced only under the ownership rule of the module doc.
unsafe impl Send for View {}
unsafe impl Sync for View {}

/// Which tets a worker may flip.
#[derive(Clone, Copy)]
pub(super) enum Owner<'a> {
    /// Every tet (the sequential sub-pass).
    All,
    /// Tets with all four corners in grid cell `id` (`cell[v]`: node v's).
    Cell { cell: &'a [u32], id: u32 },
}

impl Owner<'_> {
    pub fn owns(&self, t: [u32; 4]) -> bool {
        match self {
            Owner::All => true,
            Owner::Cell { cell, id } => t.iter().all(|&v| cell[v as usize] == *id),
        }
    }
}

/// Triangles `i < j < k` of a ring's corners (`k < MAX_RING`): C(7, 3).
const RING_TRIANGLES: usize = MAX_RING * (MAX_RING - 1) * (MAX_RING - 2) / 6;

/// The place of triangle `i < j < k` among [`RING_TRIANGLES`]: those with
/// a smaller largest corner first (the combinatorial number system).
fn triangle_index(i: usize, j: usize, k: usize) -> usize {
    debug_assert!(i < j && j < k && k < MAX_RING);
    k * (k - 1) * (k - 2) / 6 + j * (j - 1) / 2 + i
}

/// The flips done, by kind.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Counts {
    pub n23: usize,
    pub n32: usize,
    pub n44: usize,
    pub removals: usize,
}

/// What a try came to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Try {
    Flipped,
    No,
    /// It needs a tet the worker does not own, or more slots.
    Wait,
}

/// An outer face of a flip's cavity: its sorted corners and the tet
/// outside it, with the slot of that tet that points into the cavity.
struct OuterFace {
    key: [u32; 3],
    outside: u32,
    slot: u8,
}

/// The closed ring of tets around an edge and the vertices opposite the
/// edge, in ring order.
struct Ring {
    tets: [u32; MAX_RING],
    verts: [u32; MAX_RING],
    len: usize,
}

/// One worker: its owner rule, its arena of new slots, its counts.
pub(super) struct Flipper<'a> {
    v: View,
    owner: Owner<'a>,
    next: u32,
    end: u32,
    pub counts: Counts,
    /// The time of the visit under way ([`Stamp`]).
    now: u32,
    outer: Vec<OuterFace>,
    open: Vec<([u32; 3], u32, usize)>,
}

impl<'a> Flipper<'a> {
    /// A worker with the fresh slots `arena`, in the sub-pass starting
    /// at time `base` ([`Stamp::base`]).
    pub fn new(v: View, owner: Owner<'a>, arena: std::ops::Range<u32>, base: u32) -> Self {
        Self { v, owner, next: arena.start, end: arena.end, counts: Counts::default(), now: base, outer: Vec::new(), open: Vec::new() }
    }

    fn x(&self, i: u32) -> DVec3 {
        // SAFETY: node positions are never written.
        unsafe { *self.v.x.add(i as usize) }
    }
    fn tet(&self, t: u32) -> [u32; 4] {
        // SAFETY: a live tet's corners change only by its owner.
        unsafe { *self.v.tets.add(t as usize) }
    }
    fn nbr(&self, t: u32, k: usize) -> u32 {
        // SAFETY: read for owned tets and the outer tets of a flip, whose
        // words only this worker writes.
        unsafe { *(self.v.nbr as *const u32).add(4 * t as usize + k) }
    }
    fn set_nbr(&self, t: u32, k: usize, w: u32) {
        // SAFETY: one word of an owned, new or outer tet (module doc).
        unsafe { *(self.v.nbr as *mut u32).add(4 * t as usize + k) = w }
    }
    fn alive(&self, t: u32) -> bool {
        // SAFETY: read for owned tets only.
        unsafe { *self.v.alive.add(t as usize) }
    }
    fn ratio(&self, t: u32) -> f64 {
        // SAFETY: read for owned tets only.
        unsafe { *self.v.ratio.add(t as usize) }
    }
    fn born(&self, t: u32) -> u32 {
        // SAFETY: read for owned tets only.
        unsafe { *self.v.born.add(t as usize) }
    }
    fn failed(&self, t: u32) -> u32 {
        // SAFETY: read for owned tets only.
        unsafe { *self.v.failed.add(t as usize) }
    }

    /// Asks the cache for the rows of tet `t` of this worker's job, a few
    /// visits ahead: the job's order (worst first) jumps about the arrays.
    pub fn prefetch_rows(&self, t: u32) {
        let t = t as usize;
        prefetch(self.v.tets.wrapping_add(t));
        prefetch(self.v.nbr.wrapping_add(t));
        prefetch(self.v.ratio.wrapping_add(t));
        prefetch(self.v.born.wrapping_add(t));
        prefetch(self.v.failed.wrapping_add(t));
    }

    /// Asks the cache for the rows of `t`'s neighbours, read from `t`'s
    /// rows (asked for earlier). Reads `t`'s own rows, which only this
    /// worker writes (a job's tet has its four corners in the worker's
    /// cell, a neighbour three: no other worker writes either).
    pub fn prefetch_neighbours(&self, t: u32) {
        for k in 0..4 {
            let u = self.nbr(t, k);
            if u != NONE {
                self.prefetch_rows(u);
            }
        }
    }

    /// Asks the cache for what the rings around `t`'s edges read next: its
    /// corners' positions and its neighbours' neighbours' rows (read from
    /// the neighbours' rows, asked for earlier: they have three corners in
    /// the worker's cell, so no other worker writes them).
    pub fn prefetch_around(&self, t: u32) {
        for v in self.tet(t) {
            prefetch(self.v.x.wrapping_add(v as usize));
        }
        for k in 0..4 {
            let u = self.nbr(t, k);
            if u != NONE {
                for j in 0..4 {
                    let w = self.nbr(u, j);
                    if w != NONE && w != t {
                        prefetch(self.v.tets.wrapping_add(w as usize));
                        prefetch(self.v.nbr.wrapping_add(w as usize));
                    }
                }
            }
        }
    }

    /// Whether every tet of `ids` is as it was when the owned tet `t`'s
    /// last visit came to nothing: then a try on them fails again.
    fn unchanged(&self, t: u32, ids: &[u32]) -> bool {
        let f = self.failed(t);
        f != 0 && ids.iter().all(|&u| self.born(u) < f)
    }

    fn ratio_of(&self, t: [u32; 4]) -> f64 {
        radius_ratio(t.map(|i| self.x(i)))
    }

    fn positive(&self, t: [u32; 4]) -> bool {
        let p = t.map(|i| self.x(i));
        orient3d(p[0], p[1], p[2], p[3]) > 0
    }

    /// The other tet on face `f` of the owned tet `t`.
    fn across(&self, t: u32, f: [u32; 3]) -> Option<u32> {
        let tet = self.tet(t);
        let k = (0..4).find(|&k| !f.contains(&tet[k]))?;
        let o = self.nbr(t, k);
        (o != NONE).then_some(o)
    }

    fn worst(&self, ids: &[u32]) -> f64 {
        ids.iter().map(|&i| self.ratio(i)).fold(0.0, f64::max)
    }

    /// The ratios of the new tets `ts` when every one is positive and
    /// better than `limit` (else None: the flip is refused either way).
    /// Orientation first, the cheaper test.
    fn ratios_new<const N: usize>(&self, ts: &[[u32; 4]; N], limit: f64) -> Option<[f64; N]> {
        if !ts.iter().all(|t| self.positive(*t)) {
            return None;
        }
        let mut r = [0.0; N];
        for (t, r) in ts.iter().zip(&mut r) {
            *r = self.ratio_of(*t);
            if *r >= limit {
                return None;
            }
        }
        Some(r)
    }

    /// Tries the flips on tet `t`: a 2-3 on each face, then edge removal on
    /// each edge; the first that raises the worst quality is made.
    pub fn visit(&mut self, t: u32) -> Try {
        let tet = self.tet(t);
        if !self.owner.owns(tet) {
            return Try::Wait;
        }
        if !self.alive(t) {
            return Try::No;
        }
        self.now = Stamp::next(self.now);
        for k in 0..4 {
            match self.try_23(t, k) {
                Try::No => {}
                done => return done,
            }
        }
        for i in 0..4 {
            for j in i + 1..4 {
                match self.try_edge(t, tet[i], tet[j]) {
                    Try::No => {}
                    done => return done,
                }
            }
        }
        // SAFETY: t is owned.
        unsafe { *self.v.failed.add(t as usize) = self.now };
        Try::No
    }

    /// Replaces the owned cavity `old` by `new` (the same region with the
    /// same outer faces) in fresh slots, and links the new tets to each
    /// other and to the tets outside. `ratios`: the new tets' radius
    /// ratios, computed when the flip was judged.
    fn replace(&mut self, old: &[u32], new: &[[u32; 4]], ratios: &[f64]) {
        self.outer.clear();
        for &o in old {
            let tet = self.tet(o);
            for k in 0..4 {
                let n = self.nbr(o, k);
                if old.contains(&n) {
                    continue;
                }
                let slot = if n == NONE { 0 } else { (0..4).position(|j| self.nbr(n, j) == o).expect("symmetric adjacency") as u8 };
                self.outer.push(OuterFace { key: sorted3(face_of(tet, k)), outside: n, slot });
            }
            // SAFETY: o is owned.
            unsafe { *self.v.alive.add(o as usize) = false };
        }
        self.open.clear();
        for (&t, &ratio) in new.iter().zip(ratios) {
            let id = self.next;
            self.next += 1;
            // SAFETY: id is a slot of this worker's arena.
            unsafe {
                *self.v.tets.add(id as usize) = t;
                *self.v.nbr.add(id as usize) = [NONE; 4];
                *self.v.alive.add(id as usize) = true;
                *self.v.ratio.add(id as usize) = ratio;
                *self.v.born.add(id as usize) = self.now;
                *self.v.failed.add(id as usize) = 0;
            }
            for k in 0..4 {
                let key = sorted3(face_of(t, k));
                if let Some(i) = self.open.iter().position(|f| f.0 == key) {
                    let (_, u, j) = self.open.swap_remove(i);
                    self.set_nbr(id, k, u);
                    self.set_nbr(u, j, id);
                } else if let Some(f) = self.outer.iter().find(|f| f.key == key) {
                    self.set_nbr(id, k, f.outside);
                    if f.outside != NONE {
                        self.set_nbr(f.outside, f.slot as usize, id);
                    }
                } else {
                    self.open.push((key, id, k));
                }
            }
        }
        debug_assert!(self.open.is_empty(), "a flip left unpaired faces: {:?}", self.open);
    }

    fn room(&self, n: usize) -> bool {
        (self.end - self.next) as usize >= n
    }

    /// 2-3 flip on face `k` of the owned tet `t`.
    fn try_23(&mut self, t: u32, k: usize) -> Try {
        let tet = self.tet(t);
        let f = face_of(tet, k); // outward from t
        let Some(u) = self.across(t, f) else { return Try::No };
        let ut = self.tet(u);
        if !self.owner.owns(ut) {
            return Try::Wait;
        }
        if self.unchanged(t, &[u]) {
            return Try::No;
        }
        let d = tet[k];
        let e = *ut.iter().find(|v| !f.contains(v)).unwrap_or(&d);
        let [a, b, c] = f;
        // t = (f seen from outside, apex d inside): the new tets share edge
        // d-e; each keeps one edge of f.
        let new = [[a, b, e, d], [b, c, e, d], [c, a, e, d]];
        let before = self.worst(&[t, u]);
        match self.ratios_new(&new, before - 1e-12) {
            Some(ratios) => {
                if !self.room(new.len()) {
                    return Try::Wait;
                }
                self.replace(&[t, u], &new, &ratios);
                self.counts.n23 += 1;
                Try::Flipped
            }
            _ => Try::No,
        }
    }

    /// The closed ring of owned tets around edge (a, b) starting at tet
    /// `t`, with the ring vertices in order; `Ok(None)` when the ring is
    /// open (boundary) or longer than [`MAX_RING`], `Err` when it holds a
    /// tet the worker does not own.
    fn ring(&self, t: u32, a: u32, b: u32) -> Result<Option<Ring>, Try> {
        let mut r = Ring { tets: [0; MAX_RING], verts: [0; MAX_RING], len: 0 };
        let tet = self.tet(t);
        let mut others = tet.iter().copied().filter(|&v| v != a && v != b);
        let (Some(c0), Some(mut c)) = (others.next(), others.next()) else { return Ok(None) };
        r.tets[0] = t;
        r.verts[0] = c0;
        r.len = 1;
        let mut cur = t;
        loop {
            let Some(next) = self.across(cur, [a, b, c]) else { return Ok(None) };
            if next == t {
                break;
            }
            if r.len == MAX_RING {
                return Ok(None);
            }
            let nt = self.tet(next);
            if !self.owner.owns(nt) {
                return Err(Try::Wait);
            }
            r.verts[r.len] = c;
            let Some(&nc) = nt.iter().find(|&&v| v != a && v != b && v != c) else { return Ok(None) };
            r.tets[r.len] = next;
            r.len += 1;
            cur = next;
            c = nc;
            if c == c0 {
                break;
            }
        }
        Ok(Some(r))
    }

    /// Edge removal on edge (a, b) of the owned tet `t` (3-2 for a ring of
    /// three tets, 4-4 for four, up to [`MAX_RING`]): the ring polygon
    /// around the edge is re-triangulated (every triangulation tried) and
    /// each triangle coned to a and to b. With the ring oriented by sigma =
    /// sign orient3d(a, b, v0, v1), a valid re-triangulation has every new
    /// tet positive in the labelling below.
    fn try_edge(&mut self, t: u32, a: u32, b: u32) -> Try {
        let r = match self.ring(t, a, b) {
            Ok(Some(r)) => r,
            Ok(None) => return Try::No,
            Err(w) => return w,
        };
        let (ring, verts) = (&r.tets[..r.len], &r.verts[..r.len]);
        if self.unchanged(t, ring) {
            return Try::No;
        }
        let sigma = orient3d(self.x(a), self.x(b), self.x(verts[0]), self.x(verts[1]));
        if sigma == 0 {
            return Try::No;
        }
        let cone = |tri: [u32; 3]| -> [[u32; 4]; 2] {
            let [i, j, k] = tri;
            if sigma > 0 {
                [[i, j, k, b], [j, i, k, a]]
            } else {
                [[i, j, k, a], [j, i, k, b]]
            }
        };
        let before = self.worst(ring);
        // Each triangle of the ring appears in many triangulations: score
        // its two cone tets once (None: not valid, or not better than now).
        // (NaN: not scored yet; infinity: not usable.)
        let n = verts.len();
        let mut memo = [[f64::NAN; 2]; RING_TRIANGLES];
        let mut score = |i: usize, j: usize, k: usize| -> Option<f64> {
            let m = &mut memo[triangle_index(i, j, k)];
            if m[0].is_nan() {
                // No check that the triangle is not a face elsewhere: the
                // new tets have the ring's outer faces, so when all are
                // positive they tile the ring's region exactly once
                // (winding number), and no tet outside can share a face
                // inside it.
                let tri = [verts[i], verts[j], verts[k]];
                *m = self.ratios_new(&cone(tri), before - 1e-12).unwrap_or([f64::INFINITY; 2]);
            }
            let w = m[0].max(m[1]);
            (w < f64::INFINITY).then_some(w)
        };
        // Every triangulation holds, on each side of the polygon, one
        // triangle with that side: a side with no usable triangle leaves
        // none (a pure pruning: the choice below is unchanged).
        for a in 0..n {
            let b = (a + 1) % n;
            let (lo, hi) = (a.min(b), a.max(b));
            let usable = (0..n).filter(|&k| k != lo && k != hi).any(|k| {
                let mut t = [lo, hi, k];
                t.sort_unstable();
                score(t[0], t[1], t[2]).is_some()
            });
            if !usable {
                return Try::No;
            }
        }
        let mut best: Option<(f64, &[[usize; 3]])> = None;
        for tris in polygon_triangulations(n).iter() {
            let mut worst: f64 = 0.0;
            let mut ok = true;
            for &[i, j, k] in tris {
                match score(i, j, k) {
                    Some(w) => worst = worst.max(w),
                    None => {
                        ok = false;
                        break;
                    }
                }
            }
            if ok && best.is_none_or(|(bw, _)| worst < bw) {
                best = Some((worst, tris));
            }
        }
        let Some((_, tris)) = best else { return Try::No };
        let new: Vec<[u32; 4]> = tris.iter().flat_map(|&[i, j, k]| cone([verts[i], verts[j], verts[k]])).collect();
        if !self.room(new.len()) {
            return Try::Wait;
        }
        let ratios: Vec<f64> = tris.iter().flat_map(|&[i, j, k]| memo[triangle_index(i, j, k)]).collect();
        let ring = ring.to_vec();
        self.replace(&ring, &new, &ratios);
        match new.len() {
            2 => self.counts.n32 += 1,
            4 => self.counts.n44 += 1,
            _ => self.counts.removals += 1,
        }
        Try::Flipped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_triangles_have_distinct_places() {
        let mut seen = [false; RING_TRIANGLES];
        for k in 2..MAX_RING {
            for j in 1..k {
                for i in 0..j {
                    let at = triangle_index(i, j, k);
                    assert!(!seen[at], "{i} {j} {k}");
                    seen[at] = true;
                }
            }
        }
        assert!(seen.iter().all(|s| *s));
    }
}
