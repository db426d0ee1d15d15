//! Surface-query throughput: BVH build, closest point, inside test and the
//! boundary-aligned field, against brute force, on the mechanical part.
//! `cargo bench --bench surface_queries`; results go in benches/RESULTS.md.

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{closest_on_triangle, shapes, Geometry, GeometryOptions};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/geometry/mechanical_part.stl");
    let g = if shared.exists() {
        Geometry::load(&shared, &GeometryOptions::default()).unwrap()
    } else {
        Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap()
    };
    let nt = g.surface.triangles.len();
    println!("part: {} ({nt} triangles)", g.surface.name);

    let t = Instant::now();
    let reps = 20;
    for _ in 0..reps {
        black_box(g.query());
    }
    println!("query build (BVH + normals): {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);

    let q = g.query();
    let bbox = g.surface.bbox().expanded(1.0);
    let mut seed = 99u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let pts: Vec<DVec3> = (0..200_000).map(|_| bbox.min + DVec3::new(rnd(), rnd(), rnd()) * bbox.extent()).collect();

    let time = |label: &str, n: usize, f: &mut dyn FnMut(usize)| -> f64 {
        let t = Instant::now();
        for i in 0..n {
            f(i);
        }
        let ns = t.elapsed().as_secs_f64() * 1e9 / n as f64;
        println!("{label:<32} {ns:>10.0} ns/query");
        ns
    };
    let bvh_ns = time("closest point (BVH)", pts.len(), &mut |i| {
        black_box(q.closest(pts[i]));
    });
    time("inside test (BVH)", pts.len(), &mut |i| {
        black_box(q.is_inside(pts[i]));
    });
    let brute_ns = time("closest point (brute force)", 500, &mut |i| {
        let p = pts[i];
        let mut best = f64::INFINITY;
        for t in 0..nt as u32 {
            let [a, b, c] = g.surface.corners(t);
            best = best.min(closest_on_triangle(p, a, b, c).point.distance_squared(p));
        }
        black_box(best);
    });
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    time("boundary field M(x)", pts.len(), &mut |i| {
        black_box(field.at(pts[i]));
    });
    println!("BVH speed-up over brute force: {:.0}x", brute_ns / bvh_ns);
}
