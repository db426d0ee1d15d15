//! One Bowyer-Watson insertion into the shared mesh: a visibility walk to
//! the tet holding the node, the cavity of tets whose circumsphere holds it
//! (the front's perturbed [`insphere`]), and the cone of the cavity's rim to
//! the node.
//!
//! Workers of a parallel pass insert at once into one mesh (HXT's scheme,
//! Marot, Pellerin and Remacle 2019). Each worker owns a range of node ids
//! (the ids are in Morton order, so a range is a region of space), and
//! touches a tet only when every finite corner of it is in its range
//! ([`Range::owns`]). Two workers can then never write the same word:
//! - a tet a worker may read but not own shares a face with a tet it owns,
//!   so it has that face's finite corners in the worker's range, and no
//!   other worker owns it either (its corners, never changed while it lives,
//!   are all that is read of it);
//! - the only words written outside the owned tets are the back-links of
//!   the rim's outer tets, one word a face, each face being reached from the
//!   one owned tet on its inner side.
//!
//! An insertion that would need a tet it does not own, or a slot when none
//! is left, is postponed (nothing written but marks on owned tets) and done
//! in a later pass with moved ranges or in the sequential tail.

use super::super::predicates::{insphere, orient3d, Ranked};
use super::super::spatial::prefetch;
use super::super::{face_of, NONE};
use super::Fallback;
use glam::DVec3;
use std::sync::atomic::{AtomicU32, Ordering};

/// The mark of a free slot.
pub(super) const DEAD: u32 = u32::MAX;

/// Fresh slots a worker takes at a time from the shared top.
const BLOCK: u32 = 256;

/// The mesh's arrays, shared by the workers of a pass (raw pointers: the
/// ownership rule above keeps their accesses apart).
#[derive(Clone, Copy)]
pub(super) struct View {
    pub x: *const DVec3,
    /// Each node's id in the caller's numbering: the tie-break's rank.
    pub rank: *const u32,
    pub tets: *mut [u32; 4],
    /// The tet and face across each face: `4 * tet + face`, [`NONE`] on the
    /// hull of the far vertices.
    pub nb: *mut [u32; 4],
    /// `2 i + 2`: in node i's cavity; `2 i + 3`: tested outside it; 0: live;
    /// [`DEAD`]: free.
    pub mark: *mut u32,
    /// A live tet on each inserted node ([`NONE`]: not inserted yet),
    /// written for every corner of every new tet.
    pub vtet: *mut u32,
    /// Slots allocated.
    pub cap: u32,
}

// SAFETY: the pointers are only dereferenced under the ownership rule of
// the module doc, which keeps every written word to one worker.
unsafe impl Send for View {}
unsafe impl Sync for View {}

impl View {
    fn x(&self, v: u32) -> DVec3 {
        // SAFETY: v is a node or far vertex of the mesh (x holds all).
        unsafe { *self.x.add(v as usize) }
    }
    fn ranked(&self, v: u32) -> Ranked<DVec3> {
        // SAFETY: as `x`.
        Ranked { p: self.x(v), id: unsafe { *self.rank.add(v as usize) } }
    }
    fn tet(&self, t: u32) -> [u32; 4] {
        debug_assert!(t < self.cap);
        // SAFETY: t < cap; a live tet's corners change only by its owner.
        unsafe { *self.tets.add(t as usize) }
    }
    fn nb(&self, t: u32, k: usize) -> u32 {
        // SAFETY: t < cap, k < 4; read only for owned tets.
        unsafe { *(self.nb as *const u32).add(4 * t as usize + k) }
    }
    fn set_nb(&self, t: u32, k: usize, w: u32) {
        // SAFETY: one word, written only by the worker owning t or the one
        // owning the tet across face k (module doc).
        unsafe { *(self.nb as *mut u32).add(4 * t as usize + k) = w }
    }
    fn mark(&self, t: u32) -> u32 {
        // SAFETY: t < cap; marks are written only on owned tets.
        unsafe { *self.mark.add(t as usize) }
    }
    fn set_mark(&self, t: u32, m: u32) {
        // SAFETY: as `mark`.
        unsafe { *self.mark.add(t as usize) = m }
    }
    fn vtet(&self, v: u32) -> u32 {
        // SAFETY: read for nodes of the worker's range only.
        unsafe { *self.vtet.add(v as usize) }
    }
    fn set_vtet(&self, v: u32, t: u32) {
        // SAFETY: written for the corners of the worker's new tets, which
        // are in its range (far vertices have no entry).
        unsafe { *self.vtet.add(v as usize) = t }
    }
    /// Asks the cache for tet `t`'s corners, neighbours and mark.
    fn prefetch_tet(&self, t: u32) {
        let t = t as usize;
        prefetch(self.tets.wrapping_add(t));
        prefetch(self.nb.wrapping_add(t));
        prefetch(self.mark.wrapping_add(t));
    }
    fn set_tet(&self, t: u32, c: [u32; 4], w3: u32) {
        // SAFETY: t is a slot this worker holds (reused cavity tet, its
        // free list or its fresh block).
        unsafe {
            *self.tets.add(t as usize) = c;
            *self.nb.add(t as usize) = [NONE, NONE, NONE, w3];
            *self.mark.add(t as usize) = 0;
        }
    }
}

