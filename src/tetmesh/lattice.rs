//! Synthetic node sets for tests and benchmarks: a unit lattice filling a
//! cube, optionally jittered, with the boundary nodes placed on the cube's
//! corners, curves and patches as the packing would place them. Lets the
//! mesher be tested on the exactly co-spherical case and benchmarked at
//! sizes the packing would take long to reach.

use super::{MeshNodes, NodePlace};
use crate::geometry::{shapes, Geometry, GeometryOptions};
use glam::DVec3;

/// `k` nodes per side filling the cube [0, k-1]^3 at spacing 1 (d = 1).
/// Each coordinate not on the boundary is moved by a pseudo-random amount
/// in [-jitter, jitter) (a fixed LCG: the same nodes every run); boundary
/// nodes stay on their face, curve or corner.
pub fn lattice_cube(k: usize, jitter: f64) -> (Geometry, MeshNodes) {
    let k = k.max(2) as i64;
    let l = (k - 1) as f64;
    let g = Geometry::from_soup(&shapes::cuboid(DVec3::ZERO, DVec3::splat(l)), &GeometryOptions::default())
        .expect("a cuboid is a valid surface");
    let q = g.query();
    let mut rng = 0x9E3779B97F4A7C15u64;
    let mut shake = || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * (2.0 * jitter)
    };
    let mut nodes = MeshNodes::default();
    for z in 0..k {
        for y in 0..k {
            for x in 0..k {
                let on = [x, y, z].map(|v| v == 0 || v == k - 1);
                let mut p = DVec3::new(x as f64, y as f64, z as f64);
                for (axis, &b) in on.iter().enumerate() {
                    if !b {
                        p[axis] += shake();
                    }
                }
                let place = match on.iter().filter(|&&b| b).count() {
                    3 => NodePlace::Corner(g.surface.vertices.iter().position(|w| w.distance(p) < 1e-9).expect("a cube corner") as u32),
                    2 => NodePlace::Curve(
                        g.features
                            .curves
                            .iter()
                            .position(|cv| {
                                let a = g.surface.vertices[cv.vertices[0] as usize];
                                let b = g.surface.vertices[cv.vertices[cv.vertices.len() - 1] as usize];
                                let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                                (a + (b - a) * t).distance(p) < 1e-9
                            })
                            .expect("a cube edge") as u32,
                    ),
                    1 => NodePlace::Face(q.patch(&q.closest(p))),
                    _ => NodePlace::Interior,
                };
                nodes.x.push(p);
                nodes.size.push(1.0);
                nodes.place.push(place);
            }
        }
    }
    (g, nodes)
}
