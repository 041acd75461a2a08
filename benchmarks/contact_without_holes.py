"""Contact-aware transfer on sources without eye or mouth holes (issue 20, item 3).

Sources made from the sample data with their eye and mouth loops filled by triangles (zipped
like the virtual triangles, or fanned from one corner), beside the same source with its holes:
  * ict:       the reference neutral itself, through the vertex-to-vertex correspondence;
  * sample:    data/sample/source_face.obj (the reference's topology, another identity);
  * new_head:  data/sample/new_head.obj (another topology) through bc.fit_correspondence;
  * sockets:   ict and sample with each eye loop running on into a socket (MakeHuman-like, the
               socket uncovered) and the mouth zipped.
Measured per source (the reference's own value in the first row):
  lid      upper-to-lower lid distance on eyeBlink_L/R as a fraction of neutral (mean of both eyes);
  lips     inner-lip distance (mm) on jawOpen + mouthClose;
  nose     nose-tip motion (mm) on jawOpen;
  flips    most triangles flipped against the source neutral over the five shapes (of the
           mesh's own triangles; the added ones, filling or socket, counted apart);
  rough    the displacement's roughness, RMS |L d| / RMS |d| (uniform Laplacian), worst shape.
Run: python benchmarks/contact_without_holes.py  (prints a markdown table).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import blendcore as bc

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "data" / "sample"
NAMES = ["eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthClose", "mouthSmile_L"]


def reference():
    rig = bc.read_blendshapes(str(SAMPLE / "reference"))
    F = np.asarray(rig.triangles, np.int64)
    shapes = np.stack([rig.neutral + rig.deltas[rig.names.index(k)] for k in NAMES])
    return rig.neutral, F, shapes


def fill_holes(V, F, how="zip"):
    """F with every opening (find_openings) filled: "zip" spans it like the virtual triangles,
    "fan" fans it from its first vertex. Same vertices."""
    extra = []
    for loop in bc.find_openings(V, F):
        if how == "zip":
            T = np.asarray(bc.span_opening(V, loop), np.int64)
        else:
            T = np.array([[loop[0], loop[k], loop[k + 1]] for k in range(1, len(loop) - 1)])
        # orient like the loop's triangles: a loop is walked along its triangles' edges, so
        # the filling runs the other way round
        T = T[:, ::-1] if how == "fan" else orient_like(T, loop)
        extra.append(T)
    return np.vstack([F] + extra)


def orient_like(T, loop):
    """Orients the zipped triangles against the loop's direction (consistent with the mesh)."""
    nxt = {loop[i]: loop[(i + 1) % len(loop)] for i in range(len(loop))}
    out = T.copy()
    for j, t in enumerate(T):
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            if nxt.get(a) == b:  # runs with the loop: flip
                out[j] = t[::-1]
                break
            if nxt.get(b) == a:
                break
    return out


def with_sockets(V, F):
    """MakeHuman-like watertight source: every eye loop (the two shorter openings) runs on into a
    socket (two rings shrinking and receding along -z, 2.5 and 6 mm deep, closed by a fan at the
    back, 8 mm deep), the mouth is zipped shut. Returns (V2, F2): the original vertices first."""
    openings = sorted(bc.find_openings(V, F), key=len)
    V2, F2 = [V], [F]
    count = len(V)
    for loop in openings[:2]:
        loop = list(loop)
        c = V[loop].mean(axis=0)
        ring = loop
        for shrink, depth in ((0.75, 0.25), (0.45, 0.6)):
            new = list(range(count, count + len(loop)))
            V2.append(c + shrink * (V[loop] - c) - [0.0, 0.0, depth])
            count += len(loop)
            k = len(loop)
            F2.append(np.array([t for i in range(k) for t in (
                (ring[(i + 1) % k], ring[i], new[i]), (ring[(i + 1) % k], new[i], new[(i + 1) % k]))]))
            ring = new
        V2.append((c - [0.0, 0.0, 0.8])[None])
        back = count
        count += 1
        F2.append(np.array([(ring[(i + 1) % len(ring)], ring[i], back) for i in range(len(ring))]))
    mouth = list(openings[2])
    F2.append(orient_like(np.asarray(bc.span_opening(V, mouth), np.int64), mouth))
    return np.vstack(V2), np.vstack(F2)


def socket_correspondence(V2, n_vertices, RF, n_ref):
    """Vertex-to-vertex for the first n_vertices, closest points (uncovered) for the socket."""
    base = identity_correspondence(V2[:n_vertices], RF, n_ref)
    face, bary, _, _ = bc.closest_points(n_ref, RF, V2[n_vertices:])
    tri = np.concatenate([base.reference_triangles, face])
    bar = np.vstack([base.barycentric, bary])
    covered = np.concatenate([np.ones(n_vertices, bool), np.zeros(len(V2) - n_vertices, bool)])
    return bc.Correspondence(tri, bar, covered, 1.0, np.eye(3), np.zeros(3), n_ref, RF)


def identity_correspondence(V, RF, n_ref):
    n = len(V)
    tri = np.zeros(n, np.int64)
    bary = np.zeros((n, 3))
    seen = np.zeros(n, bool)
    for t, f in enumerate(RF):
        for k in range(3):
            if not seen[f[k]]:
                seen[f[k]] = True
                tri[f[k]] = t
                bary[f[k], k] = 1.0
    return bc.Correspondence(tri, bary, seen, 1.0, np.eye(3), np.zeros(3), n_ref, RF)


