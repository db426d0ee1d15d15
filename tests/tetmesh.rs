//! Tetrahedral meshes of packed nodes (paper Section 7), checked exactly:
//! every tet positive (orient3d), interior faces shared by two tets, every
//! boundary triangle a face of exactly one tet, volumes summing to the
//! boundary triangulation's to 1e-9.

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions, TriangleSoup};
use hexpack::packing::{pack, PackOptions};
use hexpack::tetmesh::check::boundary_is_closed;
use hexpack::tetmesh::lattice::lattice_cube;
use hexpack::tetmesh::{tetrahedralize, validate, MeshNodes, NodePlace, TetError, TetMesh, TetOptions};
use proptest::prelude::*;

fn packed(soup: &TriangleSoup, direction: DirectionSpec, size: SizeSpec) -> (Geometry, MeshNodes) {
    let g = Geometry::from_soup(soup, &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &direction, &size);
    let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
    (g, MeshNodes::from_packing(&p))
}

fn check(name: &str, nodes: &MeshNodes, m: &TetMesh, max_above_7: f64) {
    let v = validate(m);
    let h = m.radius_ratios();
    eprintln!(
        "{name}: {} nodes, {} tets, {} boundary, {}, ratio > 7 {:.2} %, {:?}",
        m.nodes.len(),
        m.tets.len(),
        m.boundary.len(),
        v.summary(),
        100.0 * h.fraction_above_7(),
        m.stats
    );
    assert!(v.ok(), "{name}: {}", v.summary());
    assert!(v.interior_faces > 0);
    boundary_is_closed(&m.boundary.iter().map(|b| b.nodes).collect::<Vec<_>>()).unwrap();
    // Exactly the packed nodes, plus any counted insertions.
    assert_eq!(m.nodes.len(), nodes.x.len() + m.stats.inserted_nodes, "{name}");
    // Every packed boundary node is on the boundary triangulation.
    let mut on_boundary = vec![false; m.nodes.len()];
    for b in &m.boundary {
        for i in b.nodes {
            on_boundary[i as usize] = true;
        }
    }
    for (i, p) in nodes.place.iter().enumerate() {
        assert_eq!(on_boundary[i], *p != NodePlace::Interior, "{name}: node {i} ({p:?})");
    }
    assert!(h.fraction_above_7() <= max_above_7, "{name}: {:.2} % above 7", 100.0 * h.fraction_above_7());
}

/// A turned box whose face nodes once left a nearly collinear triangle in
/// the boundary triangulation (the 2D front took the only candidate its
/// search ball held, though its huge circumcircle held another node), so
/// the 3D front's Delaunay tets wanted another face there and it stalled
/// (found by `random_boxes_convert_validly` in tests/hexdom.rs; proptest's
/// minimal input). The 2D front now verifies its pick against the whole
/// circumcircle, as the 3D front does.
#[test]
fn turned_box_meshes_validly() {
    let soup = shapes::cuboid(DVec3::ZERO, DVec3::new(1.8284778015025958, 3.8247385473922404, 2.0314135366091373));
    let angle: f64 = 1.1251903610618796;
    let dir = DirectionSpec::Global { u: DVec3::new(angle.cos(), angle.sin(), 0.0), v: DVec3::new(-angle.sin(), angle.cos(), 0.3) };
    let (g, nodes) = packed(&soup, dir, SizeSpec::Uniform(0.475630570777127));
    let m = tetrahedralize(&g, &nodes, &TetOptions::default()).unwrap();
    // 207 nodes, 737 tets: one sliver is 0.14 % of them. The bound guards a
    // gross regression (5.6 % with the frame-box seeding, 2026-12-25);
    // the suite below and `cargo bench --bench tetmesh -- suite` judge
    // the quality on larger meshes.
    check("turned box", &nodes, &m, 0.08);
    assert_eq!(m.stats.inserted_nodes, 0);
}

