//! Field tests (paper Section 5): the boundary rule gives the box frame inside
//! a box, a radial u near a cylinder's side (zeroth order), the paper's two
//! boundary conditions exactly and an O-grid core (smooth interior), and
//! graded sizes hit their ends.

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, FieldGrid, Frame, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use std::path::PathBuf;

fn geometry(soup: hexpack::geometry::TriangleSoup) -> Geometry {
    Geometry::from_soup(&soup, &GeometryOptions::default()).unwrap()
}

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn in_box(&mut self, min: DVec3, max: DVec3) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * (max - min) + min
    }
}

fn assert_orthonormal(f: &Frame) {
    for (a, b) in [(f.u, f.v), (f.v, f.w), (f.w, f.u)] {
        assert!(a.dot(b).abs() < 1e-9);
    }
    for a in [f.u, f.v, f.w] {
        assert!((a.length() - 1.0).abs() < 1e-9);
    }
    assert!((f.u.cross(f.v) - f.w).length() < 1e-9, "right-handed");
}

#[test]
fn boundary_frame_inside_a_box_is_the_box_frame() {
    let g = geometry(shapes::cuboid(DVec3::ZERO, DVec3::new(4.0, 2.0, 1.0)));
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(0.25));
    let mut rng = Lcg(7);
    for _ in 0..2000 {
        let p = rng.in_box(DVec3::splat(1e-3), DVec3::new(4.0, 2.0, 1.0) - 1e-3);
        let f = field.direction.at(p);
        assert_orthonormal(&f);
        assert!(f.cube_angle_deg(&Frame::IDENTITY) < 1e-6, "at {p}: {f:?}");
    }
    // On the surface too (packing samples there).
    for p in [DVec3::new(2.0, 0.0, 0.5), DVec3::new(4.0, 1.0, 1.0), DVec3::new(0.0, 0.0, 0.0)] {
        assert!(field.direction.at(p).cube_angle_deg(&Frame::IDENTITY) < 1e-6);
    }
}

#[test]
fn boundary_frame_in_the_l_bracket_is_axis_aligned() {
    let g = geometry(shapes::l_bracket());
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let q = g.query();
    let mut rng = Lcg(11);
    let bbox = g.surface.bbox();
    let mut n = 0;
    while n < 1000 {
        let p = rng.in_box(bbox.min, bbox.max);
        if !q.is_inside(p) {
            continue;
        }
        n += 1;
        assert!(field.direction.at(p).cube_angle_deg(&Frame::IDENTITY) < 1e-6, "at {p}");
    }
}

fn check_radial_near_cylinder(g: &Geometry) {
    let field = Field::from_specs(g, &DirectionSpec::BoundaryNearest, &SizeSpec::Uniform(1.0));
    for k in 0..48 {
        let a = std::f64::consts::TAU * (k as f64 + 0.37) / 48.0;
        for (r, z) in [(4.0, 8.0), (4.2, 11.0), (3.8, 13.5)] {
            let p = DVec3::new(r * a.cos(), r * a.sin(), z);
            let f = field.direction.at(p);
            assert_orthonormal(&f);
            let radial = DVec3::new(a.cos(), a.sin(), 0.0);
            assert!(f.u.dot(radial).abs() > 0.999, "u not radial at {p}: {:?}", f.u);
            let tangent = DVec3::new(-a.sin(), a.cos(), 0.0);
            assert!(f.v.dot(tangent).abs() > 0.999, "v not circumferential at {p}: {:?}", f.v);
            assert!(f.w.z.abs() > 0.999, "w not axial at {p}: {:?}", f.w);
        }
    }
}

#[test]
fn zeroth_order_u_is_radial_near_the_cylinder_side() {
    check_radial_near_cylinder(&geometry(shapes::MechanicalPart::default().soup()));
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/geometry/mechanical_part.stl");
    if shared.exists() {
        check_radial_near_cylinder(&Geometry::load(&shared, &GeometryOptions::default()).unwrap());
    }
}

