//! Parts built in memory: the built-in demo part (the paper's mechanical part
//! with a cylindrical feature, with the dimensions of the public benchmark
//! geometry) and simple solids for tests (box, L-bracket, sphere, torus, plate
//! with a through-hole).
//!
//! All surfaces are closed, outward oriented, and share vertices bit-exactly.

use super::io::TriangleSoup;
use glam::{DVec2, DVec3};
use std::f64::consts::TAU;

/// Dimensions of the mechanical part: a square plate with a cylinder standing
/// on its top face, centred on the z axis.
#[derive(Clone, Copy, Debug)]
pub struct MechanicalPart {
    /// Half the plate side (the plate spans `[-half, half]` in x and y).
    pub half_width: f64,
    /// Plate thickness (z from 0).
    pub plate_height: f64,
    /// Cylinder radius.
    pub radius: f64,
    /// Height of the cylinder's top face.
    pub top: f64,
    /// Segments around the cylinder (a multiple of 8).
    pub segments: usize,
}

impl Default for MechanicalPart {
    /// The benchmark part: 22 x 22 x 5.5 plate, cylinder r 4.5 up to z 16.
    fn default() -> Self {
        Self { half_width: 11.0, plate_height: 5.5, radius: 4.5, top: 16.0, segments: 64 }
    }
}

impl MechanicalPart {
    /// Exact volume of the ideal solid (round cylinder).
    pub fn exact_volume(&self) -> f64 {
        let side = 2.0 * self.half_width;
        side * side * self.plate_height + std::f64::consts::PI * self.radius.powi(2) * (self.top - self.plate_height)
    }

    /// The triangulated surface.
    pub fn soup(&self) -> TriangleSoup {
        assert!(self.segments % 8 == 0 && self.segments >= 8, "segments must be a multiple of 8");
        let mut soup = TriangleSoup::named("<built-in mechanical part>");
        let n = self.segments;
        let (a, h, r, top) = (self.half_width, self.plate_height, self.radius, self.top);
        let circle = ring(r, n);
        let square = square_ring(a, n);
        let target = 1.0_f64.min(a / 8.0);
        // Top face of the plate: annulus between the circle and the square.
        let rings = ((a - r) / target).ceil().max(2.0) as usize;
        annulus(&mut soup, &circle, &square, rings, h, true);
        // Plate sides and bottom.
        plate_sides_and_bottom(&mut soup, a, 0.0, h, n, target);
        // Cylinder wall and top disk.
        let rows = ((top - h) / target).ceil().max(1.0) as usize;
        wall(&mut soup, &circle, h, top, rows, true);
        disk(&mut soup, r, n, top, true);
        soup
    }
}

/// Points of a regular `n`-gon of radius `r` (first point on +x).
fn ring(r: f64, n: usize) -> Vec<DVec2> {
    (0..n)
        .map(|k| {
            let t = TAU * k as f64 / n as f64;
            DVec2::new(r * t.cos(), r * t.sin())
        })
        .collect()
}

/// `tan(j * TAU / n)` for `j` in `-n/8..=n/8`, exactly odd and exactly +-1 at the ends.
fn tan_steps(n: usize) -> Vec<f64> {
    let m = (n / 8) as i64;
    (-m..=m)
        .map(|j| {
            if j.abs() == m {
                j.signum() as f64
            } else {
                let t = (TAU * j.unsigned_abs() as f64 / n as f64).tan();
                if j < 0 {
                    -t
                } else {
                    t
                }
            }
        })
        .collect()
}

/// The points where the rays of `ring(_, n)` cross the square `[-a, a]^2`.
fn square_ring(a: f64, n: usize) -> Vec<DVec2> {
    let m = n / 8;
    let tans = tan_steps(n);
    (0..n)
        .map(|k| {
            let shifted = (k + m) % n; // side s covers shifted in [2ms, 2m(s+1)]
            let s = shifted / (2 * m);
            let j = shifted - 2 * m * s; // 0..2m, with j = m at the side centre
            let t = tans[j];
            match s {
                0 => DVec2::new(a, a * t),
                1 => DVec2::new(-a * t, a),
                2 => DVec2::new(-a, -a * t),
                _ => DVec2::new(a * t, -a),
            }
        })
        .collect()
}

fn at(p: DVec2, z: f64) -> DVec3 {
    DVec3::new(p.x, p.y, z)
}

/// Adds a quad `a b c d` (counter-clockwise seen from outside) as two
/// triangles split along the shorter diagonal.
fn quad(soup: &mut TriangleSoup, a: DVec3, b: DVec3, c: DVec3, d: DVec3) {
    if a.distance_squared(c) <= b.distance_squared(d) {
        soup.push(a, b, c);
        soup.push(a, c, d);
    } else {
        soup.push(a, b, d);
        soup.push(b, c, d);
    }
}

