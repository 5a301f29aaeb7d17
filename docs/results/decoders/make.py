"""Summarise the evaluate runs of this folder (lopo_<decoder>_<normaliser>.json) as one table.

    .venv/bin/python docs/results/decoders/make.py [FOLDER]   # prints FOLDER/summary.csv's rows as markdown

FOLDER: this folder (generator v2, the default data) or v1/ (the generator before 2026-12-17).

Each JSON is written by
    ./nl decoders evaluate data/synthetic --task passive [--decoder lda] [--normaliser session_causal] --json FILE
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent


def main() -> None:
    here = Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else HERE
    rows = []
    for f in sorted(here.glob("lopo_*.json")):
        m = re.fullmatch(r"lopo_(?:(mlp|lda)_)?(none|session_causal)", f.stem)
        if not m:
            continue
        decoder, norm = m.group(1) or "mlp", m.group(2)
        for mode, per_g in json.loads(f.read_text()).items():
            row = {"decoder": decoder, "normaliser": norm, "fitting": mode}
            for g, r in per_g.items():
                key = "r2" if g == "continuous" else "f1_macro"
                vals = [p[key] for p in r["participants"].values()]
                row[f"{g}_pooled"] = round(r["pooled"][key], 3)
                row[f"{g}_min"] = round(min(vals), 3)
                if g != "continuous":
                    row[f"{g}_balacc"] = round(r["pooled"]["balanced_accuracy"], 3)
            rows.append(row)
    t = pd.DataFrame(rows).sort_values(["fitting", "decoder", "normaliser"])
    t.to_csv(here / "summary.csv", index=False)
    cols = list(t.columns)
    print("| " + " | ".join(cols) + " |\n|" + " --- |" * len(cols))
    for r in t.itertuples(index=False):
        print("| " + " | ".join(str(v) for v in r) + " |")


if __name__ == "__main__":
    main()
