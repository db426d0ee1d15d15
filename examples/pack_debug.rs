use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{Geometry, GeometryOptions};
use hexpack::packing::{pack, PackOptions};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let g = Geometry::load(std::path::Path::new(&a[1]), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &&a[2].parse::<DirectionSpec>().unwrap(), &SizeSpec::Auto { nodes: 2000 });
    let p = pack(&g, &field, &PackOptions::default(), &mut |_| {});
    let q = g.query();
    let mut pairs = Vec::new();
    for i in 0..p.cells.len() {
        for j in i + 1..p.cells.len() {
            let d = p.cells[i].x.distance(p.cells[j].x) / p.cells[i].size;
            if d < 0.5 {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (d, i, j) in pairs.iter().take(15) {
        let (a, b) = (&p.cells[*i], &p.cells[*j]);
        println!("{d:.3}: {:?} ({:.2},{:.2},{:.2}) wall {:.2} | {:?} ({:.2},{:.2},{:.2}) wall {:.2}", a.kind, a.x.x, a.x.y, a.x.z, q.closest(a.x).distance / a.size, b.kind, b.x.x, b.x.y, b.x.z, q.closest(b.x).distance / b.size);
    }
    println!("{} pairs < 0.5 d", pairs.len());
}
