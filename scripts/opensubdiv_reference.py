#!/usr/bin/env python3
"""Reference Catmull-Clark points from OpenSubdiv, through Blender's Subdivision Surface modifier
(bpy from PyPI; Blender evaluates the modifier with OpenSubdiv).

usage: python3 scripts/opensubdiv_reference.py IN.obj LEVELS OUT.txt

OUT.txt: one line per refined vertex, "x y z" (float32 precision, Blender's), in Blender's order.
handclay's tests compare against these as point sets (tests/fixtures/), since the two number
their refined vertices differently. Regenerate with: pip install bpy, then this script.
"""
import sys

import bpy


def main():
    src, levels, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    verts, faces = [], []
    for line in open(src):
        p = line.split()
        if not p:
            continue
        if p[0] == "v":
            verts.append(tuple(float(c) for c in p[1:4]))
        elif p[0] == "f":
            faces.append(tuple(int(i.split("/")[0]) - 1 for i in p[1:]))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mesh = bpy.data.meshes.new("m")
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    obj = bpy.data.objects.new("o", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mod = obj.modifiers.new("cc", "SUBSURF")
    mod.subdivision_type = "CATMULL_CLARK"
    mod.levels = levels
    mod.render_levels = levels
    mod.use_limit_surface = False  # refined control points, not the limit surface
    mod.use_creases = False
    mod.boundary_smooth = "ALL"
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg).to_mesh()
    with open(out, "w") as f:
        f.write(f"# OpenSubdiv (Blender {bpy.app.version_string} subsurf) {levels} levels of {src}\n")
        for v in ev.vertices:
            f.write(f"{v.co.x:.9g} {v.co.y:.9g} {v.co.z:.9g}\n")
    print(f"{len(ev.vertices)} vertices, {len(ev.polygons)} faces -> {out}")


main()
