"""benchmarks/bench_transfer.py keeps measuring blendcore's baselines: a --quick --json run on
the face region gives every baseline a row with finite times and a reproduced target, the
printed table has their × columns, the default plan includes them on face and head only, the
face region's openings follow a subdivision, and a baseline skipped for size gets a row."""

import importlib.util
import io
import json
import math
import subprocess
import sys
from contextlib import redirect_stdout

import numpy as np
import pytest

import blendcore as bc
from conftest import REPO

SCRIPT = REPO / "benchmarks" / "bench_transfer.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_transfer", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_json_has_a_finite_row_for_every_baseline(bench, tmp_path):
    out = tmp_path / "quick.json"
    contenders = ["blendcore", *bench.BASELINES]
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--contenders", ",".join(contenders),
                           "--json", str(out), "--cache", str(tmp_path / "cache")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = {r["contender"]: r for r in json.loads(out.read_text())}
    assert list(rows) == contenders
    for name in bench.BASELINES:
        r = rows[name]
        assert r["n"] == bench.FACE_VERTICES and "skipped" not in r
        for key in ("setup", "one", "all53", "53x10", "peak_rss_mb"):
            assert math.isfinite(r[key]) and r[key] > 0, (name, key, r[key])
        assert r["self_error"] < 1e-6, name  # source = reference: the target comes back
    table_rows = [line for line in proc.stdout.splitlines() if line.startswith("| ")]
    for name in bench.BASELINES:
        cells = next(line for line in table_rows if line.startswith(f"| {name} |")).split("|")[1:-1]
        assert len(cells) == 12 and all(c.strip().endswith("×") for c in cells[-4:]), cells


def test_default_plan_adds_the_baselines_on_face_and_head_only(bench):
    plan = bench.contender_plan(["face", "head", "sub1", "sub2"])
    for mesh in ("face", "head"):
        assert plan[mesh] == bench.CONTENDERS + bench.BASELINES
    for mesh in ("sub1", "sub2"):
        assert plan[mesh] == bench.CONTENDERS
    assert bench.contender_plan(["sub1"], "blendcore,delta") == {"sub1": ["blendcore", "delta"]}
    with pytest.raises(ValueError, match="unknown contender"):
        bench.contender_plan(["face"], "blendcore,deformation")


def test_openings_follow_a_subdivision(bench):
    """The face region's eye and mouth loops, refined through two subdivisions, are the
    boundary loops (but the rim) of the subdivided face region."""
    def canonical(loop):
        loop = [int(v) for v in loop]
        forward = loop[loop.index(min(loop)):] + loop[:loop.index(min(loop))]
        backward = [forward[0]] + forward[1:][::-1]
        return min(tuple(forward), tuple(backward))

    mesh = bench.Mesh("face", REPO / "unused-cache")
    V, F = mesh.V, mesh.F
    loops = bc.find_openings(V, F)
    assert mesh.openings() is None and len(loops) == 3
    for _ in range(2):
        F, S = bench.subdivide(F, len(V))
        loops = [bench.refine_loop(loop, S, len(V)) for loop in loops]
        V = S @ V
        assert sorted(map(canonical, loops)) == sorted(map(canonical, bc.find_openings(V, F)))
    with pytest.raises(ValueError, match="not edges"):
        bench.refine_loop(np.array([0, 5000, 9000]), S, S.shape[1])


def test_a_baseline_skipped_for_size_gets_a_row(bench, monkeypatch, tmp_path):
    monkeypatch.setitem(bench.SKIP_ABOVE, "deformation-transfer", 1000)
    buffer = io.StringIO()
    with redirect_stdout(buffer):
        bench.worker("face", "deformation-transfer", True, tmp_path)
    row = json.loads(buffer.getvalue())
    assert "skipped above 1,000 vertices" in row["skipped"]
    text = bench.table([row], 10.0)
    line = next(l for l in text.splitlines() if l.startswith("| deformation-transfer |"))
    assert "skipped" in line and len(line.split("|")[1:-1]) == 12
