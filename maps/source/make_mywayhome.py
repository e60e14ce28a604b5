#!/usr/bin/env python3
"""Convert ViZDoom MyWayHome's rasterisation (mywayhome_grid16.txt, '#' wall, anything else
floor) and geometry (mywayhome_geometry.json: spots, goal, sector boxes) into gpucur's map
format: maps/mywayhome.map. Run once from the repository root:

    python3 maps/source/make_mywayhome.py > maps/mywayhome.map

The test `maze::map_mywayhome_matches_source` re-checks the committed map against these files.
"""
import json, os

here = os.path.dirname(os.path.abspath(__file__))
geo = json.load(open(os.path.join(here, "mywayhome_geometry.json")))
lines = open(os.path.join(here, "mywayhome_grid16.txt")).read().split("\n")
# The second block ("-- without path --") has the plain layout.
start = lines.index("-- without path --") + 1
rows = [l for l in lines[start:start + geo["grid16"]["rows"]]]
assert len(rows) == 52 and all(len(r) == 60 for r in rows)
x0, y0 = geo["bbox"]["xmin"], geo["bbox"]["ymax"]

ROOM_TEX = ["brick", "stone", "panel", "tile", "wood", "marble", "metal", "rock", "grate"]
def letter(s):
    return chr(ord("A") + s) if s < 9 else chr(ord("a") + s - 9)

boxes = geo["sectors_bbox"]
out = []
out.append("# MyWayHome (ViZDoom 1.3.2, my_way_home.wad MAP01), converted by")
out.append("# maps/source/make_mywayhome.py from mywayhome_grid16.txt + mywayhome_geometry.json.")
out.append("# Areas: the Doom sector whose bounding box holds the cell centre; sectors 0..8 are")
out.append("# the nine rooms, the others corridors (sector 16 is the L-shaped dead end).")
out.append("name mywayhome")
out.append("origin %d %d" % (x0, y0))
out.append("cell 16")
for s, bx0, bx1, by0, by1 in boxes:
    kind = "room" if s < 9 else "corridor"
    tex = ROOM_TEX[s] if s < 9 else "concrete"
    out.append("area %s %s%d %s %s" % (letter(s), "room" if s < 9 else "hall", s, kind, tex))
out.append("grid")
for r, row in enumerate(rows):
    cy = y0 - 16 * r - 8
    line = ""
    for c, ch in enumerate(row):
        if ch == "#":
            line += "#"
            continue
        cx = x0 + 16 * c + 8
        hits = [s for s, bx0, bx1, by0, by1 in boxes if bx0 < cx < bx1 and by0 < cy < by1]
        assert len(hits) == 1, (r, c, hits)
        line += letter(hits[0])
    out.append(line)
out.append("end")
for sp in geo["spots"]:
    out.append("spot %d %s %s 0" % (sp["spot_tid"], repr(sp["x"]), repr(sp["y"])))
g = geo["goal_green_armor"]
out.append("goal %d %d" % (g[0], g[1]))
out.append("task dense spots=10..26 heading=0..360")
out.append("task sparse spots=10 heading=0..0")
out.append("task very-sparse spots=15 heading=180..180")
print("\n".join(out))
