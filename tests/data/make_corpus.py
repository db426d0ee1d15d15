#!/usr/bin/env python3
"""Writes the malformed-input corpus in tests/data/bad/ and the valid odd
inputs in tests/data/ (inside-out cube, cube with a void). Run from the repo
root; the files are committed, this script documents how they were made."""
import math
import os
import struct

BAD = "tests/data/bad"
GOOD = "tests/data"

CUBE_V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
# Outward (counter-clockwise seen from outside), two triangles per face.
CUBE_F = [
    (0, 2, 1), (0, 3, 2),  # z = 0
    (4, 5, 6), (4, 6, 7),  # z = 1
    (0, 1, 5), (0, 5, 4),  # y = 0
    (2, 3, 7), (2, 7, 6),  # y = 1
    (1, 2, 6), (1, 6, 5),  # x = 1
    (3, 0, 4), (3, 4, 7),  # x = 0
]


def cube(offset=(0, 0, 0), scale=1.0, flip=False):
    tris = []
    for f in CUBE_F:
        pts = [tuple(o + scale * c for o, c in zip(offset, CUBE_V[i])) for i in f]
        if flip:
            pts = [pts[0], pts[2], pts[1]]
        tris.append(pts)
    return tris


def ascii_stl(tris, name="part"):
    out = [f"solid {name}"]
    for t in tris:
        out.append("  facet normal 0 0 0")
        out.append("    outer loop")
        for p in t:
            out.append("      vertex " + " ".join(str(c) for c in p))
        out.append("    endloop")
        out.append("  endfacet")
    out.append(f"endsolid {name}")
    return "\n".join(out) + "\n"


def binary_stl(tris, declared=None, header=b"hexpack test corpus"):
    data = header.ljust(80, b" ")
    data += struct.pack("<I", len(tris) if declared is None else declared)
    for t in tris:
        data += struct.pack("<3f", 0, 0, 0)
        for p in t:
            data += struct.pack("<3f", *p)
        data += b"\0\0"
    return data


def write(path, content):
    mode = "wb" if isinstance(content, bytes) else "w"
    with open(path, mode) as f:
        f.write(content)


def main():
    os.makedirs(BAD, exist_ok=True)
    c = cube()
    write(f"{BAD}/empty.stl", b"")
    write(f"{BAD}/short_header.stl", b"\x01\x02binary junk" * 3)
    write(f"{BAD}/truncated_binary.stl", binary_stl(c)[: 84 + 50 * 5 + 17])
    write(f"{BAD}/count_mismatch.stl", binary_stl(c, declared=2))
    write(f"{BAD}/solid_header_truncated.stl", binary_stl(c, header=b"solid but binary \x00\x01\x02")[:300])
    text = ascii_stl(c)
    write(f"{BAD}/ascii_truncated.stl", text[: len(text) // 2])
    write(f"{BAD}/ascii_bad_keyword.stl", text.replace("vertex", "vertx", 1))
    write(f"{BAD}/ascii_bad_number.stl", text.replace("vertex 0.0 0.0 0.0", "vertex 0.0 0.0.0 0.0", 1))
    quad = ascii_stl(c).replace("    endloop", "      vertex 0 0 0\n    endloop", 1)
    write(f"{BAD}/ascii_quad_facet.stl", quad)
    nan = [list(t) for t in c]
    nan[4][1] = (1.0, float("nan"), 0.0)
    write(f"{BAD}/nan_coordinate.stl", ascii_stl(nan).replace("nan", "NaN"))
    inf = [list(t) for t in c]
    inf[7][2] = (float("inf"), 1.0, 1.0)
    write(f"{BAD}/inf_coordinate.stl", binary_stl(inf))
    write(f"{BAD}/no_triangles.stl", "solid nothing\nendsolid nothing\n")
    write(f"{BAD}/open_box.stl", ascii_stl(c[:-2]))
    # Two cubes sharing an edge: four triangles on each edge of the shared line.
    write(f"{BAD}/nonmanifold_edge.stl", binary_stl(cube() + cube(offset=(1, 1, 0))))
    # Two cubes sharing a corner only.
    write(f"{BAD}/nonmanifold_vertex.stl", binary_stl(cube() + cube(offset=(1, 1, 1))))
    write(f"{BAD}/degenerate_repeated.stl", ascii_stl(c + [[(0, 0, 0), (0, 0, 0), (1, 1, 1)]]))
    write(f"{BAD}/degenerate_collinear.stl", ascii_stl(c + [[(0, 0, 0), (0.5, 0.5, 0.5), (1, 1, 1)]]))
    flipped = c[:2] + [[t[0], t[2], t[1]] for t in c[2:4]] + c[4:]
    write(f"{BAD}/inconsistent_orientation.stl", ascii_stl(flipped))
    obj_v = "".join(f"v {x} {y} {z}\n" for x, y, z in CUBE_V)
    obj_f = "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in CUBE_F)
    write(f"{BAD}/obj_bad_index.obj", obj_v + obj_f.replace("f 1 3 2", "f 1 3 9", 1))
    write(f"{BAD}/obj_short_face.obj", obj_v + "f 1 2\n" + obj_f)
    write(f"{BAD}/obj_bad_number.obj", obj_v.replace("v 1 0 0", "v 1 abc 0", 1) + obj_f)
    write(f"{BAD}/obj_no_faces.obj", obj_v)
    # Two closed cubes passing through each other.
    write(f"{BAD}/intersecting_cubes.stl", binary_stl(cube() + cube(offset=(0.5, 0.5, 0.5))))
    # One shell whose top corner is pushed down through the bottom face.
    folded = [[(0.3, 0.3, -0.6) if p == (1.0, 1.0, 1.0) else p for p in tri] for tri in c]
    write(f"{BAD}/folded_cube.stl", ascii_stl(folded))
    write(f"{BAD}/unknown_format.ply", "ply\nformat ascii 1.0\nend_header\n")
    # Valid but odd inputs.
    write(f"{GOOD}/inside_out_cube.stl", ascii_stl(cube(flip=True), "inside_out"))
    outer = cube(scale=3.0)
    void = cube(offset=(1, 1, 1), scale=1.0, flip=True)
    write(f"{GOOD}/cube_with_void.stl", binary_stl(outer + void))
    wrong_void = cube(offset=(1, 1, 1), scale=1.0)
    write(f"{GOOD}/cube_with_misoriented_void.stl", binary_stl(outer + wrong_void))
    quads = obj_v + "".join(
        f"f {a} {b} {c} {d}\n"
        for a, b, c, d in [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (3, 4, 8, 7), (2, 3, 7, 6), (4, 1, 5, 8)]
    )
    write(f"{GOOD}/cube_quads.obj", quads)


if __name__ == "__main__":
    main()