/// The suite: six parts, three sizes, two directionalities (sizes
/// kept small for CI; `cargo bench --bench tetmesh -- suite` runs larger).
#[test]
fn suite_of_parts_meshes_validly() {
    let parts = [
        shapes::MechanicalPart::default().soup(),
        shapes::l_bracket(),
        shapes::cuboid(DVec3::ZERO, DVec3::new(5.0, 3.0, 2.0)),
        shapes::sphere(DVec3::ZERO, 3.0, 3),
        shapes::torus(4.0, 1.5, 48, 24),
        shapes::plate_with_hole(5.0, 2.0, 2.0, 32),
    ];
    for soup in &parts {
        for direction in [DirectionSpec::Boundary, DirectionSpec::Global { u: DVec3::X, v: DVec3::Y }] {
            for nodes in [300, 900, 2000] {
                let (g, n) = packed(soup, direction, SizeSpec::Auto { nodes });
                // The largest size also through the parallel front with
                // small blocks (about 20 of them).
                let blocks: &[usize] = if nodes == 2000 { &[0, 100] } else { &[0] };
                for &front_block_nodes in blocks {
                    let opts = TetOptions { front_block_nodes, ..TetOptions::default() };
                    let name = format!("{} {direction:?} {nodes}, blocks of {front_block_nodes}", soup.name);
                    let m = tetrahedralize(&g, &n, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
                    check(&name, &n, &m, 0.03);
                }
            }
        }
    }
}

#[test]
fn tet_mesh_is_deterministic() {
    let (g, n) = packed(&shapes::MechanicalPart::default().soup(), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 800 });
    let a = tetrahedralize(&g, &n, &TetOptions::default()).unwrap();
    let b = tetrahedralize(&g, &n, &TetOptions::default()).unwrap();
    assert_eq!(a.tets, b.tets);
    assert_eq!(a.boundary, b.boundary);
}

/// The parallel front (one face of every block per round, the picks made
/// in parallel, a pick redone when an earlier tet of its round touched
/// what it read): valid with many blocks, the same mesh on one thread as
/// on three, and the redo path exercised.
#[test]
fn blocked_front_is_valid_and_the_same_on_any_thread_count() {
    let (g, n) = packed(&shapes::MechanicalPart::default().soup(), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 4000 });
    let opts = TetOptions {
        algorithm: hexpack::tetmesh::TetAlgorithm::Front,
        front_block_nodes: 150,
        front_max_blocks: 16,
        ..TetOptions::default()
    };
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| tetrahedralize(&g, &n, &opts).unwrap())
    };
    let (a, b) = (on(1), on(3));
    check("mechanical part, 16 blocks of 150", &n, &a, 0.03);
    assert_eq!(a.tets, b.tets);
    assert_eq!(a.nodes, b.nodes);
    let s = &a.stats;
    assert!(s.front_rounds * 8 < s.front_tets, "16 blocks, so most rounds make 16 tets: {s:?}");
    assert!(s.repicked > 0, "{s:?}");
}

#[test]
fn flips_reduce_slivers_and_keep_the_boundary() {
    let (g, n) = packed(&shapes::l_bracket(), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 1500 });
    let raw = tetrahedralize(&g, &n, &TetOptions { flips: false, ..TetOptions::default() }).unwrap();
    let flipped = tetrahedralize(&g, &n, &TetOptions::default()).unwrap();
    check("L-bracket, no flips", &n, &raw, 1.0);
    check("L-bracket, flips", &n, &flipped, 0.03);
    assert_eq!(raw.boundary, flipped.boundary);
    let (r, f) = (raw.radius_ratios(), flipped.radius_ratios());
    assert!(f.above_7 < r.above_7, "flips: {} -> {} tets above 7", r.above_7, f.above_7);
    assert!(flipped.stats.flips_32 + flipped.stats.flips_44 + flipped.stats.flips_23 > 0);
}

