//! Closest point and inside test: hexpack's BVH vs parry3d-f64's TriMesh
//! (pseudo-normal inside test, `ORIENTED` flag) on the same random points.

use glam::DVec3;
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use parry3d_f64::math::Vector;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/geometry/mechanical_part.stl");
    let g = if shared.exists() {
        Geometry::load(&shared, &GeometryOptions::default()).unwrap()
    } else {
        Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap()
    };
    println!("part: {} ({} triangles)", g.surface.name, g.surface.triangles.len());
    let verts: Vec<Vector> = g.surface.vertices.iter().map(|v| Vector::new(v.x, v.y, v.z)).collect();
    let t = Instant::now();
    let mesh = TriMesh::with_flags(verts, g.surface.triangles.clone(), TriMeshFlags::ORIENTED).unwrap();
    let parry_build = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let q = g.query();
    let ours_build = t.elapsed().as_secs_f64() * 1e3;
    println!("build: hexpack {ours_build:.2} ms, parry {parry_build:.2} ms");

    let bbox = g.surface.bbox().expanded(1.0);
    let mut seed = 99u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let pts: Vec<DVec3> = (0..200_000)
        .map(|_| bbox.min + DVec3::new(rnd(), rnd(), rnd()) * bbox.extent())
        .collect();

    let t = Instant::now();
    let mut agree = 0usize;
    let mut inside_ours = Vec::with_capacity(pts.len());
    for p in &pts {
        let (sp, inside) = q.project(*p);
        inside_ours.push(inside);
        black_box(sp);
    }
    let ours = t.elapsed().as_secs_f64() * 1e9 / pts.len() as f64;
    let t = Instant::now();
    let mut inside_parry = Vec::with_capacity(pts.len());
    for p in &pts {
        let proj = mesh.project_local_point(Vector::new(p.x, p.y, p.z), true);
        inside_parry.push(proj.is_inside);
        black_box(proj);
    }
    let theirs = t.elapsed().as_secs_f64() * 1e9 / pts.len() as f64;
    for (a, b) in inside_ours.iter().zip(&inside_parry) {
        agree += (a == b) as usize;
    }
    println!("closest point + inside: hexpack {ours:.0} ns/query, parry {theirs:.0} ns/query; ratio parry/hexpack {:.2}", theirs / ours);
    println!("inside/outside agreement: {agree} of {}", pts.len());
}
