//! Surface queries against brute-force oracles on seeded random points:
//! closest point vs all triangles, inside/outside vs the winding number.

use glam::DVec3;
use hexpack::geometry::{closest_on_triangle, shapes, Geometry, GeometryOptions, TriangleSoup};
use proptest::prelude::*;

fn parts() -> Vec<TriangleSoup> {
    vec![
        shapes::MechanicalPart::default().soup(),
        shapes::l_bracket(),
        shapes::sphere(DVec3::new(1.0, -2.0, 0.5), 3.0, 3),
        shapes::torus(4.0, 1.5, 48, 24),
        shapes::plate_with_hole(5.0, 2.0, 2.0, 32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), .. ProptestConfig::default() })]

    #[test]
    fn closest_point_and_inside_match_brute_force(part in 0usize..5, fx in 0.0f64..1.0, fy in 0.0f64..1.0, fz in 0.0f64..1.0) {
        let soup = &parts()[part];
        let g = Geometry::from_soup(soup, &GeometryOptions::default()).unwrap();
        let q = g.query();
        let bbox = g.surface.bbox().expanded(1.0);
        let p = bbox.min + DVec3::new(fx, fy, fz) * bbox.extent();
        let sp = q.closest(p);
        let brute = (0..g.surface.triangles.len() as u32)
            .map(|t| {
                let [a, b, c] = g.surface.corners(t);
                closest_on_triangle(p, a, b, c).point.distance(p)
            })
            .fold(f64::INFINITY, f64::min);
        prop_assert!((sp.distance - brute).abs() < 1e-12);
        if brute > 1e-6 {
            let winding: f64 = (0..g.surface.shells.len()).map(|s| g.surface.shell_winding(s, p)).sum();
            prop_assert_eq!(q.is_inside(p), winding > 0.5, "at {}", p);
            let sd = q.signed_distance(p);
            prop_assert!((sd.abs() - brute).abs() < 1e-12);
            prop_assert_eq!(sd < 0.0, winding > 0.5);
        }
    }
}

#[test]
fn built_in_shapes_are_valid_closed_surfaces() {
    let expected = [
        shapes::MechanicalPart::default().exact_volume(),
        746.1,
        4.0 / 3.0 * std::f64::consts::PI * 27.0,
        2.0 * std::f64::consts::PI.powi(2) * 4.0 * 1.5 * 1.5,
        10.0 * 10.0 * 2.0 - std::f64::consts::PI * 4.0 * 2.0,
    ];
    for (soup, exact) in parts().iter().zip(expected) {
        let g = Geometry::from_soup(soup, &GeometryOptions::default()).unwrap();
        assert!(g.surface.warnings.is_empty(), "{}: {:?}", soup.name, g.surface.warnings);
        let rel = (g.surface.volume() - exact) / exact;
        assert!(rel.abs() < 0.02, "{}: volume {} vs {exact}", soup.name, g.surface.volume());
    }
    let demo = Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap();
    assert_eq!(demo.features.patches.len(), 8);
    assert_eq!(demo.features.corners.len(), 8);
    assert_eq!(demo.features.curves.len(), 14);
    assert_eq!(demo.features.closed_curves(), 2);
    let rel = (demo.surface.volume() - 3329.9811) / 3329.9811;
    assert!(rel.abs() < 0.001, "demo volume off by {rel}");
    let hole = Geometry::from_soup(&shapes::plate_with_hole(5.0, 2.0, 2.0, 32), &GeometryOptions::default()).unwrap();
    assert_eq!(hole.features.patches.len(), 7); // top, bottom, four sides, hole wall
    assert_eq!(hole.features.closed_curves(), 2);
    let torus = Geometry::from_soup(&shapes::torus(4.0, 1.5, 48, 24), &GeometryOptions::default()).unwrap();
    assert_eq!(torus.features.patches.len(), 1);
}

/// A search started with a radius gives the unbounded search's point
/// (triangle, location, distance), whether the radius is tight (a point
/// just moved off its projection), loose, or too small (it falls back).
#[test]
fn bounded_closest_point_searches_match_the_unbounded_ones() {
    for soup in parts() {
        let g = Geometry::from_soup(&soup, &GeometryOptions::default()).unwrap();
        let q = g.query();
        let bbox = g.surface.bbox().expanded(0.5);
        let scale = bbox.diagonal();
        for k in 0..600u32 {
            let t = DVec3::new((k as f64 * 0.618_034).fract(), (k as f64 * 0.414_214).fract(), (k as f64 * 0.732_051).fract());
            let p = bbox.min + t * bbox.extent();
            let exact = q.closest(p);
            // On a patch, then nudged as a face cell moves in one step.
            let patch = q.patch(&exact);
            let on = q.closest_in_patch(exact.point, patch);
            let moved = on.point + DVec3::new(0.3, -0.2, 0.1) * (1e-3 * scale) * (k % 7) as f64;
            let want = q.closest_in_patch(moved, patch);
            let got = q.closest_in_patch_near(moved, patch, moved.distance(on.point));
            assert_eq!((got.triangle, got.point, got.distance), (want.triangle, want.point, want.distance), "patch {patch} at {moved}");
            for bound in [exact.distance, 2.0 * exact.distance + 0.01 * scale, 0.5 * exact.distance, 0.0] {
                let got = q.closest_near(p, bound);
                assert_eq!((got.triangle, got.point, got.distance), (exact.triangle, exact.point, exact.distance), "bound {bound} at {p}");
            }
        }
    }
}