#[test]
fn lattice_cubes_split_into_five_or_six_tets() {
    // An exact lattice is the fully co-spherical case: with the symbolic
    // tie-break every unit cube holds 5 or 6 tets of its own corners, no
    // sliver anywhere, and no flips are needed.
    let (g, n) = lattice_cube(5, 0.0);
    let m = tetrahedralize(&g, &n, &TetOptions { flips: false, ..TetOptions::default() }).unwrap();
    check("exact lattice", &n, &m, 0.0);
    let mut per_cube = std::collections::HashMap::<[i64; 3], usize>::new();
    for t in &m.tets {
        let c = t.iter().map(|&i| m.nodes[i as usize]).fold(DVec3::ZERO, |a, p| a + p) / 4.0;
        let cube = c.floor();
        for &i in t {
            let p = m.nodes[i as usize] - cube;
            assert!(p.min_element() >= 0.0 && p.max_element() <= 1.0, "a tet leaves its cube");
        }
        *per_cube.entry([cube.x as i64, cube.y as i64, cube.z as i64]).or_default() += 1;
    }
    assert_eq!(per_cube.len(), 64);
    assert!(per_cube.values().all(|&k| k == 5 || k == 6), "{per_cube:?}");
    assert!(m.radius_ratios().max < 4.9);
}

#[test]
fn a_missing_corner_node_is_a_clear_error() {
    let (g, mut n) = packed(&shapes::cuboid(DVec3::ZERO, DVec3::new(3.0, 2.0, 2.0)), DirectionSpec::Boundary, SizeSpec::Uniform(1.0));
    let k = n.place.iter().position(|p| matches!(p, NodePlace::Corner(_))).unwrap();
    n.place[k] = NodePlace::Interior;
    match tetrahedralize(&g, &n, &TetOptions::default()) {
        Err(e @ TetError::MissingCorner { .. }) => assert!(e.to_string().contains("corner")),
        other => panic!("expected a missing-corner error, got {:?}", other.map(|m| m.tets.len())),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), .. ProptestConfig::default() })]
    /// Random boxes, sizes, frames and front blocks: the mesher returns a
    /// valid mesh.
    #[test]
    fn random_boxes_mesh_validly(
        ex in 1.5f64..5.0, ey in 1.5f64..5.0, ez in 1.0f64..3.0,
        d in 0.35f64..0.8,
        angle in 0.0f64..1.5,
        boundary in proptest::bool::ANY,
        front_block_nodes in prop_oneof![Just(0usize), 10usize..120],
        front_max_blocks in 1usize..17,
    ) {
        let soup = shapes::cuboid(DVec3::ZERO, DVec3::new(ex, ey, ez));
        let direction = if boundary {
            DirectionSpec::Boundary
        } else {
            DirectionSpec::Global { u: DVec3::new(angle.cos(), angle.sin(), 0.0), v: DVec3::new(-angle.sin(), angle.cos(), 0.3) }
        };
        let (g, n) = packed(&soup, direction, SizeSpec::Uniform(d));
        let m = tetrahedralize(&g, &n, &TetOptions { front_block_nodes, front_max_blocks, ..TetOptions::default() });
        prop_assert!(m.is_ok(), "{:?}", m.err());
        let m = m.unwrap();
        prop_assert!(validate(&m).ok());
    }
}

