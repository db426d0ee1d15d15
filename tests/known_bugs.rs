//! Known bugs, found 2026-12-15 while trying `PackOptions::interior_spacing`
//! away from its default; each test states what should hold and fails
//! today (move it to its stage's tests once fixed). Ignored so CI stays green: run them with `cargo test --release
//! --test known_bugs -- --ignored`.

use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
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
