//! Packing on real parts (paper Section 6): containment, spacing, lattice
//! regularity, convergence and determinism.

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions, TriangleSoup};
use hexpack::packing::metrics::PackingMetrics;
use hexpack::packing::{pack, CellKind, PackOptions, Packing};
use std::path::PathBuf;

fn run(soup: &TriangleSoup, direction: DirectionSpec, size: SizeSpec) -> (Geometry, Packing, PackingMetrics) {
    let g = Geometry::from_soup(soup, &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &direction, &size);
    let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
    let m = PackingMetrics::measure(&p, g.query());
    eprintln!("{}: {m:?}", soup.name);
    for s in &p.stages {
        eprintln!("  {s:?}");
    }
    (g, p, m)
}

fn assert_common(g: &Geometry, p: &Packing, m: &PackingMetrics) {
    let cap = PackOptions::default().max_iterations;
    assert!(p.stages.iter().all(|s| s.iterations <= cap), "a stage ran past its cap: {:?}", p.stages);
    let diag = g.surface.bbox().diagonal();
    assert!(m.max_surface_offset <= 1e-6 * diag, "surface cells off the surface: {}", m.max_surface_offset);
    assert_eq!(m.interior_outside, 0);
    assert!(m.min_pair >= 0.5, "closest pair {} d", m.min_pair);
    assert!((0.95..=1.05).contains(&m.median_nn), "median NN {}", m.median_nn);
    assert!(m.iterations <= 1500);
    assert!(p.stages.iter().all(|s| s.converged), "{:?}", p.stages);
    assert_eq!(m.corners, g.features.corners.len());
}

#[test]
fn l_bracket_packs_into_a_regular_lattice() {
    let (g, p, m) = run(&shapes::l_bracket(), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 2000 });
    assert_common(&g, &p, &m);
    assert!(m.regular_fraction >= 0.8, "regularity {}", m.regular_fraction);
    assert!((1600..2600).contains(&m.cells), "{} cells", m.cells);
}

#[test]
fn mechanical_part_packs_with_boundary_and_graded_fields() {
    let part = shapes::MechanicalPart::default().soup();
    let (g, p, m) = run(&part, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 2000 });
    assert_common(&g, &p, &m);
    // The bar; the smooth interior field gives the boss an O-grid
    // (measured 89 % here, 64 % under the zeroth-order rule).
    assert!(m.regular_fraction >= 0.8, "regularity {}", m.regular_fraction);

    let grade = SizeSpec::parse_grade("0,0,5.5=1.0;0,0,16=2.0").unwrap();
    let (g, p, m) = run(&part, DirectionSpec::Boundary, grade);
    assert_common(&g, &p, &m);
    assert!(m.regular_fraction >= 0.8, "graded regularity {}", m.regular_fraction);
    // Graded: cells near the cylinder's bottom are half the size of those at its top.
    let near = |z: f64| {
        p.cells
            .iter()
            .filter(|c| c.kind == CellKind::Interior && (c.x.z - z).abs() < 1.0 && c.x.x.hypot(c.x.y) < 3.0)
            .map(|c| c.size)
            .fold((0.0, 0usize), |(s, n), d| (s + d, n + 1))
    };
    let (lo, nlo) = near(6.5);
    let (hi, nhi) = near(14.5);
    assert!(nlo > 0 && nhi > 0);
    assert!((hi / nhi as f64) / (lo / nlo as f64) > 1.6);
}

#[test]
fn global_frame_packs_a_box_perfectly() {
    let (g, p, m) = run(
        &shapes::cuboid(DVec3::ZERO, DVec3::new(6.0, 4.0, 3.0)),
        DirectionSpec::Global { u: DVec3::X, v: DVec3::Y },
        SizeSpec::Uniform(1.0),
    );
    assert_common(&g, &p, &m);
    assert_eq!(m.cells, 7 * 5 * 4, "a 6 x 4 x 3 box at d = 1 is a 7 x 5 x 4 lattice");
    assert!(m.regular_fraction > 0.999);
}