/// Without interior nodes the front must close the volume from the
/// boundary nodes alone: large, badly shaped cavities, the hard case for an
/// advancing front. Six parts at two sizes: each a valid mesh of exactly
/// the boundary nodes (before the coplanar-overlap test of
/// `lies_on_boundary`, faces of a boss's or hole's rim in the plate's
/// plane were refused and the front could stall).
#[test]
fn boundary_nodes_alone_mesh_validly() {
    let parts = [
        shapes::cuboid(DVec3::ZERO, DVec3::new(4.0, 3.0, 2.0)),
        shapes::l_bracket(),
        shapes::MechanicalPart::default().soup(),
        shapes::sphere(DVec3::ZERO, 3.0, 3),
        shapes::torus(4.0, 1.5, 48, 24),
        shapes::plate_with_hole(5.0, 2.0, 2.0, 32),
    ];
    for soup in &parts {
        for nodes in [600, 5000] {
            let (g, n) = packed(soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes });
            let keep: Vec<usize> = (0..n.x.len()).filter(|&i| n.place[i] != NodePlace::Interior).collect();
            let only = MeshNodes {
                x: keep.iter().map(|&i| n.x[i]).collect(),
                size: keep.iter().map(|&i| n.size[i]).collect(),
                place: keep.iter().map(|&i| n.place[i]).collect(),
            };
            let name = format!("{} at {nodes}, boundary nodes only", soup.name);
            let m = tetrahedralize(&g, &only, &TetOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
            check(&name, &only, &m, 1.0);
        }
    }
}

/// Schönhardt's twisted prism cannot be split into tets without a new
/// vertex: the front must stall and recover by inserting a node (counted),
/// and still give a valid mesh. Its untwisted-diagonal twin needs none.
#[test]
fn schonhardt_prism_needs_and_gets_an_inserted_node() {
    for reflex in [true, false] {
        let ring = |z: f64, twist: f64| -> Vec<DVec3> {
            (0..3)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 3.0 + twist;
                    DVec3::new(a.cos(), a.sin(), z)
                })
                .collect()
        };
        let (a, b) = (ring(0.0, 0.0), ring(1.5, 0.5));
        let mut soup = TriangleSoup::named(if reflex { "schonhardt" } else { "twisted prism" });
        // With the twist, the diagonals a[j]-b[i] are reflex (Schönhardt);
        // the diagonals a[i]-b[j] leave a tetrahedralisable prism.
        let mut tri = |p: DVec3, q: DVec3, r: DVec3| soup.push(p, q, r);
        tri(a[0], a[2], a[1]);
        tri(b[0], b[1], b[2]);
        for i in 0..3 {
            let j = (i + 1) % 3;
            if reflex {
                tri(a[i], a[j], b[j]);
                tri(a[i], b[j], b[i]);
            } else {
                tri(a[i], a[j], b[i]);
                tri(a[j], b[j], b[i]);
            }
        }
        let g = Geometry::from_soup(&soup, &GeometryOptions::default()).unwrap();
        // Nodes: the six corners only.
        let mut n = MeshNodes::default();
        for &v in &g.features.corners {
            n.x.push(g.surface.vertices[v as usize]);
            n.size.push(1.0);
            n.place.push(NodePlace::Corner(v));
        }
        assert_eq!(n.x.len(), 6, "every vertex is a corner");
        let m = tetrahedralize(&g, &n, &TetOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", soup.name));
        let v = validate(&m);
        assert!(v.ok(), "{}: {}", soup.name, v.summary());
        eprintln!("{}: {} tets, {:?}", soup.name, m.tets.len(), m.stats);
        if reflex {
            assert!(m.stats.inserted_nodes >= 1 && m.stats.postponed > 0, "{:?}", m.stats);
            assert_eq!(m.nodes.len(), 6 + m.stats.inserted_nodes);
        } else {
            assert_eq!(m.stats.inserted_nodes, 0);
            assert!(m.tets.len() >= 3);
        }
    }
}

/// Regression: on this faceted sphere (smooth boundary field, 4000 nodes)
/// the front used to dead-end in voids near the surface: picks whose
/// circumsphere reached past the search ball were taken unverified (and
/// flat all-boundary Delaunay tets skipped), so the front left the
/// Delaunay tetrahedralization. Every pick is now verified over the part
/// of its circumsphere on the unmeshed side, and the boundary is
/// Delaunay-conforming (`tetmesh::conform`), so the front is plain gift
/// wrapping: no backtracking, no inserted node.
#[test]
fn sphere_that_needed_backtracking_meshes_by_gift_wrapping() {
    let (g, n) = packed(&shapes::sphere(DVec3::ZERO, 3.0, 4), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 4000 });
    let b = hexpack::tetmesh::surface::triangulate_boundary(&g, &n).unwrap();
    let c = hexpack::tetmesh::conform::encroaching_nodes(&n.x, &n.place, &n.size, &b.triangles);
    assert_eq!((c.by_removal, c.by_boundary), (0, 0), "the boundary triangulation is Delaunay-conforming");
    let m = tetrahedralize(&g, &n, &TetOptions::default()).unwrap();
    check("sphere 4000", &n, &m, 0.03);
    assert_eq!((m.stats.backtracked_tets, m.stats.inserted_nodes), (0, 0), "{:?}", m.stats);
}