def lid_and_lip_pairs(n, F, shapes):
    """(eye pairs per eye, lip pairs) on the reference: the touching vertex of each contact and
    the nearest corner of the triangle it touches, the three pairs farthest apart on the neutral."""
    out = []
    for shape in (shapes[0], shapes[1], shapes[2] + shapes[3] - n):
        vertex, tri, bary, _ = bc.find_contacts(n, F, shape)
        other = F[tri][np.arange(len(tri)), np.argmax(bary, axis=1)]
        pairs = np.stack([vertex, other], axis=1)
        d = np.linalg.norm(n[pairs[:, 0]] - n[pairs[:, 1]], axis=1)
        out.append(pairs[np.argsort(-d)[:3]])
    return out


def laplacian_rms(D, F):
    n = len(D)
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    deg = np.bincount(edges.ravel(), minlength=n).astype(float)
    S = np.zeros_like(D)
    np.add.at(S, edges[:, 0], D[edges[:, 1]])
    np.add.at(S, edges[:, 1], D[edges[:, 0]])
    used = deg > 0
    L = D[used] - S[used] / deg[used, None]
    return np.sqrt((L ** 2).sum(1).mean()) / max(np.sqrt((D[used] ** 2).sum(1).mean()), 1e-30)


def flips(S, X, F):
    def normals(V):
        return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return int((np.einsum("ij,ij->i", normals(S), normals(X)) < 0).sum())


def measure(S, F, out, pairs_src, nose_src, scale=1.0, real=None):
    """out: (5, n, 3) transferred NAMES. scale: source units per cm. Flips are counted on the
    first `real` triangles (the mesh's own, not the filling; default all)."""
    real = len(F) if real is None else real
    eyes = []
    for k, pairs in enumerate(pairs_src[:2]):
        d0 = np.linalg.norm(S[pairs[:, 0]] - S[pairs[:, 1]], axis=1).mean()
        d1 = np.linalg.norm(out[k][pairs[:, 0]] - out[k][pairs[:, 1]], axis=1).mean()
        eyes.append(d1 / d0)
    combined = out[2] + out[3] - S
    lips = np.linalg.norm(combined[pairs_src[2][:, 0]] - combined[pairs_src[2][:, 1]], axis=1).mean()
    nose = np.linalg.norm(out[2][nose_src] - S[nose_src])
    return dict(lid=float(np.mean(eyes)), lid_max=float(np.max(eyes)), lips=10 * lips / scale,
                nose=10 * nose / scale, flips=max(flips(S, o, F[:real]) for o in out),
                added_flips=max(flips(S, o, F[real:]) for o in out) if real < len(F) else 0,
                rough=max(laplacian_rms(o - S, F[:real]) for o in out))


def to_source_vertices(pairs, ref_points, S_on_reference):
    """Reference vertex pairs -> the source vertices nearest to them on the reference."""
    tree = cKDTree(S_on_reference)
    return [tree.query(ref_points[p])[1] for p in pairs]


def main(argv=None):
    n, RF, shapes = reference()
    pairs = lid_and_lip_pairs(n, RF, shapes)
    nose = int(np.argmax(n[:, 2]))
    contact = shapes[[0, 1, 3]]
    rows = [("reference", "-", measure(n, RF, shapes, pairs, nose))]

    bridge = "--no-bridge" not in (argv or [])

    def run(label, variant, S, F, corr, real, pair_corr=None):
        solver = bc.ContactAwareTransfer(S, F, n, RF, contact_shapes=contact, correspondence=corr,
                                         **({} if bridge else {"bridge_openings": False}))
        out = solver.transfer_many(shapes)
        on_ref = (pair_corr or corr).sample(n)
        p = to_source_vertices(pairs, n, on_ref)
        nose_s = int(cKDTree(on_ref).query(n[nose])[1])
        m = measure(S, F, out, p, nose_s, real=real)
        m["bridged"] = len(getattr(solver, "bridged_faces", []))
        rows.append((label, variant, m))
        return solver

    for label, S, F in (("ict", n, RF), ("sample", bc.read_mesh(str(SAMPLE / "source_face.obj"))[0], RF)):
        run(label, "holes", S, F, identity_correspondence(S, RF, n), len(F))
        for how in ("zip", "fan"):
            run(label, f"filled ({how})", S, fill_holes(S, F, how), identity_correspondence(S, RF, n), len(F))
        V2, F2 = with_sockets(S, F)
        run(label, "sockets + zipped mouth", V2, F2, socket_correspondence(V2, len(S), RF, n), len(F))
    V, F = bc.read_mesh(str(SAMPLE / "new_head.obj"))
    F = np.asarray(F, np.int64)
    # the lid and lip vertices are chosen once, through the fit of the mesh with its holes (on a
    # coarse mesh the nearest vertices to the reference's pairs change with the fit)
    with_holes = bc.fit_correspondence(V, F, n, RF)
    for variant, FF in (("holes", F), ("filled (zip)", fill_holes(V, F, "zip")), ("filled (fan)", fill_holes(V, F, "fan"))):
        corr = bc.fit_correspondence(V, FF, n, RF)
        run("new_head", variant, V, FF, corr, len(F), pair_corr=with_holes)

    print("| source | variant | lid (blink / neutral) | worst eye | lips (mm) | nose (mm) | flips | roughness | flips of the added triangles | bridged |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, variant, m in rows:
        print(f"| {label} | {variant} | {m['lid']:.2f} | {m['lid_max']:.2f} | {m['lips']:.2f} | "
              f"{m['nose']:.2f} | {m['flips']} | {m['rough']:.3f} | {m['added_flips']} | {m.get('bridged', '-')} |")
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
