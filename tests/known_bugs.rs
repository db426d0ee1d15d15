//! Known bugs, found 2026-12-15 while trying `PackOptions::interior_spacing`
//! away from its default; each test states what should hold and fails
//! today (move it to its stage's tests once fixed: the turned-box stall is
//! now `tests/tetmesh.rs`'s `turned_box_meshes_validly`). Ignored so CI stays green: run them with `cargo test --release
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
///
/// Diagnosis (2026-12-15, a debug dump of the waiting faces when the front
/// first gets stuck, before any node is inserted): 172 faces wait. They are
/// interior front faces from two nodes of curve 12 (the circle of radius
/// 4.5 at z = 5.5, the rim of the top face) down to a node of patch 5 at
/// z = 0. For each, the verified Delaunay apex is another rim node, and the
/// tet would have a face of three rim nodes in the top face's plane that is
/// not one of its boundary triangles (`lies_on_boundary`), so it is
/// refused, and with no interior nodes nothing else closes the face. So
/// the Delaunay tets the front builds do not contain the top face's
/// triangulation: the rim nodes are nearly co-circular, and the top
/// patch's triangulator decides in-circle on coordinates projected into a
/// tangent plane (rounded) while the front decides in-sphere on the
/// original coordinates, so the two can split the same near-co-circular
/// quads differently (or the conformity check accepts ties the in-sphere
/// breaks the other way). Tried without effect: widening the front's
/// candidate search past 5.2 h when nothing is found; turning off the
/// all-boundary sliver rule; deciding the surface triangulator's in-circle
/// with the exact 3D in-sphere (an apex off the plane, the front's
/// tie-break) wherever the four nodes are exactly coplanar. So the rim
/// nodes are likely not exactly coplanar, or the front's tets left the
/// Delaunay tetrahedralization earlier. Later (same day): the rim nodes
/// lie on one circle, so every sphere through three of them meets the top
/// plane in that circle and holds all the others on it: the waiting faces'
/// Delaunay apexes are ties broken symbolically, and the perturbed
/// tetrahedralization's top faces near the rim (three rim nodes, the
/// nearly collinear ears of the circle) are not the top face's Delaunay
/// triangles, which have a face node inside that circle.
/// Ruled out too: taking, when the Delaunay pick is refused, another
/// candidate exactly on its sphere (no candidate is: the rim nodes are on
/// the circle only to rounding, so the ties are near, not exact). Next: dump the first non-Delaunay
/// pick the front takes (a pick that is not the verified first one), and
/// check each top-face triangle against the 3D in-sphere of its
/// neighbours; or let the front flip a pair of nearly coplanar boundary
/// triangles of one patch to the diagonal its Delaunay tet wants.
/// 2026-12-20 (a trace of the recoveries when stuck): cone filling never
/// succeeds, and backtracking never runs: its victims are the tets with a
/// corner within 3 h of the first waiting face's centroid, but that face
/// (two rim nodes and a node of the bottom face, 5.5 apart) reaches 1.9 to
/// 3.7 from its centroid against 3 h = 1.7, so no tet qualifies; the ten
/// inserted nodes come from `insert_for`, which then finds no acceptable
/// point either. Widening the victim ball by the face's reach lets it
/// backtrack (2 729 tets the first time), but the re-meshing by quality
/// searches only 2 h (4 h when wide) around each face, short of the far
/// side of an empty interior, so it strands faces of the bottom patch and
/// each backtrack leaves more waiting (172 -> 1 693 -> 2 198 after four);
/// not landed. The front's search radii are scaled by the node sizes; on
/// an empty interior they would have to follow the gap to the far wall.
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