/// The mechanical part with a nearly empty interior: its boundary nodes at
/// about 20 000 nodes and one interior node in 30 (found 2026-12-15 with
/// `interior_spacing` 1.0, which then left about 5 100 nodes, almost all
/// on the boundary; the seeding no longer reads that option). The front
/// used to stall: inside the boss on the plate, the Delaunay tets from the
/// rim of the boss's base (curve 12, a circle in the plate's plane z = 5.5)
/// down to the bottom face have faces of three rim nodes. Those lie in the
/// plate's plane, so the test against faces lying on the boundary refused
/// them, though they cross the boss beside the plate's triangles; the test
/// now asks for an overlap with the coplanar boundary triangle, not only
/// the plane.
#[test]
fn nearly_empty_interior_meshes_validly() {
    let g = Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Auto { nodes: 20000 });
    let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
    let all = MeshNodes::from_packing(&p);
    let mut seen = 0;
    let keep: Vec<usize> = (0..all.x.len())
        .filter(|&i| {
            if all.place[i] != NodePlace::Interior {
                return true;
            }
            seen += 1;
            seen % 30 == 0
        })
        .collect();
    let nodes = MeshNodes {
        x: keep.iter().map(|&i| all.x[i]).collect(),
        size: keep.iter().map(|&i| all.size[i]).collect(),
        place: keep.iter().map(|&i| all.place[i]).collect(),
    };
    let interior = nodes.place.iter().filter(|p| **p == NodePlace::Interior).count();
    assert!(interior > 0 && interior * 10 < nodes.x.len(), "{interior} interior nodes of {}", nodes.x.len());
    let m = tetrahedralize(&g, &nodes, &TetOptions::default()).unwrap();
    check("nearly empty interior", &nodes, &m, 1.0);
}

