#!/usr/bin/env python3
"""Generate the multi-robot example cell: a long floor pan welded by three IRB 2400.

Python 3 standard library only (the box meshing and the exact mesh distance are the default
cell's, imported from ../default/gen_default_cell.py). World frame: z up, millimetres.
Run:  python3 cells/line/gen_line_cells.py
Writes cells/three-robot/ and cells/four-robot/ (cell.toml, workpiece.stl, joints.csv; the
URDF is the default cell's, copied). Exits non-zero if any check fails.
Also:  python3 cells/line/gen_line_cells.py --out DIR six-robot eight-robot
writes the larger benchmark cells (not shipped: 104 and 136 joints, three and four robots on
each side) to DIR/six-robot/ and DIR/eight-robot/.
"""
import math
import os
import shutil
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
CELLS = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(CELLS, "default"))
import gen_default_cell as g  # noqa: E402

T = 1.5            # sheet thickness, mm
Y = 380.0          # half width of the floor, mm
FLOOR_Z = 700.0
S = 1.0 / math.sqrt(2.0)

# name: (half length of the part mm, rib x positions, robots [(id, x mm, y mm, yaw rad)])
CELL_SPECS = {
    "three-robot": (1000.0, (-500.0, 0.0, 500.0), [
        ("r1", -600.0, -1200.0, math.pi / 2),
        ("r2", 600.0, -1200.0, math.pi / 2),
        ("r3", 0.0, 1200.0, -math.pi / 2),
    ]),
    "four-robot": (1250.0, (-750.0, -250.0, 250.0, 750.0), [
        ("r1", -700.0, -1200.0, math.pi / 2),
        ("r2", 700.0, -1200.0, math.pi / 2),
        ("r3", -700.0, 1200.0, -math.pi / 2),
        ("r4", 700.0, 1200.0, -math.pi / 2),
    ]),
}

# Benchmark cells, written only when named: robots facing each other along a longer pan.
BENCH_SPECS = {
    "six-robot": (1750.0, (-1250.0, -750.0, -250.0, 250.0, 750.0, 1250.0), [
        ("r%d" % (i + 1 + 3 * s), x, (2 * s - 1) * 1200.0, (1 - 2 * s) * math.pi / 2)
        for s in (0, 1) for i, x in enumerate((-1200.0, 0.0, 1200.0))
    ]),
    "eight-robot": (2250.0, (-1750.0, -1250.0, -750.0, -250.0, 250.0, 750.0, 1250.0, 1750.0), [
        ("r%d" % (i + 1 + 4 * s), x, (2 * s - 1) * 1200.0, (1 - 2 * s) * math.pi / 2)
        for s in (0, 1) for i, x in enumerate((-1650.0, -550.0, 550.0, 1650.0))
    ]),
}


def boxes(half, ribs):
    b = [("floor", (-half, half), (-Y, Y), (FLOOR_Z - T, FLOOR_Z))]
    for side, sgn in (("near", -1.0), ("far", 1.0)):
        def yr(a, c):
            lo, hi = sorted((sgn * a, sgn * c))
            return (lo, hi)
        b.append((side + "_wall", (-half, half), yr(Y, Y + T), (FLOOR_Z - T, FLOOR_Z + 100.0)))
        b.append((side + "_flange", (-half, half), yr(Y + T, Y + 31.5), (FLOOR_Z + 100.0 - T, FLOOR_Z + 100.0)))
    for i, x in enumerate(ribs):
        b.append(("rib_%d" % i, (x - 0.75, x + 0.75), (-Y, Y), (FLOOR_Z, FLOOR_Z + 80.0)))
    return b


def joints(half, ribs):
    edges = [-half] + list(ribs) + [half]
    bays = [(edges[i] + edges[i + 1]) / 2 for i in range(len(edges) - 1)]
    J = []
    for x in bays:
        for y in (-270.0, -120.0, 120.0, 270.0):
            J.append((x, y, FLOOR_Z, 0.0, 0.0, 1.0, "floor"))
    for x in bays:
        for dx in (-110.0, 110.0):
            J.append((x + dx, -Y, FLOOR_Z + 35.0, 0.0, S, S, "wall"))
            J.append((x + dx, Y, FLOOR_Z + 35.0, 0.0, -S, S, "wall"))
    for x in ribs:
        for y in (-250.0, -100.0, 100.0, 250.0):
            J.append((x - 0.75 - 8.0, y, FLOOR_Z, -S, 0.0, S, "rib"))
            J.append((x + 0.75 + 8.0, y, FLOOR_Z, S, 0.0, S, "rib"))
    return [(i,) + j for i, j in enumerate(J, start=1)]


