#!/usr/bin/env python3
"""An independent check of a mesh file (MeshLab through pymeshlab, and trimesh), for the tests
of `handclay clay check`: one JSON line with the triangles, the self-intersecting ones, whether
the mesh is watertight and consistently wound, and its volume."""
import json
import sys

import numpy as np
import pymeshlab
import trimesh

from exact_intersections import confirmed


def main(path):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    ms.compute_selection_by_self_intersections_per_face()
    m = ms.current_mesh()
    t = trimesh.load(path, force="mesh", process=True)
    flagged = [int(i) for i in np.where(m.face_selection_array())[0]]
    print(json.dumps({
        "triangles": m.face_number(),
        "self_intersecting": m.selected_face_number(),
        # MeshLab's flagged triangles that cross another in exact arithmetic (its float test
        # also flags coplanar neighbours that only touch).
        "self_intersecting_exact": confirmed(m.vertex_matrix(), m.face_matrix(), flagged),
        "watertight": bool(t.is_watertight),
        "winding_consistent": bool(t.is_winding_consistent),
        "volume": float(t.volume),
    }))


if __name__ == "__main__":
    main(sys.argv[1])