/// The Delaunay kernel and the advancing front make the same mesh: the
/// same tets before the flips and, both put in canonical order, the same
/// mesh after them, bit for bit; on exact and jittered lattice cubes
/// (co-spherical and co-planar nodes everywhere) and on packed parts of
/// every kind, curved, concave and with a hole (the mechanical part at
/// 2 000 nodes is the demo's). The kernel makes every one of them; where
/// boundary triangles are missing from the Delaunay mesh (the sphere and
/// the torus) the front fills the cavities, and the mesh is still the
/// whole-part front's, except where the cavities' front must insert a node
/// that the whole part's front does without: one case of these (the torus
/// at 2 000 nodes), whose mesh is valid with one node more.
#[test]
fn delaunay_kernel_makes_the_fronts_mesh() {
    use hexpack::tetmesh::TetAlgorithm;
    let mut cases: Vec<(String, Geometry, MeshNodes)> = Vec::new();
    for (k, jitter) in [(4, 0.0), (7, 0.0), (6, 0.2), (9, 0.1)] {
        let (g, n) = lattice_cube(k, jitter);
        cases.push((format!("lattice {k} jitter {jitter}"), g, n));
    }
    let parts = [
        shapes::MechanicalPart::default().soup(),
        shapes::l_bracket(),
        shapes::sphere(DVec3::ZERO, 3.0, 3),
        shapes::torus(4.0, 1.5, 48, 24),
        shapes::plate_with_hole(5.0, 2.0, 2.0, 32),
    ];
    // Three sizes: which packings leave boundary triangles out of the
    // Delaunay mesh moves with every change to the packing (at 67238bf none
    // of 300 and 2 000 nodes did; at 700 the torus and the plate do), and
    // the cavities must be exercised.
    for soup in &parts {
        for nodes in [300, 700, 2000] {
            let (g, n) = packed(soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes });
            cases.push((format!("{} {nodes}", soup.name), g, n));
        }
    }
    let (mut kernel_made, mut with_cavities, mut steiner) = (0, 0, 0);
    for (name, g, n) in &cases {
        for flips in [false, true] {
            let front = tetrahedralize(g, n, &TetOptions { flips, algorithm: TetAlgorithm::Front, ..TetOptions::default() }).unwrap();
            let kernel = tetrahedralize(g, n, &TetOptions { flips, algorithm: TetAlgorithm::Delaunay, ..TetOptions::default() }).unwrap();
            eprintln!(
                "{name}, flips {flips}: {} tets, kernel fallback {:?}, cavities: {} missing, {} cut, {} tets",
                front.tets.len(),
                kernel.stats.delaunay_fallback,
                kernel.stats.boundary_not_delaunay,
                kernel.stats.cavity_cut,
                kernel.stats.cavity_tets
            );
            assert!(validate(&kernel).ok(), "{name}");
            if kernel.stats.delaunay_fallback.is_none() {
                kernel_made += !flips as usize;
                with_cavities += (!flips && kernel.stats.cavity_tets > 0) as usize;
                if kernel.stats.inserted_nodes > front.stats.inserted_nodes {
                    // The cavities' front needed a node that the whole
                    // part's front did without (the torus at 2 000 nodes):
                    // a valid mesh (checked above) of one node more, not
                    // the front's.
                    steiner += !flips as usize;
                    assert_eq!(kernel.nodes.len(), n.x.len() + kernel.stats.inserted_nodes, "{name}");
                    continue;
                }
                assert!(front.tets == kernel.tets, "{name}, flips {flips}: the kernel's tets differ from the front's");
                assert!(front.neighbours == kernel.neighbours, "{name}, flips {flips}");
            }
        }
    }
    // Every case, those with boundary triangles missing from the Delaunay
    // mesh too (the front fills their cavities).
    assert_eq!(kernel_made, cases.len(), "the kernel made {kernel_made} of {} meshes", cases.len());
    assert!(with_cavities > 0, "no case had cavities for the front");
    assert!(steiner <= 1, "{steiner} cases where the cavities' front inserted nodes the whole front did not");
}

/// The kernel's parallel passes make the mesh its sequential insertion
/// makes (the Delaunay mesh under the perturbation is unique), on an exact
/// lattice (ties everywhere) and a jittered one, large enough for the
/// passes to run.
#[test]
fn delaunay_kernel_is_the_same_on_any_thread_count() {
    use hexpack::tetmesh::delaunay;
    for jitter in [0.0, 0.15] {
        let (_, n) = lattice_cube(40, jitter);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut t = pool.install(|| delaunay::tetrahedralize(&n.x)).unwrap();
            eprintln!("jitter {jitter}, {threads} threads: {:?}", t.stats);
            // Most nodes in parallel passes on 2 or 3 threads; a third on
            // 8 (small ranges on 64 000 nodes wait more at their boundaries).
            let share = if threads > 3 { 3 } else { 2 };
            if threads > 1 {
                assert!(t.stats.parallel_nodes * share > n.x.len(), "{threads} threads: {:?}", t.stats);
            }
            hexpack::tetmesh::canonical::canonical(&mut t.tets, &mut Vec::new(), &n.x);
            t.tets
        };
        let one = run(1);
        assert!(one.len() > 5 * n.x.len(), "{} tets", one.len());
        for threads in [2, 3, 8] {
            assert!(run(threads) == one, "jitter {jitter}, {threads} threads");
        }
    }
}