/// Flat region between two closed rings of equal point count at height `z`,
/// facing +z when `up`.
fn annulus(soup: &mut TriangleSoup, inner: &[DVec2], outer: &[DVec2], rings: usize, z: f64, up: bool) {
    let n = inner.len();
    let pt = |i: usize, k: usize| {
        let k = k % n;
        if i == 0 {
            at(inner[k], z)
        } else if i == rings {
            at(outer[k], z)
        } else {
            at(inner[k] + (outer[k] - inner[k]) * (i as f64 / rings as f64), z)
        }
    };
    for i in 0..rings {
        for k in 0..n {
            let (a, b, c, d) = (pt(i, k), pt(i + 1, k), pt(i + 1, k + 1), pt(i, k + 1));
            if up {
                quad(soup, a, b, c, d);
            } else {
                quad(soup, a, d, c, b);
            }
        }
    }
}

/// Vertical wall through a closed ring from `z0` to `z1`, facing away from the
/// ring's centre when `outward`.
fn wall(soup: &mut TriangleSoup, ring: &[DVec2], z0: f64, z1: f64, rows: usize, outward: bool) {
    let n = ring.len();
    let z = |l: usize| if l == rows { z1 } else { z0 + (z1 - z0) * l as f64 / rows as f64 };
    for l in 0..rows {
        for k in 0..n {
            let (p, q) = (ring[k], ring[(k + 1) % n]);
            let (a, b, c, d) = (at(p, z(l)), at(q, z(l)), at(q, z(l + 1)), at(p, z(l + 1)));
            if outward {
                quad(soup, a, b, c, d);
            } else {
                quad(soup, a, d, c, b);
            }
        }
    }
}

/// Disk of radius `r` at height `z` whose rim is `ring(r, n)`; concentric
/// rings with `n / 4 * i` points keep triangles well shaped.
fn disk(soup: &mut TriangleSoup, r: f64, n: usize, z: f64, up: bool) {
    let levels = 4;
    let mut prev: Vec<DVec2> = vec![DVec2::ZERO];
    for i in 1..=levels {
        let cur = if i == levels { ring(r, n) } else { ring(r * i as f64 / levels as f64, n / levels * i) };
        stitch(soup, &prev, &cur, z, up);
        prev = cur;
    }
}

/// Triangulates between an inner ring (or a single centre point) and an
/// outer ring, both starting at angle 0, by merging their angles.
fn stitch(soup: &mut TriangleSoup, inner: &[DVec2], outer: &[DVec2], z: f64, up: bool) {
    let (n1, n2) = (inner.len(), outer.len());
    let mut emit = |a: DVec2, b: DVec2, c: DVec2| {
        if up {
            soup.push(at(a, z), at(b, z), at(c, z));
        } else {
            soup.push(at(a, z), at(c, z), at(b, z));
        }
    };
    if n1 == 1 {
        for k in 0..n2 {
            emit(inner[0], outer[k], outer[(k + 1) % n2]);
        }
        return;
    }
    let (mut i, mut j) = (0usize, 0usize);
    while i < n1 || j < n2 {
        let next_inner = (i + 1) as f64 / n1 as f64;
        let next_outer = (j + 1) as f64 / n2 as f64;
        if j < n2 && (i == n1 || next_outer <= next_inner) {
            emit(inner[i % n1], outer[j], outer[(j + 1) % n2]);
            j += 1;
        } else {
            emit(inner[i], outer[j % n2], inner[(i + 1) % n1]);
            i += 1;
        }
    }
}

/// The four sides and the bottom of a square plate `[-a, a]^2 x [z0, z1]`
/// whose top rim is `square_ring(a, n)`.
fn plate_sides_and_bottom(soup: &mut TriangleSoup, a: f64, z0: f64, z1: f64, n: usize, target: f64) {
    let square = square_ring(a, n);
    let rows = ((z1 - z0) / target).ceil().max(1.0) as usize;
    wall(soup, &square, z0, z1, rows, true);
    square_face(soup, a, n, z0, false);
}

/// A flat square `[-a, a]^2` at height `z` gridded on the tangent steps so its
/// rim matches `square_ring(a, n)`.
fn square_face(soup: &mut TriangleSoup, a: f64, n: usize, z: f64, up: bool) {
    let xs: Vec<f64> = tan_steps(n).iter().map(|t| a * t).collect();
    let m = xs.len();
    for i in 0..m - 1 {
        for j in 0..m - 1 {
            let p = |i: usize, j: usize| DVec3::new(xs[i], xs[j], z);
            let (p00, p10, p11, p01) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            if up {
                quad(soup, p00, p10, p11, p01);
            } else {
                quad(soup, p00, p01, p11, p10);
            }
        }
    }
}

/// A square plate `[-a, a]^2 x [0, h]` with a round through-hole of radius `r`
/// on the z axis.
pub fn plate_with_hole(a: f64, h: f64, r: f64, segments: usize) -> TriangleSoup {
    let mut soup = TriangleSoup::named("<built-in plate with hole>");
    let n = segments;
    let circle = ring(r, n);
    let square = square_ring(a, n);
    let target = (a - r) / 4.0;
    let rings = ((a - r) / target).ceil().max(2.0) as usize;
    annulus(&mut soup, &circle, &square, rings, h, true);
    annulus(&mut soup, &circle, &square, rings, 0.0, false);
    let rows = (h / target).ceil().max(1.0) as usize;
    wall(&mut soup, &square, 0.0, h, rows, true);
    wall(&mut soup, &circle, 0.0, h, rows, false);
    soup
}