/// The nodes a worker owns: those whose key is in `lo..hi` (the key is the
/// node's id, its Morton rank, or its rank on a shifted Morton curve:
/// `key`), and the far vertices (ids from `n`), which belong to whoever
/// owns a tet's finite corners.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Range<'a> {
    pub lo: u32,
    pub hi: u32,
    pub n: u32,
    pub key: Option<&'a [u32]>,
}

impl Range<'_> {
    /// Every node.
    pub fn all(n: u32) -> Self {
        Range { lo: 0, hi: n, n, key: None }
    }
    fn owns_vertex(&self, v: u32) -> bool {
        if v >= self.n {
            return true;
        }
        let k = match self.key {
            Some(key) => key[v as usize],
            None => v,
        };
        self.lo <= k && k < self.hi
    }
    pub fn owns(&self, tet: [u32; 4]) -> bool {
        tet.iter().all(|&v| self.owns_vertex(v))
    }
    fn everything(&self) -> bool {
        self.lo == 0 && self.hi >= self.n
    }
}

/// What became of one insertion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Outcome {
    Inserted,
    /// It needs a tet the worker does not own: a later pass.
    Postponed,
    /// No slot left: grow the arrays, then again.
    Full,
}

/// A rim face of a cavity: the cavity tet and its corner opposite the face.
#[derive(Clone, Copy)]
struct Rim {
    tet: u32,
    k: usize,
}

/// A new tet of an insertion: its slot, corners, and the tet and face
/// across its rim face.
#[derive(Clone, Copy)]
struct Made {
    slot: u32,
    tet: [u32; 4],
    out: u32,
}

/// One worker's state, kept from insertion to insertion (no allocation a
/// node) and from pass to pass (its free slots).
pub(super) struct Worker {
    /// Where its last insertion ended: a tet it owns, where the next walk
    /// starts.
    pub last: u32,
    turn: usize,
    cavity: Vec<u32>,
    rim: Vec<Rim>,
    made: Vec<Made>,
    edges: EdgeTable,
    free: Vec<u32>,
    /// Fresh slots `block.0..block.1` taken from the shared top.
    block: (u32, u32),
}

impl Worker {
    pub fn new() -> Self {
        Self {
            last: 0,
            turn: 0,
            cavity: Vec::new(),
            rim: Vec::new(),
            made: Vec::new(),
            edges: EdgeTable::default(),
            free: Vec::new(),
            block: (0, 0),
        }
    }

    /// Forgets its fresh block (the arrays grew: the top moved).
    pub fn drop_block(&mut self) {
        self.block = (0, 0);
    }

