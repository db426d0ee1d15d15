//! Known bugs, found 2026-12-15 while trying `PackOptions::interior_spacing`
//! away from its default; each test states what should hold and fails
//! today. Ignored so CI stays green: run them with `cargo test --release
//! --test known_bugs -- --ignored`.

use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use hexpack::hexdom::HexDomOptions;
use hexpack::mesher::{mesh, MeshOptions};
use hexpack::packing::{pack, PackOptions};
use hexpack::tetmesh::{conform, surface, tetrahedralize, MeshNodes, TetOptions};

/// With `interior_spacing` 1.0 interior growth is blocked by ties at
/// exactly d, so the interior is nearly empty (about 5 100 nodes, almost
/// all on the boundary). Every boundary triangle is Delaunay-conforming,
/// yet the advancing front stalls (`FrontStalled` near the top face after
/// 10 inserted nodes): the front should mesh any node set with a conforming
/// boundary.
#[test]
#[ignore = "known bug: the front stalls on a nearly empty interior"]
fn front_meshes_a_nearly_empty_interior() {
    let g = Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Auto { nodes: 20000 });
    let p = pack(&g, &field, &PackOptions { interior_spacing: 1.0, ..PackOptions::default() }, &mut |_| {}).unwrap();
    let nodes = MeshNodes::from_packing(&p);
    let b = surface::triangulate_boundary(&g, &nodes).unwrap();
    let c = conform::encroaching_nodes(&nodes.x, &nodes.place, &nodes.size, &b.triangles);
    assert_eq!(c.conforming, b.triangles.len(), "the boundary is Delaunay-conforming");
    tetrahedralize(&g, &nodes, &TetOptions::default()).unwrap();
}

/// The coarse torus of tests/hexdom.rs with `interior_spacing` 0.87 and
/// `--conforming`: the pyramid conversion leaves two open tet faces and
/// two boundary facets of no element (the final check catches it and
/// `mesh` returns `Invalid`).
#[test]
#[ignore = "known bug: the conforming conversion leaves a hole on the coarse torus"]
fn conforming_torus_with_interior_spacing_0_87_is_valid() {
    let g = Geometry::from_soup(&shapes::torus(4.0, 1.5, 64, 32), &GeometryOptions::default()).unwrap();
    let opts = MeshOptions {
        direction: DirectionSpec::Boundary,
        size: SizeSpec::Auto { nodes: 700 },
        pack: PackOptions { interior_spacing: 0.87, ..PackOptions::default() },
        hexdom: HexDomOptions { conforming: true, ..HexDomOptions::default() },
        ..MeshOptions::default()
    };
    mesh(&g, &opts, &mut |_| {}).unwrap();
}