#[test]
fn packing_is_deterministic() {
    let part = shapes::MechanicalPart::default().soup();
    let g = Geometry::from_soup(&part, &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Auto { nodes: 800 });
    let a = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
    let b = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap());
    assert_eq!(a.cells.len(), b.cells.len());
    for (x, y) in a.cells.iter().zip(&b.cells) {
        assert_eq!(x.x.to_array().map(f64::to_bits), y.x.to_array().map(f64::to_bits));
        assert_eq!(x.kind, y.kind);
    }
    assert_eq!(a.history.len(), b.history.len());
}

#[test]
fn shared_parts_pack() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/geometry");
    let path = dir.join("l_bracket.stl");
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return;
    }
    let soup = hexpack::geometry::read_surface(&path).unwrap();
    let (g, p, m) = run(&soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 2000 });
    assert_common(&g, &p, &m);
    assert!(m.regular_fraction >= 0.8);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 12, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), .. ProptestConfig::default() })]

        /// Every packing of a box, whatever its shape, size and frame, keeps
        /// its cells in the domain and apart, and converges. Sizes stay at
        /// most a quarter of the smallest side: a side of 2.5 d must take 2
        /// or 3 spacings, and that rounding alone moves the spacing 20 %
        /// off d (the paper's "thickness not a multiple of d").
        #[test]
        fn box_packings_are_valid(
            ex in 2.0f64..6.0, ey in 2.0f64..6.0, ez in 1.5f64..4.0,
            d in 0.3f64..0.5,
            angle in 0.0f64..1.5,
            boundary in proptest::bool::ANY,
        ) {
            let soup = shapes::cuboid(DVec3::ZERO, DVec3::new(ex, ey, ez));
            let direction = if boundary {
                DirectionSpec::Boundary
            } else {
                DirectionSpec::Global { u: DVec3::new(angle.cos(), angle.sin(), 0.0), v: DVec3::new(-angle.sin(), angle.cos(), 0.3) }
            };
            let g = Geometry::from_soup(&soup, &GeometryOptions::default()).unwrap();
            let field = Field::from_specs(&g, &direction, &SizeSpec::Uniform(d));
            let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
            let m = PackingMetrics::measure(&p, g.query());
            prop_assert_eq!(m.interior_outside, 0);
            prop_assert!(m.max_surface_offset <= 1e-6 * g.surface.bbox().diagonal());
            prop_assert!(m.min_pair >= 0.5, "closest pair {}", m.min_pair);
            prop_assert!(m.iterations <= 1500);
            // A frame tilted against the faces (the unaligned case of the
            // paper's Figure 19) cannot tile them at exactly d: the bound is
            // loose here; the aligned real-part tests hold [0.95, 1.05].
            prop_assert!((0.85..=1.2).contains(&m.median_nn), "median NN {}", m.median_nn);
        }
    }
}

#[test]
fn every_built_in_shape_packs_validly_with_each_directionality() {
    let parts = [
        shapes::sphere(DVec3::new(0.5, -1.0, 2.0), 3.0, 3),
        shapes::torus(4.0, 1.5, 48, 24),
        shapes::plate_with_hole(5.0, 2.0, 2.0, 32),
        shapes::cuboid(DVec3::ZERO, DVec3::new(5.0, 3.0, 2.0)),
    ];
    for soup in &parts {
        for direction in [DirectionSpec::Boundary, DirectionSpec::BoundaryNearest, DirectionSpec::Global { u: DVec3::X, v: DVec3::Y }] {
            let (g, _p, m) = run(soup, direction, SizeSpec::Auto { nodes: 1200 });
            let diag = g.surface.bbox().diagonal();
            assert!(m.max_surface_offset <= 1e-6 * diag, "{}: offset {}", soup.name, m.max_surface_offset);
            assert_eq!(m.interior_outside, 0, "{}", soup.name);
            assert!(m.min_pair >= 0.5, "{}: closest pair {}", soup.name, m.min_pair);
            assert!(m.iterations <= 1500, "{}", soup.name);
            assert!(m.interior > 0 && m.faces > 0, "{}: {m:?}", soup.name);
            assert!((0.9..=1.1).contains(&m.median_nn), "{}: median NN {}", soup.name, m.median_nn);
        }
    }
}