    /// Inserts node `i` (which `range` owns) starting the walk at
    /// `self.last`.
    pub fn insert(&mut self, v: &View, range: Range<'_>, top: &AtomicU32, i: u32) -> Result<Outcome, Fallback> {
        let p = v.x(i);
        let located = match self.locate(v, range, p) {
            Some(t) => Some(t),
            // The walk from the last insertion left the range (it is no
            // convex region): again from a tet on the nearest inserted node
            // by Morton id, which lies close by.
            None => self.near_start(v, range, i).and_then(|s| {
                self.last = s;
                self.locate(v, range, p)
            }),
        };
        let Some(start) = located else { return Ok(Outcome::Postponed) };
        let st = v.tet(start);
        if st.iter().any(|&c| v.x(c) == p) {
            return Err(Fallback::Duplicate { node: v.ranked(i).id });
        }
        let e = v.ranked(i);
        let (inm, outm) = (2 * i + 2, 2 * i + 3);
        self.cavity.clear();
        self.rim.clear();
        self.cavity.push(start);
        v.set_mark(start, inm);
        let mut at = 0;
        while at < self.cavity.len() {
            let t = self.cavity[at];
            at += 1;
            // The four neighbours' rows at once, before the first is read.
            for k in 0..4 {
                let o = v.nb(t, k);
                if o != NONE {
                    v.prefetch_tet(o >> 2);
                }
            }
            for k in 0..4 {
                let w = v.nb(t, k);
                if w == NONE {
                    self.rim.push(Rim { tet: t, k });
                    continue;
                }
                let o = w >> 2;
                let ot = v.tet(o);
                let owned = range.owns(ot);
                if owned {
                    let m = v.mark(o);
                    if m == inm {
                        continue;
                    }
                    if m == outm {
                        self.rim.push(Rim { tet: t, k });
                        continue;
                    }
                }
                if insphere(ot.map(|c| v.ranked(c)), e) > 0 {
                    if !owned {
                        self.unmark(v);
                        return Ok(Outcome::Postponed);
                    }
                    v.set_mark(o, inm);
                    self.cavity.push(o);
                } else {
                    if owned {
                        v.set_mark(o, outm);
                    }
                    self.rim.push(Rim { tet: t, k });
                }
            }
        }
        // Every rim face must see the node on its inner side.
        for r in &self.rim {
            let f = face_of(v.tet(r.tet), r.k).map(|c| v.x(c));
            if orient3d(f[0], f[1], f[2], p) <= 0 {
                return Err(Fallback::NotStarShaped { node: e.id });
            }
        }
        // Slots: the cavity's, then the worker's free ones, then fresh.
        let need = self.rim.len();
        let reusable = self.cavity.len().min(need);
        while reusable + self.free.len() + ((self.block.1 - self.block.0) as usize) < need {
            self.free.extend(self.block.0..self.block.1);
            let a = top.fetch_add(BLOCK, Ordering::Relaxed);
            if a.saturating_add(BLOCK) > v.cap {
                self.block = (0, 0);
                self.unmark(v);
                return Ok(Outcome::Full);
            }
            self.block = (a, a + BLOCK);
        }
        self.made.clear();
        let mut reuse = 0;
        for r in &self.rim {
            let f = face_of(v.tet(r.tet), r.k);
            let out = v.nb(r.tet, r.k);
            let slot = if reuse < self.cavity.len() {
                reuse += 1;
                self.cavity[reuse - 1]
            } else if let Some(s) = self.free.pop() {
                s
            } else {
                self.block.0 += 1;
                self.block.0 - 1
            };
            self.made.push(Made { slot, tet: [f[0], f[1], f[2], i], out });
        }
        for &t in &self.cavity[reuse..] {
            v.set_mark(t, DEAD);
            self.free.push(t);
        }
        for m in &self.made {
            v.set_tet(m.slot, m.tet, m.out);
            for c in m.tet {
                if c < range.n {
                    v.set_vtet(c, m.slot);
                }
            }
            if m.out != NONE {
                v.set_nb(m.out >> 2, (m.out & 3) as usize, 4 * m.slot + 3);
            }
        }
        // The three faces of a new tet through the node pair up by the rim
        // edge they hold; the rim is a closed surface oriented outwards, so
        // the tet across holds the same edge the other way round.
        self.edges.reset(3 * self.made.len());
        for m in &self.made {
            let [a, b, c, _] = m.tet;
            for (k, (from, to)) in [(b, c), (c, a), (a, b)].into_iter().enumerate() {
                let w = 4 * m.slot + k as u32;
                match self.edges.take(to, from) {
                    Some(o) => {
                        v.set_nb(m.slot, k, o);
                        v.set_nb(o >> 2, (o & 3) as usize, w);
                    }
                    None => self.edges.put(from, to, w),
                }
            }
        }
        self.last = self.made[0].slot;
        Ok(Outcome::Inserted)
    }