def write_cell(name, half, ribs, robots, root=CELLS):
    out = os.path.join(root, name)
    os.makedirs(out, exist_ok=True)
    tris = []
    for bname, xr, yr, zr in boxes(half, ribs):
        tris.extend(g.box_triangles(xr, yr, zr))
    tris = [(n, tuple(map(g.f32, a)), tuple(map(g.f32, b)), tuple(map(g.f32, c))) for n, a, b, c in tris]
    with open(os.path.join(out, "workpiece.stl"), "wb") as f:
        header = ("weldcell %s cell workpiece, long floor pan, unit mm, z up" % name).encode()
        f.write(header.ljust(80, b" ")[:80])
        f.write(struct.pack("<I", len(tris)))
        for n, a, b, c in tris:
            f.write(struct.pack("<12fH", *(n + a + b + c), 0))
    J = joints(half, ribs)
    for jid, x, y, z, ax, ay, az, grp in J:
        d_on = g.mesh_distance((x, y, z), tris)
        g.check(d_on <= 1e-3, "%s: joint %d not on the surface (%.4f mm)" % (name, jid, d_on))
        q = (x + 30.0 * ax, y + 30.0 * ay, z + 30.0 * az)
        g.check(g.mesh_distance(q, tris) >= 10.0, "%s: joint %d approach point too near the part" % (name, jid))
    with open(os.path.join(out, "joints.csv"), "w", encoding="utf-8", newline="\n") as f:
        f.write("# weldcell weld joints \u2014 unit: mm\n")
        f.write("# approach = unit vector pointing from the joint toward the gun (the gun comes in along -approach)\n")
        f.write("id,x,y,z,ax,ay,az,group\n")
        for jid, x, y, z, ax, ay, az, grp in J:
            f.write("%d,%.2f,%.2f,%.2f,%.7f,%.7f,%.7f,%s\n" % (jid, x, y, z, ax + 0.0, ay + 0.0, az + 0.0, grp))
    shutil.copyfile(os.path.join(CELLS, "default", "irb2400.urdf"), os.path.join(out, "irb2400.urdf"))
    with open(os.path.join(CELLS, "default", "cell.toml"), encoding="utf-8") as f:
        default = f.read()
    # The process, the workpiece, the joints and the torch as in the default cell.
    head = default[default.index("[process]"):default.index("[[robots]]")]
    toml = ["# weldcell %s cell: %d ABB IRB 2400 around a %.1f m floor pan." % (name, len(robots), 2 * half / 1000),
            "# Generated by cells/line/gen_line_cells.py; units as in the default cell.",
            "format = 1", 'name = "%s"' % name, "", head.rstrip(), ""]
    for rid, x, y, yaw in robots:
        toml += ["[[robots]]", 'id = "%s"' % rid, 'urdf = "irb2400.urdf"',
                 "base = { xyz = [%.3f, %.3f, 0.0], rpy = [0.0, 0.0, %r] }" % (x / 1000, y / 1000, yaw),
                 'tool = "gtaw"', "home_deg = [0.0, -20.0, 10.0, 0.0, 80.0, 0.0]", ""]
    with open(os.path.join(out, "cell.toml"), "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(toml))
    print("%s: %d triangles, %d joints, %d robots" % (name, len(tris), len(J), len(robots)))


def main():
    args = sys.argv[1:]
    root = CELLS
    if args[:1] == ["--out"]:
        g.check(len(args) >= 2, "--out needs a directory")
        root, args = args[1], args[2:]
    specs = dict(CELL_SPECS, **BENCH_SPECS)
    for name in args:
        g.check(name in specs, "unknown cell '%s' (known: %s)" % (name, ", ".join(specs)))
    for name in args or list(CELL_SPECS):
        half, ribs, robots = specs[name]
        write_cell(name, half, ribs, robots, root)
    print("all checks passed")


if __name__ == "__main__":
    main()
