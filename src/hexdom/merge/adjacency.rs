//! The tet set's adjacency: the node graph and the node-to-tet incidence
//! (compressed rows), and the live tets with the lookup of the tets on a
//! node combination.

use super::*;

/// Node adjacency of a tet set (compressed rows, sorted).
pub(crate) struct Graph {
    pub(super) off: Vec<u32>,
    pub(super) adj: Vec<u32>,
}

impl Graph {
    pub(crate) fn new(n: usize, tets: impl Iterator<Item = [u32; 4]>) -> Self {
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for t in tets {
            for i in 0..4 {
                for j in 0..4 {
                    if i != j {
                        pairs.push((t[i], t[j]));
                    }
                }
            }
        }
        pairs.par_sort_unstable();
        pairs.dedup();
        let mut off = vec![0u32; n + 1];
        for &(a, _) in &pairs {
            off[a as usize + 1] += 1;
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        Self { off, adj: pairs.into_iter().map(|(_, b)| b).collect() }
    }

    pub(crate) fn of(&self, v: u32) -> &[u32] {
        &self.adj[self.off[v as usize] as usize..self.off[v as usize + 1] as usize]
    }

    pub(super) fn connected(&self, a: u32, b: u32) -> bool {
        self.of(a).binary_search(&b).is_ok()
    }

    /// Nodes adjacent to both `a` and `b`, in order (a merge of the two
    /// sorted rows; no allocation, as it runs in the candidate search's
    /// innermost loops).
    pub(super) fn common(&self, a: u32, b: u32) -> impl Iterator<Item = u32> + '_ {
        let (x, y) = (self.of(a), self.of(b));
        let (mut i, mut j) = (0, 0);
        std::iter::from_fn(move || {
            while i < x.len() && j < y.len() {
                match x[i].cmp(&y[j]) {
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                    std::cmp::Ordering::Equal => {
                        i += 1;
                        j += 1;
                        return Some(x[i - 1]);
                    }
                }
            }
            None
        })
    }
}

/// Tets at each node (compressed rows).
pub(super) struct Incidence {
    pub(super) off: Vec<u32>,
    pub(super) tets: Vec<u32>,
}

impl Incidence {
    pub(super) fn new(n: usize, tets: &[[u32; 4]]) -> Self {
        let mut off = vec![0u32; n + 1];
        for t in tets {
            for &v in t {
                off[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        let mut fill = off.clone();
        let mut out = vec![0u32; off[n] as usize];
        for (k, t) in tets.iter().enumerate() {
            for &v in t {
                out[fill[v as usize] as usize] = k as u32;
                fill[v as usize] += 1;
            }
        }
        Self { off, tets: out }
    }

    pub(super) fn of(&self, v: u32) -> &[u32] {
        &self.tets[self.off[v as usize] as usize..self.off[v as usize + 1] as usize]
    }
}

/// The tets on a combination's nodes, inline up to 15 (a hex is five or
/// six tets; more only where flat tets lie on its faces).
#[derive(Clone, Debug)]
pub(super) enum TetsOn {
    Few(u8, [u32; 15]),
    Many(Vec<u32>),
}

impl Default for TetsOn {
    fn default() -> Self {
        TetsOn::Few(0, [0; 15])
    }
}

impl TetsOn {
    pub(super) fn as_slice(&self) -> &[u32] {
        match self {
            TetsOn::Few(n, a) => &a[..*n as usize],
            TetsOn::Many(v) => v,
        }
    }

    pub(super) fn push(&mut self, t: u32) {
        match self {
            TetsOn::Few(n, a) if (*n as usize) < a.len() => {
                a[*n as usize] = t;
                *n += 1;
            }
            TetsOn::Few(_, a) => {
                let mut v = a.to_vec();
                v.push(t);
                *self = TetsOn::Many(v);
            }
            TetsOn::Many(v) => v.push(t),
        }
    }
}

/// The tets being merged. The look-ahead scan reads `alive` while the
/// greedy pass clears it; a tet only ever goes from live to taken, so a
/// scan sees a superset of the tets live when its combination's turn comes.
pub(super) struct TetSet {
    pub(super) tets: Vec<[u32; 4]>,
    pub(super) alive: Vec<AtomicBool>,
    pub(super) inc: Incidence,
}

impl TetSet {
    pub(super) fn new(n: usize, tets: Vec<[u32; 4]>) -> Self {
        Self { inc: Incidence::new(n, &tets), alive: tets.iter().map(|_| AtomicBool::new(true)).collect(), tets }
    }

    pub(super) fn alive(&self, t: u32) -> bool {
        self.alive[t as usize].load(Ordering::Relaxed)
    }

    /// The tets still live, in order.
    pub(super) fn live(&self) -> Vec<[u32; 4]> {
        self.tets.iter().enumerate().filter(|(k, _)| self.alive(*k as u32)).map(|(_, t)| *t).collect()
    }

    /// The live tets with all four nodes among `nodes`. A tet on four of
    /// the nodes has its first one (in `nodes` order) among the first
    /// n - 3, so only their incidences are scanned.
    pub(super) fn tets_on(&self, nodes: &[u32]) -> TetsOn {
        let mut on = TetsOn::default();
        for &v in &nodes[..nodes.len() - 3] {
            for &t in self.inc.of(v) {
                if self.alive(t) && !on.as_slice().contains(&t) && self.tets[t as usize].iter().all(|w| nodes.contains(w)) {
                    on.push(t);
                }
            }
        }
        on
    }
}