#[test]
fn zeroth_order_frame_without_suitable_edges_uses_a_world_axis() {
    // A sphere has no feature edges: v falls back to the first of z, x, y
    // making more than 45 degrees with u, projected.
    let g = geometry(shapes::sphere(DVec3::ZERO, 2.0, 3));
    assert!(g.features.curves.is_empty());
    let field = Field::from_specs(&g, &DirectionSpec::BoundaryNearest, &SizeSpec::Uniform(0.5));
    let p = DVec3::new(0.0, 0.0, 1.5);
    let f = field.direction.at(p);
    assert_orthonormal(&f);
    assert!(f.u.z.abs() > 0.99);
    // u is nearly z, so z does not qualify and v is x.
    assert!(f.v.x.abs() > 0.99, "{f:?}");
    // At the equator z qualifies: v follows the meridian.
    let f = field.direction.at(DVec3::new(1.5, 0.3, 0.2));
    assert!(f.v.z.abs() > 0.95, "{f:?}");
}

#[test]
fn graded_size_hits_both_ends() {
    let g = geometry(shapes::MechanicalPart::default().soup());
    let grade = SizeSpec::parse_grade("0,0,5.5=0.5;0,0,16=1.0").unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &grade);
    assert_eq!(field.at(DVec3::new(2.0, 1.0, 5.5)).size, 0.5);
    assert_eq!(field.at(DVec3::new(-1.0, 3.0, 16.0)).size, 1.0);
    assert_eq!(field.at(DVec3::new(9.0, 9.0, 1.0)).size, 0.5);
    assert!((field.at(DVec3::new(0.0, 0.0, 10.75)).size - 0.75).abs() < 1e-12);
    // The background grid reproduces the ends (nodes lie on z = 5.5 and 16
    // only by chance, so compare at nodes and check the interpolation bounds).
    let bbox = g.surface.bbox();
    let grid = FieldGrid::sample(&field, bbox, 0.25, 1 << 22);
    assert!((grid.size_at(DVec3::new(0.0, 0.0, 0.0)) - 0.5).abs() < 1e-6);
    assert!((grid.size_at(DVec3::new(0.0, 0.0, 16.0)) - 1.0).abs() < 0.25 / 10.5 * 0.5 + 1e-6);
}

