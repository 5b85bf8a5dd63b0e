"""Summarise adversarial_cases.py outputs: python tests/benchmarks/adversarial_table.py BEFORE.json AFTER.json"""
import json
import sys
from collections import OrderedDict

before, after = (json.load(open(p)) for p in sys.argv[1:3])
# the before run did not store 'expected': take it from the after run (same case order)
for b, a in zip(before, after):
    assert b["surface"] == a["surface"]
    if a["surface"] != "library":
        exp = set(a["expected"])
        b["accepted"] = (not b["hang"]) and exp == {2} and b["rc"] in (0, 1)
        b["wrong"] = (not b["hang"]) and b["rc"] not in exp
cols = ("traceback", "hang", "wrong", "accepted")
rows = OrderedDict()
for tag, data in (("before", before), ("after", after)):
    for r in data:
        d = rows.setdefault(r["surface"], {"cases": 0, **{f"{c}_{t}": 0 for c in cols for t in ("before", "after")}})
        if tag == "after":
            d["cases"] += 1
        for c in cols:
            d[f"{c}_{tag}"] += bool(r[c])
print("| surface | cases | tracebacks | hangs | wrong exit codes | nonsense accepted |")
print("|---|---|---|---|---|---|")
tot = {k: 0 for k in next(iter(rows.values()))}
for s, d in rows.items():
    for k in d:
        tot[k] += d[k]
    print(f"| {s} | {d['cases']} | " + " | ".join(f"{d[c + '_before']} -> {d[c + '_after']}" for c in cols) + " |")
print(f"| total | {tot['cases']} | " + " | ".join(f"{tot[c + '_before']} -> {tot[c + '_after']}" for c in cols) + " |")
print()
for b, a in zip(before, after):
    print(f"- `{a['case'][:110]}`: before rc {b['rc']} {'HANG ' if b['hang'] else ''}{b['line'][:90]!r}; after rc {a['rc']} {'HANG ' if a['hang'] else ''}({a['seconds']} s) {a['line'][:200]!r}")
