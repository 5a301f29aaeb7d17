"""Compare two bags of graph_run.sh message by message: every field but the headers and latencies.

    .venv/bin/python docs/results/identity/compare_bags.py BAG_BEFORE BAG_AFTER
"""
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
import numpy as np
def todict(m):
    if hasattr(m, "__dataclass_fields__") or hasattr(m, "__slots__"):
        names = getattr(m, "__dataclass_fields__", None) or m.__slots__
        return {k: todict(getattr(m, k)) for k in names if k != "header" and "latency" not in k and k != "__msgtype__"}
    if isinstance(m, np.ndarray): return m.tolist()
    if isinstance(m, (list, tuple)): return [todict(x) for x in m]
    return m
def load(p):
    out = {}
    with AnyReader([Path(p)]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append(todict(r.deserialize(raw, c.msgtype)))
    return out
a, b = load(sys.argv[1]), load(sys.argv[2])
for t in sorted(set(a) | set(b)):
    x, y = a.get(t, []), b.get(t, [])
    same = sum(1 for i, j in zip(x, y) if repr(i) == repr(j))
    print(t, len(x), len(y), "identical" if len(x) == len(y) == same else f"{same} identical")
    if same != len(x) or len(x) != len(y):
        for i, j in zip(x, y):
            if repr(i) != repr(j):
                print("  first diff keys:", [k for k in i if repr(i[k]) != repr(j.get(k))][:8]); break
