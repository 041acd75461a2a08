"""Regenerate new_head.obj: a face of its OWN topology for the sample rig (data/sample/reference).

The sample rig and source_face.obj share the ICT-FaceKit face region's topology (9,409
vertices). new_head.obj is a different face with a different mesh, as a user's head arrives:
  1. a new identity of the ICT-FaceKit linear model, neutral + sum_i w_i (identity_i - neutral)
     with IDENTITY_WEIGHTS (modes of the repository's subset, data/ict), on the face region
     (first 9,409 vertices, 9,230 polygons, fan-triangulated);
  2. isotropically remeshed by MeshLab's explicit remeshing (pymeshlab, TARGET_EDGE_CM target
     edge length, REMESH_ITERATIONS iterations), which keeps its vertices on the surface and its
     four boundary loops (eyes, mouth, outer rim), but none of its vertices or triangles;
  3. given texture coordinates: at each new vertex, the ICT UVs interpolated (barycentric) at
     the closest point of the face region (whose UVs are one per vertex: its 138 UV-seam
     vertices repeat the same UV).
Same units as the model (centimetres, y up, face looking down +z), 6 decimals, triangles.
It also writes new_head_landmarks.txt: for each of the 68 ICT landmarks (data/ict/landmarks.txt,
the reference rig's vertex indices) the new head's vertex closest to that landmark's position
on the new identity, on the same side of the mouth and eye openings, 0-based, for the methods that take landmarks, e.g.
    blendcore transfer data/sample/reference data/sample/new_head.obj -o out/new_head.glb \
        --method expression-cloning --source-landmarks data/sample/new_head_landmarks.txt \
        --reference-landmarks data/ict/landmarks.txt

Run from the repository root:  python data/sample/make_new_head.py
Needs pymeshlab (GPL-3.0; a data-generation dependency only, see requirements-test.txt and
third_party_notes.md) and libigl. tests/python/test_new_head.py checks the committed file
against the model without either of them re-running this script.
"""

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "ict"))
import ict_facekit  # noqa: E402

IDENTITY_WEIGHTS = {3: 1.5, 5: -1.5, 8: 1.0, 12: 1.0}
TARGET_EDGE_CM = 0.35       # the face region's mean edge is 0.31 cm
REMESH_ITERATIONS = 10
OUTPUT = HERE / "new_head.obj"
LANDMARKS_OUTPUT = HERE / "new_head_landmarks.txt"
RING_GROWTH = 4


def identity_face() -> tuple:
    """(V, F): the face region of the new identity, float64 cm, fan triangles."""
    model = ict_facekit.load()
    n = ict_facekit.FACE_VERTICES
    neutral = model["neutral"][:n].astype(np.float64)
    V = neutral.copy()
    for index, weight in IDENTITY_WEIGHTS.items():
        V += weight * (model["identities"][index][:n] - neutral)
    return V, ict_facekit.triangulate(model["polygons"][: ict_facekit.FACE_POLYGONS].astype(np.int64))


def face_uvs() -> np.ndarray:
    """(9409, 2): the UV of each face-region vertex, from ICT's generic_neutral_mesh.obj."""
    n = ict_facekit.FACE_VERTICES
    vt, uv = [], np.full((n, 2), np.nan)
    faces_seen = 0
    for line in (ict_facekit.obj_folder() / "generic_neutral_mesh.obj").read_text().splitlines():
        if line.startswith("vt "):
            vt.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f ") and faces_seen < ict_facekit.FACE_POLYGONS:
            faces_seen += 1
            for corner in line.split()[1:]:
                v, t = (int(i) - 1 for i in corner.split("/")[:2])
                if not np.isnan(uv[v, 0]) and not np.array_equal(uv[v], vt[t]):
                    raise ValueError(f"face-region vertex {v} has two different UVs")
                uv[v] = vt[t]
    assert not np.isnan(uv).any()
    return uv


