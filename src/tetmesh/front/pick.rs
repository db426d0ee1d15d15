//! The pick of a face's node: the Delaunay node among the live nodes on
//! its unmeshed side (a small k-d tree ball, verified against every live
//! node inside its circumsphere), or the best-shaped one in a re-meshed
//! zone; each pick records the box it read ([`Reads`]).

use super::*;

/// The region a pick read (node balls, face boxes), as a box: a tet made
/// outside it cannot change the pick.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reads {
    lo: DVec3,
    hi: DVec3,
}

impl Default for Reads {
    fn default() -> Self {
        Self { lo: DVec3::splat(f64::INFINITY), hi: DVec3::splat(f64::NEG_INFINITY) }
    }
}

impl Reads {
    /// Adds the box `[lo, hi]`, widened by a margin far above the rounding
    /// of the queries' own distance tests.
    pub(super) fn boxed(&mut self, lo: DVec3, hi: DVec3) {
        let pad = DVec3::splat(1e-9 * (hi - lo).max_element().max(0.0)) + (lo.abs().max(hi.abs())) * 1e-12;
        self.lo = self.lo.min(lo - pad);
        self.hi = self.hi.max(hi + pad);
    }

    /// Adds the ball of radius `r` around `c`.
    pub(super) fn ball(&mut self, c: DVec3, r: f64) {
        self.boxed(c - DVec3::splat(r), c + DVec3::splat(r));
    }

    /// Whether the two boxes meet (closed).
    pub(super) fn meets(&self, other: &Reads) -> bool {
        self.lo.cmple(other.hi).all() && other.lo.cmple(self.hi).all()
    }
}

impl Front {
    /// The node to advance face `f` with, if any is acceptable.
    pub(super) fn pick(&self, f: [u32; 3], effort: Effort, reads: &mut Reads) -> Option<u32> {
        let [a, b, c] = f;
        let p = f.map(|i| self.x[i as usize]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        if self.zones.iter().any(|(z, r)| z.distance(centre) < *r) {
            return self.pick_by_quality(f, effort, reads);
        }
        let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
        let h = f.iter().map(|&i| self.size[i as usize]).fold(longest, f64::max);
        let radius = match effort {
            Effort::Normal => 1.5 * h,
            Effort::Wide => 2.0 * 3f64.sqrt() * h * 1.5,
        };
        let on_side = |q: u32| q != a && q != b && q != c && self.alive(q) && orient3d(p[0], p[1], p[2], self.x[q as usize]) > 0;
        reads.ball(centre, radius);
        let mut cands: Vec<u32> = self.index.within(centre, radius).into_iter().filter(|&q| on_side(q)).collect();
        let tri = [self.rank(a), self.rank(b), self.rank(c)];
        // `verified`: the pick is Delaunay among all live nodes (its whole
        // circumsphere was searched), so no live node can lie in the tet;
        // any other pick has the tet searched for nodes explicitly.
        let mut first = true;
        let mut verified = false;
        // Picks tried per face: the Delaunay one and its next-best
        // successors (a face that needs more waits for its neighbours).
        let mut tries = match effort {
            Effort::Normal => 12,
            Effort::Wide => 40,
        };
        while !cands.is_empty() && tries > 0 {
            let mut best = cands[0];
            for &q in &cands[1..] {
                if insphere([tri[0], tri[1], tri[2], self.rank(best)], self.rank(q)) > 0 {
                    best = q;
                }
            }
            if first {
                // Verify against every live node of the pick's circumsphere
                // on the unmeshed side (it may reach past the search ball).
                // That part of the ball lies within the face's circumcircle
                // ball when the sphere's centre is on the meshed side.
                verified = false;
                if let Some((cc, r)) = circumsphere(p[0], p[1], p[2], self.x[best as usize]) {
                    verified = true;
                    let (fc, fr) = face_circumcircle(p[0], p[1], p[2]);
                    let normal = (p[1] - p[0]).cross(p[2] - p[0]);
                    let (qc, qr) = if (cc - fc).dot(normal) > 0.0 && fr < r { (fc, fr) } else { (cc, r) };
                    let sphere = [tri[0], tri[1], tri[2], self.rank(best)];
                    let qr = qr * (1.0 + 1e-9) + 1e-12 * h;
                    reads.ball(qc, qr);
                    let more: Vec<u32> = self
                        .index
                        .within(qc, qr)
                        .into_iter()
                        .filter(|&q| !cands.contains(&q) && on_side(q) && insphere(sphere, self.rank(q)) > 0)
                        .collect();
                    if !more.is_empty() {
                        cands.extend(more);
                        continue;
                    }
                }
            }
            // A verified pick is the Delaunay tet: taken even when flat
            // (flips improve it later); an unverified one may not be.
            let sliver = !(first && verified) && effort == Effort::Normal && self.boundary_sliver(f, best);
            if !sliver && self.acceptable(f, best, !(first && verified), reads) {
                return Some(best);
            }
            first = false;
            tries -= 1;
            cands.retain(|&q| q != best);
        }
        None
    }

    /// Inside a backtracked zone: the acceptable node giving the best tet
    /// (smallest radius ratio), ties to the lower id.
    pub(super) fn pick_by_quality(&self, f: [u32; 3], effort: Effort, reads: &mut Reads) -> Option<u32> {
        let p = f.map(|i| self.x[i as usize]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
        let h = f.iter().map(|&i| self.size[i as usize]).fold(longest, f64::max);
        let radius = if effort == Effort::Normal { 2.0 * h } else { 4.0 * h };
        reads.ball(centre, radius);
        let mut scored: Vec<(f64, u32)> = self
            .index
            .within(centre, radius)
            .into_iter()
            .filter(|&q| !f.contains(&q) && self.alive(q) && orient3d(p[0], p[1], p[2], self.x[q as usize]) > 0)
            .map(|q| (super::super::radius_ratio([p[0], p[1], p[2], self.x[q as usize]]), q))
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scored.into_iter().take(40).map(|(_, q)| q).find(|&q| self.acceptable(f, q, true, reads))
    }
}

/// Centre and radius of the circle through a triangle's corners (in its
/// plane).
pub(super) fn face_circumcircle(a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64) {
    let (u, v) = (b - a, c - a);
    let w = u.cross(v);
    let o = a + (v.length_squared() * w.cross(u) + u.length_squared() * v.cross(w)) / (2.0 * w.length_squared());
    (o, o.distance(a).max(o.distance(b)).max(o.distance(c)))
}

/// Centre and radius of the sphere through four points (None when flat).
pub(super) fn circumsphere(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Option<(DVec3, f64)> {
    let (ba, ca, da) = (b - a, c - a, d - a);
    let det = 2.0 * ba.dot(ca.cross(da));
    if det.abs() < 1e-300 {
        return None;
    }
    let off = (ca.cross(da) * ba.length_squared() + da.cross(ba) * ca.length_squared() + ba.cross(ca) * da.length_squared()) / det;
    let r = off.length();
    r.is_finite().then_some((a + off, r))
}