/// Ear-clipping triangulation of a simple counter-clockwise polygon.
fn ear_clip(poly: &[DVec2]) -> Vec<[usize; 3]> {
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut idx: Vec<usize> = (0..poly.len()).collect();
    let mut out = Vec::new();
    while idx.len() > 3 {
        let m = idx.len();
        let mut clipped = false;
        for i in 0..m {
            let (ia, ib, ic) = (idx[(i + m - 1) % m], idx[i], idx[(i + 1) % m]);
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            if cross(a, b, c) <= 0.0 {
                continue;
            }
            let inside = idx.iter().any(|&j| {
                j != ia && j != ib && j != ic && {
                    let p = poly[j];
                    cross(a, b, p) >= 0.0 && cross(b, c, p) >= 0.0 && cross(c, a, p) >= 0.0
                }
            });
            if !inside {
                out.push([ia, ib, ic]);
                idx.remove(i);
                clipped = true;
                break;
            }
        }
        assert!(clipped, "polygon is not simple");
    }
    out.push([idx[0], idx[1], idx[2]]);
    out
}

/// A prism: the counter-clockwise polygon `profile` in the (x, z) plane
/// extruded along y from `y0` to `y1`.
pub fn extrude_xz(name: &str, profile: &[DVec2], y0: f64, y1: f64) -> TriangleSoup {
    let mut soup = TriangleSoup::named(name);
    let p3 = |p: DVec2, y: f64| DVec3::new(p.x, y, p.y);
    // Counter-clockwise in (x, z) is clockwise seen from +y, so the cap at y0
    // (facing -y) keeps the profile order and the cap at y1 reverses it.
    for [a, b, c] in ear_clip(profile) {
        soup.push(p3(profile[a], y0), p3(profile[b], y0), p3(profile[c], y0));
        soup.push(p3(profile[a], y1), p3(profile[c], y1), p3(profile[b], y1));
    }
    let n = profile.len();
    for k in 0..n {
        let (p, q) = (profile[k], profile[(k + 1) % n]);
        quad(&mut soup, p3(p, y0), p3(p, y1), p3(q, y1), p3(q, y0));
    }
    soup
}

/// An axis-aligned box.
pub fn cuboid(min: DVec3, max: DVec3) -> TriangleSoup {
    let profile = [DVec2::new(min.x, min.z), DVec2::new(max.x, min.z), DVec2::new(max.x, max.z), DVec2::new(min.x, max.z)];
    extrude_xz("<built-in box>", &profile, min.y, max.y)
}

/// The benchmark L-bracket: legs 15 x 10 x 3 and 3 x 10 x 12.87 (outer height).
pub fn l_bracket() -> TriangleSoup {
    let profile = [
        DVec2::new(0.0, 0.0),
        DVec2::new(15.0, 0.0),
        DVec2::new(15.0, 3.0),
        DVec2::new(3.0, 3.0),
        DVec2::new(3.0, 12.87),
        DVec2::new(0.0, 12.87),
    ];
    extrude_xz("<built-in L-bracket>", &profile, 0.0, 10.0)
}

/// A sphere: an icosahedron subdivided `levels` times and projected.
pub fn sphere(centre: DVec3, radius: f64, levels: u32) -> TriangleSoup {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<DVec3> = [
        (-1.0, g, 0.0),
        (1.0, g, 0.0),
        (-1.0, -g, 0.0),
        (1.0, -g, 0.0),
        (0.0, -1.0, g),
        (0.0, 1.0, g),
        (0.0, -1.0, -g),
        (0.0, 1.0, -g),
        (g, 0.0, -1.0),
        (g, 0.0, 1.0),
        (-g, 0.0, -1.0),
        (-g, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(faces.len() * 4);
        let mut midpoint = |a: usize, b: usize, verts: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                verts.push(((verts[a] + verts[b]) * 0.5).normalize());
                verts.len() - 1
            })
        };
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut verts);
            let bc = midpoint(b, c, &mut verts);
            let ca = midpoint(c, a, &mut verts);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let mut soup = TriangleSoup::named("<built-in sphere>");
    for [a, b, c] in faces {
        soup.push(centre + verts[a] * radius, centre + verts[b] * radius, centre + verts[c] * radius);
    }
    soup
}

/// A torus around the z axis: tube radius `minor` at distance `major`.
pub fn torus(major: f64, minor: f64, n_major: usize, n_minor: usize) -> TriangleSoup {
    let mut soup = TriangleSoup::named("<built-in torus>");
    let p = |i: usize, j: usize| {
        let u = TAU * (i % n_major) as f64 / n_major as f64;
        let v = TAU * (j % n_minor) as f64 / n_minor as f64;
        let rr = major + minor * v.cos();
        DVec3::new(rr * u.cos(), rr * u.sin(), minor * v.sin())
    };
    for i in 0..n_major {
        for j in 0..n_minor {
            quad(&mut soup, p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
        }
    }
    soup
}