def remesh(V: np.ndarray, F: np.ndarray) -> tuple:
    import pymeshlab

    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    meshes.meshing_isotropic_explicit_remeshing(iterations=REMESH_ITERATIONS,
                                                targetlen=pymeshlab.PureValue(TARGET_EDGE_CM))
    mesh = meshes.current_mesh()
    return np.asarray(mesh.vertex_matrix(), dtype=np.float64), np.asarray(mesh.face_matrix(), dtype=np.int64)


def interpolate_uvs(points: np.ndarray, V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """UVs at ``points``: barycentric interpolation at each point's closest point on (V, F)."""
    import igl

    _, triangle, closest = igl.point_mesh_squared_distance(points, V, F)
    a, b, c = (V[F[triangle, k]] for k in range(3))
    v0, v1, v2 = b - a, c - a, closest - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    denom = d00 * d11 - d01 * d01
    beta = (d11 * d20 - d01 * d21) / denom
    gamma = (d00 * d21 - d01 * d20) / denom
    weights = np.column_stack([1 - beta - gamma, beta, gamma])
    return np.einsum("ik,ikj->ij", weights, uv[F[triangle]])


def write_obj(path: Path, V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> None:
    weights = ", ".join(f"{w:+g} identity{i:03d}" for i, w in IDENTITY_WEIGHTS.items())
    lines = ["# new_head.obj: a face of its own topology for the sample rig (data/sample/make_new_head.py)",
             f"# ICT-FaceKit face region, neutral {weights}, isotropically remeshed "
             f"(target edge {TARGET_EDGE_CM} cm); centimetres, y up",
             "# ICT-FaceKit, USC ICT (MIT licence, see LICENSE)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in V]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in F + 1]
    path.write_text("\n".join(lines) + "\n")


def landmark_vertices(landmarks: np.ndarray, V: np.ndarray, F: np.ndarray, W: np.ndarray) -> np.ndarray:
    """For each landmark vertex of (V, F), the vertex of W (a remesh of that surface) closest to
    it among those whose closest point on (V, F) lies in the landmark's 1-ring of triangles
    (grown ring by ring, up to RING_GROWTH more, where no vertex does): so a landmark on the upper lip stays on the upper lip although
    the lower lip, across the closed mouth, is nearer in space."""
    import igl

    _, triangle, _ = igl.point_mesh_squared_distance(W, V, F)
    out = []
    for landmark in landmarks:
        ring = np.flatnonzero((F == landmark).any(axis=1))
        candidates = np.flatnonzero(np.isin(triangle, ring))
        for _ in range(RING_GROWTH):
            if len(candidates):
                break
            ring = np.flatnonzero(np.isin(F, F[ring]).any(axis=1))
            candidates = np.flatnonzero(np.isin(triangle, ring))
        if len(candidates) == 0:
            raise ValueError(f"landmarks: no vertex of the remesh near landmark {landmark}")
        out.append(candidates[((W[candidates] - V[landmark]) ** 2).sum(axis=1).argmin()])
    return np.array(out, dtype=np.int64)


def main(output: Path = OUTPUT, landmarks_output: Path = LANDMARKS_OUTPUT) -> None:
    V, F = identity_face()
    V2, F2 = remesh(V, F)
    uv = interpolate_uvs(V2, V, F, face_uvs())
    write_obj(output, V2, F2, uv)
    written = np.array([line.split()[1:4] for line in output.read_text().splitlines() if line.startswith("v ")],
                       dtype=np.float64)  # the positions as written (6 decimals)
    landmarks = landmark_vertices(ict_facekit.landmarks(), V, F, written)
    assert len(set(landmarks.tolist())) == len(landmarks), "two landmarks on one vertex"
    rows = [" ".join(str(i) for i in landmarks[k:k + 17]) for k in range(0, len(landmarks), 17)]
    landmarks_output.write_text("\n".join(rows) + "\n")
    print(f"wrote {output}: {len(V2)} vertices, {len(F2)} triangles (the rig's face region: {len(V)} vertices, "
          f"{len(F)} triangles)")


if __name__ == "__main__":
    main()