#[test]
fn a_wall_thinner_than_d_keeps_nodes_on_both_sides_and_warns() {
    let g = Geometry::from_soup(&shapes::cuboid(DVec3::ZERO, DVec3::new(8.0, 6.0, 0.3)), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Uniform(1.0));
    let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
    let top = p.cells.iter().filter(|c| (c.x.z - 0.3).abs() < 1e-9).count();
    let bottom = p.cells.iter().filter(|c| c.x.z.abs() < 1e-9).count();
    assert_eq!(top, bottom);
    assert_eq!(top, 9 * 7, "a 9 x 7 node grid on each face");
    assert!(p.warnings.iter().any(|w| w.contains("closer than 0.5 d")), "{:?}", p.warnings);
}

/// `max_iterations` is a cap on every stage, the clean-up's relaxation
/// included, also below `min_iterations` (it once ran 130 iterations a stage
/// when asked for 1).
#[test]
fn a_small_iteration_cap_holds_for_every_stage() {
    let g = Geometry::from_soup(&shapes::l_bracket(), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Auto { nodes: 500 });
    for cap in [1, 7, 60] {
        let opts = PackOptions { max_iterations: cap, ..PackOptions::default() };
        let p = pack(&g, &field, &opts, &mut |_| {}).unwrap();
        assert!(p.stages.iter().all(|s| s.iterations <= cap), "cap {cap}: {:?}", p.stages);
        if cap == 1 {
            assert!(p.stages.iter().all(|s| s.iterations == 1), "{:?}", p.stages);
        }
    }
}

/// Interior seeding (Sec. 3.2's third stage) gives every region of the
/// part its lattice, also a region no lattice can reach from another
/// (disjoint bodies, and lobes joined by a neck too thin for an interior
/// cell), and seeds about what is kept: lattices from different walls do
/// not interpenetrate, and none is left for population control to grow.
#[test]
fn every_region_gets_an_interior_lattice() {
    use glam::DVec2;
    // Two 4 x 4 x 4 lobes joined by a 2 x 4 x 0.5 neck: at d = 1 no interior
    // cell fits in the neck (0.45 d clear of both walls).
    let p = |x: f64, z: f64| DVec2::new(x, z);
    let profile = [
        p(0.0, 0.0),
        p(4.0, 0.0),
        p(4.0, 1.75),
        p(6.0, 1.75),
        p(6.0, 0.0),
        p(10.0, 0.0),
        p(10.0, 4.0),
        p(6.0, 4.0),
        p(6.0, 2.25),
        p(4.0, 2.25),
        p(4.0, 4.0),
        p(0.0, 4.0),
    ];
    let dumbbell = shapes::extrude_xz("<dumbbell>", &profile, 0.0, 4.0);
    let mut two_bodies = shapes::cuboid(DVec3::ZERO, DVec3::splat(4.0));
    let far = shapes::cuboid(DVec3::new(10.0, 0.0, 0.0), DVec3::new(14.0, 4.0, 4.0));
    two_bodies.corners.extend(far.corners);
    two_bodies.sources.extend(far.sources);
    for soup in [dumbbell, two_bodies] {
        let (g, p, m) = run(&soup, DirectionSpec::Boundary, SizeSpec::Uniform(1.0));
        assert_common(&g, &p, &m);
        let interior = |lo: f64, hi: f64| p.cells.iter().filter(|c| c.kind == CellKind::Interior && (lo..hi).contains(&c.x.x)).count();
        let (left, right) = (interior(0.0, 4.0), interior(6.0, 14.0));
        assert!(left >= 20 && right >= 20, "{}: interior cells per region {left} / {right}", soup.name);
        assert!(left.abs_diff(right) * 10 <= left.max(right), "{}: the two equal regions differ: {left} / {right}", soup.name);
        let stage = p.stages.iter().find(|s| s.stage == hexpack::packing::PackStage::Interior).expect("interior stage");
        let kept = p.cells.iter().filter(|c| c.kind == CellKind::Interior).count();
        let (lo, hi) = (kept * 9 / 10, kept * 11 / 10);
        assert!((lo..=hi).contains(&stage.seeded), "{}: seeded {} for {kept} kept", soup.name, stage.seeded);
    }
}