    /// A tet on the inserted node of `range` nearest to node `i` by id
    /// (looked for a little way each side); such a tet is the range's to
    /// read, as every finite tet on a node of the range is.
    fn near_start(&self, v: &View, range: Range<'_>, i: u32) -> Option<u32> {
        for d in 1..=256u32 {
            for u in [i.checked_sub(d), i.checked_add(d)].into_iter().flatten() {
                if range.owns_vertex(u) && u < range.n {
                    let t = v.vtet(u);
                    if t != NONE && range.owns(v.tet(t)) {
                        return Some(t);
                    }
                }
            }
        }
        None
    }

    /// Clears the cavity marks of an insertion given up (the tested-outside
    /// marks stay true).
    fn unmark(&self, v: &View) {
        for &t in &self.cavity {
            v.set_mark(t, 0);
        }
    }

    /// The tet holding `p` on its closure: a visibility walk from
    /// `self.last` through owned tets (None: it left them). A walk that
    /// runs too long (it cannot cycle in a Delaunay mesh, but a bound is
    /// cheap) is postponed in a pass, or ends in a scan when the range owns
    /// everything.
    pub fn locate(&mut self, v: &View, range: Range<'_>, p: DVec3) -> Option<u32> {
        let mut t = self.last;
        let mut from = 4;
        let mut steps = 0u32;
        'walk: loop {
            let tet = v.tet(t);
            if !range.owns(tet) {
                return None;
            }
            steps += 1;
            if steps > 1 << 20 {
                return range.everything().then(|| scan(v, p));
            }
            self.turn = (self.turn + 1) & 3;
            for j in 0..4 {
                let k = (j + self.turn) & 3;
                if k == from {
                    continue;
                }
                let f = face_of(tet, k).map(|c| v.x(c));
                if orient3d(f[0], f[1], f[2], p) < 0 {
                    let w = v.nb(t, k);
                    if w != NONE {
                        t = w >> 2;
                        from = (w & 3) as usize;
                        continue 'walk;
                    }
                }
            }
            return Some(t);
        }
    }
}

/// The first live tet whose closure holds `p` (the walk's backstop, when
/// no other worker runs).
fn scan(v: &View, p: DVec3) -> u32 {
    (0..v.cap)
        .find(|&t| {
            v.mark(t) != DEAD
                && (0..4).all(|k| {
                    let f = face_of(v.tet(t), k).map(|c| v.x(c));
                    orient3d(f[0], f[1], f[2], p) >= 0
                })
        })
        .unwrap_or(0)
}

/// Open addressing over directed edges, cleared by a stamp (no pass over
/// the table an insertion).
#[derive(Default)]
struct EdgeTable {
    key: Vec<u64>,
    val: Vec<u32>,
    stamp: Vec<u32>,
    now: u32,
    bits: u32,
}

impl EdgeTable {
    /// Ready for `entries` edges.
    fn reset(&mut self, entries: usize) {
        let want = (4 * entries).next_power_of_two().max(64);
        if want > self.key.len() {
            self.key = vec![0; want];
            self.val = vec![0; want];
            self.stamp = vec![0; want];
            self.now = 0;
            self.bits = want.trailing_zeros();
        }
        self.now += 1;
    }

    fn home(&self, k: u64) -> usize {
        (k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - self.bits)) as usize
    }

    /// The value of edge `from -> to` if it is in the table.
    fn take(&self, from: u32, to: u32) -> Option<u32> {
        let k = (from as u64) << 32 | to as u64;
        let mask = self.key.len() - 1;
        let mut s = self.home(k);
        while self.stamp[s] == self.now {
            if self.key[s] == k {
                return Some(self.val[s]);
            }
            s = (s + 1) & mask;
        }
        None
    }

    fn put(&mut self, from: u32, to: u32, w: u32) {
        let k = (from as u64) << 32 | to as u64;
        let mask = self.key.len() - 1;
        let mut s = self.home(k);
        while self.stamp[s] == self.now {
            s = (s + 1) & mask;
        }
        self.stamp[s] = self.now;
        self.key[s] = k;
        self.val[s] = w;
    }
}