#[test]
fn cylindrical_field_aligns_with_the_axis() {
    let g = geometry(shapes::MechanicalPart::default().soup());
    let field = Field::from_specs(&g, &"cylindrical:0,0,0,0,0,1".parse().unwrap(), &SizeSpec::Auto { nodes: 2000 });
    let f = field.at(DVec3::new(3.0, 3.0, 10.0)).frame;
    assert!((f.u - DVec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-12);
    assert!((f.w - DVec3::Z).length() < 1e-12);
    let d = field.size.at(DVec3::ZERO);
    let v = g.surface.volume();
    // Surface nodes count too, so d is larger than the volume-only estimate.
    assert!(d > (v / 2000.0).cbrt() && d < 1.5 * (v / 2000.0).cbrt(), "auto size {d}");
}

#[test]
fn background_grid_matches_the_field_at_its_nodes() {
    let g = geometry(shapes::MechanicalPart::default().soup());
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let grid = FieldGrid::sample(&field, g.surface.bbox(), 0.5, 1 << 20);
    let mut rng = Lcg(3);
    for _ in 0..300 {
        let i = (rng.next() * grid.nodes.len() as f64) as usize;
        let x = i as u32 % grid.dims[0];
        let y = (i as u32 / grid.dims[0]) % grid.dims[1];
        let z = i as u32 / (grid.dims[0] * grid.dims[1]);
        let p = grid.origin + DVec3::new(x as f64, y as f64, z as f64) * grid.spacing;
        let exact = field.at(p);
        let sampled = grid.at(p);
        assert!(exact.frame.cube_angle_deg(&sampled.frame) < 1e-3);
        assert!((exact.size - sampled.size).abs() < 1e-6);
    }
    assert_eq!(grid.as_bytes().len(), grid.nodes.len() * 32);
}

/// Largest |a . n| over the frame's axes: 1 when one axis lies on n.
fn best_alignment(f: &Frame, n: DVec3) -> f64 {
    [f.u, f.v, f.w].iter().map(|a| a.dot(n).abs()).fold(0.0, f64::max)
}

fn mechanical() -> Geometry {
    geometry(shapes::MechanicalPart::default().soup())
}

#[test]
fn smooth_field_meets_the_boundary_conditions_exactly() {
    // Section 5: on a surface one principal vector is the normal; on a
    // feature edge one is the tangent (and u is still the normal).
    let g = mechanical();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let q = g.query();
    for t in (0..g.surface.triangles.len() as u32).step_by(7) {
        let [a, b, c] = g.surface.corners(t);
        let p = (a + b + c) / 3.0;
        let f = field.direction.at(p);
        assert_orthonormal(&f);
        let sp = q.closest(p);
        let n = q.normal(&sp);
        assert!(f.u.dot(n) > 1.0 - 1e-9, "triangle {t}: u {:?} normal {n:?}", f.u);
    }
    let segments = g.features.segments(&g.surface);
    assert!(!segments.is_empty());
    for s in segments.iter().step_by(3) {
        let p = (s.a + s.b) * 0.5;
        let f = field.direction.at(p);
        let t = (s.b - s.a).normalize();
        assert!(best_alignment(&f, t) > 1.0 - 1e-6, "edge at {p}: {f:?} tangent {t:?}");
    }
}

#[test]
fn smooth_field_gives_the_boss_an_axis_aligned_core() {
    // Around the boss's axis the zeroth-order frames are polar; the smooth
    // field turns them into an O-grid: radial at the wall, the plate's own
    // axes in the core and in the plate under the boss.
    let g = mechanical();
    let smooth = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let literal = Field::from_specs(&g, &DirectionSpec::BoundaryNearest, &SizeSpec::Uniform(1.0));
    let mut polar = 0;
    for k in 0..16 {
        let a = std::f64::consts::TAU * (k as f64 + 0.3) / 16.0;
        for (r, z) in [(1.0, 10.0), (1.5, 12.0), (3.0, 2.75), (6.0, 2.75)] {
            let p = DVec3::new(r * a.cos(), r * a.sin(), z);
            let f = smooth.direction.at(p);
            assert!(f.cube_angle_deg(&Frame::IDENTITY) < 6.0, "at {p}: {f:?}");
            polar += (literal.direction.at(p).cube_angle_deg(&Frame::IDENTITY) > 10.0) as usize;
        }
    }
    // The same points under the paper's rule are mostly rotated.
    assert!(polar > 32, "{polar} of 64 rotated under zeroth order");
    // At the wall the smooth field is radial.
    for k in 0..16 {
        let a = std::f64::consts::TAU * (k as f64 + 0.3) / 16.0;
        let radial = DVec3::new(a.cos(), a.sin(), 0.0);
        let f = smooth.direction.at(radial * 4.5 + DVec3::new(0.0, 0.0, 10.0));
        assert!(f.u.dot(radial) > 0.999, "{f:?}");
    }
}

#[test]
fn smooth_field_is_deterministic_and_continuous_in_the_core() {
    let g = mechanical();
    let a = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let b = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let mut rng = Lcg(5);
    let q = g.query();
    let mut worst: f64 = 0.0;
    let mut n = 0;
    while n < 500 {
        let p = rng.in_box(DVec3::new(-10.0, -10.0, 1.0), DVec3::new(10.0, 10.0, 15.0));
        if q.signed_distance(p).abs() < 1.0 || !q.is_inside(p) {
            continue;
        }
        n += 1;
        let (fa, fb) = (a.direction.at(p), b.direction.at(p));
        assert_eq!(fa, fb, "not deterministic at {p}");
        let near = a.direction.at(p + DVec3::new(0.02, -0.01, 0.015));
        worst = worst.max(fa.cube_angle_deg(&near));
    }
    // 0.027 apart; the grid spacing is about 0.4.
    assert!(worst < 3.0, "frame jumps {worst} deg over 0.027");
}

/// The culled background grids (what the packing stage samples) equal the
/// exact ones at every node that is inside the domain or within the reach
/// of its surface, and leave out a real share of the nodes of a part with
/// empty corners in its box (the mechanical part's boss over its plate).
#[test]
fn culled_grids_are_exact_within_reach() {
    use hexpack::geometry::DistanceGrid;
    let g = geometry(shapes::MechanicalPart::default().soup());
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let q = g.query();
    let reach = 2.0;
    let bbox = g.surface.bbox().expanded(1.0);
    let unread = |c: DVec3, r: f64| q.ball_is_outside(c, r + reach).is_some();
    let exact = FieldGrid::sample(&field, bbox, 0.25, 1 << 20);
    let culled = FieldGrid::sample_culled(&field, bbox, 0.25, 1 << 20, unread);
    let exact_d = DistanceGrid::sample(q, bbox, 0.25, 1 << 20);
    let culled_d = DistanceGrid::sample_near(q, bbox, 0.25, 1 << 20, reach);
    assert_eq!((exact.dims, exact.spacing), (culled.dims, culled.spacing));
    assert_eq!((exact_d.dims, exact_d.spacing), (culled_d.dims, culled_d.spacing));
    let (mut near, mut differ) = (0usize, 0usize);
    for i in 0..exact.nodes.len() {
        let x = i as u32 % exact.dims[0];
        let y = (i as u32 / exact.dims[0]) % exact.dims[1];
        let z = i as u32 / (exact.dims[0] * exact.dims[1]);
        let p = exact.origin + DVec3::new(x as f64, y as f64, z as f64) * exact.spacing;
        let sd = q.signed_distance(p);
        if sd <= reach {
            near += 1;
            assert_eq!(exact.nodes[i], culled.nodes[i], "field node {i} at {p} ({sd} from the domain)");
            assert_eq!(exact_d.values[i], culled_d.values[i], "distance node {i} at {p}");
        } else {
            // Outside the reach a culled distance is a lower bound.
            assert!(culled_d.values[i] as f64 > reach && culled_d.values[i] <= exact_d.values[i] + 1e-5);
        }
        differ += usize::from(exact.nodes[i] != culled.nodes[i]);
    }
    let total = exact.nodes.len();
    assert!(differ * 10 > total, "culled {differ} of {total} nodes ({near} within reach)");
}

/// The lazily sampled grid (the CPU packing's) gives the sampled grid's M
/// at every point, nodes of culled blocks included, for a uniform and a
/// graded size, and samples only the nodes its lookups read.
#[test]
fn lazy_grid_matches_the_sampled_one() {
    use hexpack::field::LazyFieldGrid;
    let g = geometry(shapes::MechanicalPart::default().soup());
    let q = g.query();
    let reach = 2.0;
    let bbox = g.surface.bbox().expanded(1.0);
    let unread = |c: DVec3, r: f64| q.ball_is_outside(c, r + reach).is_some();
    let graded = SizeSpec::Graded { from: DVec3::new(-10.0, 0.0, 0.0), from_size: 0.6, to: DVec3::new(10.0, 0.0, 8.0), to_size: 1.4 };
    for size in [SizeSpec::Uniform(1.0), graded] {
        let field = Field::from_specs(&g, &DirectionSpec::Boundary, &size);
        let sampled = FieldGrid::sample_culled(&field, bbox, 0.3, 1 << 20, unread);
        let lazy = LazyFieldGrid::new(&field, bbox, 0.3, 1 << 20);
        assert_eq!(lazy.sampled(), 0);
        // Points all over the box and beyond it, on and off the nodes.
        let ext = bbox.extent();
        let mut reads = 0;
        for k in 0..4000u32 {
            let t = DVec3::new((k as f64 * 0.618_034).fract(), (k as f64 * 0.414_214).fract(), (k as f64 * 0.732_051).fract());
            let p = bbox.min - 0.1 * ext + 1.2 * t * ext;
            let (a, b) = (sampled.at(p), lazy.at(p, unread));
            assert_eq!((a.frame, a.size), (b.frame, b.size), "{size:?} at {p}");
            reads += 1;
        }
        let total = sampled.nodes.len();
        assert!(lazy.sampled() <= 8 * reads && lazy.sampled() < total, "{} of {total} nodes sampled", lazy.sampled());
    }
}

/// The boundary-aligned field sampled with a known distance bound (what
/// the packing passes for cells on the surface and steps off it) gives the
/// unbounded sample's frame, on the surface, near it, and with a bound too
/// small (the search then falls back).
#[test]
fn field_samples_with_a_distance_bound_match_the_unbounded_ones() {
    let g = geometry(shapes::MechanicalPart::default().soup());
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let q = g.query();
    let bbox = g.surface.bbox();
    for k in 0..500u32 {
        let t = DVec3::new((k as f64 * 0.618_034).fract(), (k as f64 * 0.414_214).fract(), (k as f64 * 0.732_051).fract());
        let on = q.closest(bbox.min + t * bbox.extent()).point;
        let off = on + DVec3::new(0.2, -0.3, 0.1) * ((k % 5) as f64 * 0.1);
        let cases = [(on, 0.0), (off, off.distance(on)), (off, 0.0)];
        for (p, bound) in cases {
            let (a, b) = (field.at(p), field.at_near(p, bound));
            assert_eq!((a.frame, a.size), (b.frame, b.size), "at {p} within {bound}");
        }
    }
}
