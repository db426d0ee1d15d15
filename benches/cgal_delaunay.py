#!/usr/bin/env python3
"""CGAL's Delaunay_triangulation_3 on the points of a file, timed: the
peer the tet bench compares hexpack's Delaunay kernel with (one thread,
CGAL's own spatially sorted insertion of the whole range).

usage: cgal_delaunay.py POINTS.f64  (x y z triples, little-endian f64)
prints: `cgal: N points, T finite tets in S s` (S the insertion alone)
"""
import struct
import sys
import time

from CGAL.CGAL_Kernel import Point_3
from CGAL.CGAL_Triangulation_3 import Delaunay_triangulation_3

raw = open(sys.argv[1], "rb").read()
n = len(raw) // 24
xyz = struct.unpack(f"<{3 * n}d", raw)
points = [Point_3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]) for i in range(n)]
t = Delaunay_triangulation_3()
start = time.perf_counter()
t.insert(points)
seconds = time.perf_counter() - start
print(f"cgal: {n} points, {t.number_of_finite_cells()} finite tets in {seconds:.3f} s")
