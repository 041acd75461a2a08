"""The README's demo (examples/transfer_sample.py on the shipped sample) runs and writes
one readable OBJ per blendshape with the source's topology."""

import subprocess
import sys

import numpy as np

import blendcore as bc
from conftest import REPO, SAMPLE


def test_demo_writes_every_blendshape(tmp_path):
    out = tmp_path / "demo"
    result = subprocess.run(
        [sys.executable, str(REPO / "examples" / "transfer_sample.py"), str(SAMPLE / "reference"),
         str(SAMPLE / "source_face.obj"), "-o", str(out)],
        capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in (SAMPLE / "reference").glob("*.obj") if p.name != "neutral.obj")
    assert sorted(p.name for p in out.iterdir()) == names
    V, F = bc.read_mesh(SAMPLE / "source_face.obj")
    neutral, _ = bc.read_mesh(SAMPLE / "reference" / "neutral.obj")
    solver = bc.StructureAwareTransfer(V, F)
    for name in names:
        written, written_F = bc.read_mesh(out / name)
        np.testing.assert_array_equal(written_F, F)
        reference, _ = bc.read_mesh(SAMPLE / "reference" / name)
        np.testing.assert_allclose(written, solver.transfer(reference, neutral), atol=1e-6)
        assert f"wrote {out / name}" in result.stdout
    assert "5 transfers (relative" in result.stdout
