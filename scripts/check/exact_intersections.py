"""Exact re-test of triangles another checker flags as self-intersecting (for mesh_check.py).

MeshLab tests in floating point: triangles that meet a coplanar neighbour only at a shared vertex
or edge (flat stretches of a finely triangulated surface) can be flagged although they do not
cross. Here every flagged triangle is tested again, in exact rational arithmetic on the file's
own coordinates, against every triangle whose box meets its box: two triangles cross when they
share a point other than the vertices and the edge they have in common.
"""
from fractions import Fraction

import numpy as np


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _orient(a, b, c, d):
    """Sign of the volume of a, b, c, d."""
    v = _dot(_sub(b, a), _cross(_sub(c, a), _sub(d, a)))
    return (v > 0) - (v < 0)


def _segment_hits_triangle(a, b, t, skip):
    """Whether segment a-b meets triangle t at a point that is not in `skip` (shared vertices)."""
    p, q, r = t
    sa, sb = _orient(p, q, r, a), _orient(p, q, r, b)
    if sa == sb != 0 or (sa == 0 and sb == 0):
        return False  # one side, or coplanar (handled by the coplanar test)
    s1, s2, s3 = _orient(a, b, p, q), _orient(a, b, q, r), _orient(a, b, r, p)
    if (s1 < 0 or s2 < 0 or s3 < 0) and (s1 > 0 or s2 > 0 or s3 > 0):
        return False
    # The crossing point, exactly.
    n = _cross(_sub(q, p), _sub(r, p))
    den = _dot(n, _sub(b, a))
    s = _dot(n, _sub(p, a)) / den
    x = tuple(a[i] + s * (b[i] - a[i]) for i in range(3))
    return x not in skip


def _coplanar_overlap(t1, t2, shared):
    """Coplanar triangles: do they share area or cross beyond their shared vertices?"""
    n = _cross(_sub(t1[1], t1[0]), _sub(t1[2], t1[0]))
    drop = max(range(3), key=lambda i: abs(n[i]))
    keep = [i for i in range(3) if i != drop]
    p1 = [(v[keep[0]], v[keep[1]]) for v in t1]
    p2 = [(v[keep[0]], v[keep[1]]) for v in t2]

    def o2(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return (v > 0) - (v < 0)

    def inside(p, t):
        s = [o2(t[i], t[(i + 1) % 3], p) for i in range(3)]
        return all(x > 0 for x in s) or all(x < 0 for x in s)

    sh = {(v[keep[0]], v[keep[1]]) for v in shared}
    for i in range(3):
        a, b = p1[i], p1[(i + 1) % 3]
        for j in range(3):
            c, d = p2[j], p2[(j + 1) % 3]
            if len({a, b, c, d} & sh) > 0:
                continue
            if o2(a, b, c) * o2(a, b, d) < 0 and o2(c, d, a) * o2(c, d, b) < 0:
                return True
    return any(p not in sh and inside(p, p2) for p in p1) or any(
        p not in sh and inside(p, p1) for p in p2
    )


def crosses(t1, t2, i1, i2):
    """Triangles t1, t2 (exact coordinates) with vertex indices i1, i2."""
    shared_idx = set(i1) & set(i2)
    shared = [t1[k] for k in range(3) if i1[k] in shared_idx]
    skip = set(shared)
    n1 = _cross(_sub(t1[1], t1[0]), _sub(t1[2], t1[0]))
    if all(_dot(n1, _sub(v, t1[0])) == 0 for v in t2):
        return _coplanar_overlap(t1, t2, shared)
    if len(shared_idx) >= 2:
        return False  # non-coplanar, sharing an edge: they meet only along it
    for a, b in ((t1[0], t1[1]), (t1[1], t1[2]), (t1[2], t1[0])):
        if _segment_hits_triangle(a, b, t2, skip):
            return True
    for a, b in ((t2[0], t2[1]), (t2[1], t2[2]), (t2[2], t2[0])):
        if _segment_hits_triangle(a, b, t1, skip):
            return True
    return False


def confirmed(vertices, faces, flagged):
    """How many of the `flagged` faces cross some other face, exactly."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    lo = v[f].min(axis=1)
    hi = v[f].max(axis=1)
    exact = {}

    def pt(i):
        if i not in exact:
            exact[i] = tuple(Fraction(float(c)) for c in v[i])
        return exact[i]

    count = 0
    for a in flagged:
        near = np.where(np.all(lo <= hi[a], axis=1) & np.all(hi >= lo[a], axis=1))[0]
        ta = tuple(pt(i) for i in f[a])
        if any(
            b != a and crosses(ta, tuple(pt(i) for i in f[b]), tuple(f[a]), tuple(f[b]))
            for b in near
        ):
            count += 1
    return count
