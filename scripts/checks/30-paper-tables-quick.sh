#!/usr/bin/env bash
# benchmarks/paper_tables.py --quick (issue 3): the evaluation runs end to end on the ICT narrow
# face area and its tables, CSV files and figure are checked. Run from the repository root with
# the package installed (scripts/test.sh does both).
set -euo pipefail

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

python benchmarks/paper_tables.py --quick --output "$out" > "$out/stdout.txt"

python - "$out" <<'PY'
import csv
import math
import sys
from pathlib import Path

import blendcore as bc

out = Path(sys.argv[1])
sys.path.insert(0, "benchmarks")
import paper_tables as pt  # noqa: E402

problems = []


def check(ok, message):
    if not ok:
        problems.append(message)


def rows(name):
    path = out / name
    check(path.exists(), f"missing {name}")
    if not path.exists():
        return []
    with open(path) as fh:
        return list(csv.DictReader(fh))


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return float("nan")


for name in ["tables.md", "machine.txt", "per_shape.csv", "figure5.png", "table1_eq8.csv", "table2_time.csv",
             "table3_truth.csv", "table4_self_transfer.csv", "table5_contact_gap.csv", "table6_equivariance.csv",
             "table7_lambda.csv"]:
    check((out / name).exists(), f"missing {name}")

png = (out / "figure5.png").read_bytes() if (out / "figure5.png").exists() else b""
check(png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000, "figure5.png is not a real PNG image")

md = (out / "tables.md").read_text() if (out / "tables.md").exists() else ""
stdout = (out / "stdout.txt").read_text()
for title in ["Table 1", "Table 2", "Table 3", "Table 4", "Table 5", "Table 6", "Table 7", "Machine"]:
    check(title in md, f"tables.md lacks {title}")
    check(title in stdout, f"stdout lacks {title}")

sources = ["neutral", "identity_A", "rotated_scaled", "remeshed"]
methods = [m.name for m in pt.METHODS] + [m.name for m in pt.YARDSTICKS]
t1 = rows("table1_eq8.csv")
got = {(r["source"], r["method"]): r for r in t1}
for s in sources:
    for m in pt.METHODS:
        r = got.get((s, m.name))
        check(r is not None, f"table1 has no row for {s} / {m.name}")
        if r is None:
            continue
        available = hasattr(bc, m.class_name)
        # a missing class is reported as such, an existing one is never reported missing
        check((r["status"] == "not available") == (not available), f"{s} / {m.name}: status {r['status']!r} "
              f"but bc.{m.class_name} {'exists' if available else 'is missing'}")
        check(r["status"] in ("ok", "not available", "not applicable"), f"{s} / {m.name}: {r['status']}")
        if r["status"] == "ok":
            e = number(r["e_mean"])
            check(math.isfinite(e) and e >= 0, f"{s} / {m.name}: Eq. 8 e = {r['e_mean']}")
        check(m.name in md, f"tables.md does not mention {m.name}")
    for m in pt.METHODS[:4]:
        check(got.get((s, m.name), {}).get("status") == "ok", f"structure-aware {m.name} did not run on {s}")

truth = {(r["source"], r["method"]): r for r in rows("table3_truth.csv")}
exact = truth.get(("identity_A", pt.YARDSTICKS[0].name), {})
check(number(exact.get("truth_relative_rms")) < 1e-12, "the exact answer does not score 0 against the truth")
still = truth.get(("identity_A", pt.YARDSTICKS[1].name), {})
check(abs(number(still.get("truth_relative_rms")) - 1) < 1e-12, "doing nothing does not score 1 against the truth")
for s in ["neutral", "identity_A"]:
    for name in ["delta transfer", "expression cloning"]:
        r = truth.get((s, name))
        if r and r["status"] == "ok" and (name == "delta transfer" or s == "neutral"):
            check(number(r["truth_relative_rms"]) < 1e-6, f"{name} on {s}: truth error {r['truth_relative_rms']}")
for (s, m), r in truth.items():
    if r["status"] == "ok":
        check(math.isfinite(number(r["truth_relative_rms"])), f"{s} / {m}: truth error not finite")

for r in rows("table2_time.csv"):
    if r["status"] == "ok" and r["method"] not in {y.name for y in pt.YARDSTICKS}:
        check(number(r["setup_s"]) >= 0 and number(r["batch_s_per_shape"]) > 0, f"timing of {r['method']}")
        if r["source"] not in ("identity_A", "remeshed"):   # single calls are timed on these two
            continue
        check(number(r["transfer_s_mean"]) > 0, f"single-call timing of {r['method']} on {r['source']}")
        check(number(r["batch_vs_single_max_rel_diff"]) < 1e-8,
              f"{r['source']} / {r['method']}: transfer_many differs from transfer by {r['batch_vs_single_max_rel_diff']}")

gaps = rows("table5_contact_gap.csv")
check(len(gaps) > 0, "no contact gaps")
for r in gaps:
    check(int(r["pairs"]) >= 10, f"only {r['pairs']} contact pairs for {r['shape']}")
    if r["status"] == "ok":
        check(math.isfinite(number(r["gap_mm_mean"])), f"gap of {r['method']} on {r['source']}")

eq = {r["method"]: r for r in rows("table6_equivariance.csv")}
check(number(eq.get(pt.YARDSTICKS[0].name, {}).get("relative_change")) < 1e-9, "the exact answer is not equivariant")
eb = eq.get("example-based cloning")
if eb and eb["status"] == "ok":
    check(number(eb["relative_change"]) < 1e-8, f"example-based cloning not equivariant: {eb['relative_change']}")

# Tables 8-11: sources as users meet them, through the correspondences
for title in ["Table 8", "Table 9", "Table 10", "Table 11", "Targets, as measured"]:
    check(title in md, f"tables.md lacks {title}")
fit_rows = rows("table8_correspondence.csv")
user_sources = {"remesh_1x", "remesh_1x_rot30_mm", "cropped_shuffled_mm"}
check({r["source"] for r in fit_rows} == user_sources, f"table8 sources {sorted({r['source'] for r in fit_rows})}")
for r in fit_rows:
    if r["correspondence"] == "exact":
        check(r["status"] == "ok" and number(r["mean_mm"]) == 0.0, f"exact correspondence on {r['source']}: {r}")
    if r["correspondence"] == "automatic":
        check(r["status"] == ("ok" if hasattr(bc, "fit_correspondence") else "not run"),
              f"automatic correspondence on {r['source']}: {r['status']} {r['reason']}")
        if r["status"] == "ok":
            check(math.isfinite(number(r["mean_mm"])) and number(r["seconds"]) > 0, f"automatic fit {r}")
user_rows = rows("table9_user_truth.csv")
for r in user_rows:
    if r["method"].startswith("structure-aware"):
        check(r["status"] == "ok" and 0.3 < number(r["median_relative"]) < 1.5, f"structure-aware on {r['source']}: {r}")
    if r["status"] == "ok":
        check(math.isfinite(number(r["median_relative"])), f"{r['source']} / {r['method']}: not finite")

if problems:
    print("paper_tables --quick check FAILED:")
    for p in problems:
        print("  -", p)
    sys.exit(1)
print(f"paper_tables --quick: {len(t1)} (source, method) rows, tables, CSV and figure checked")
PY
