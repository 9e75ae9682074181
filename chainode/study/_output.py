"""Writing a study's output: CSV data, figures, summary.json and report.md."""

from __future__ import annotations

import csv
import json
import math
import os
import time

import numpy as np

from .._version import versions

__all__ = ["StudyOutput", "versions"]


def _tmp_name(path: str) -> str:
    """A temporary name beside ``path`` that no other process uses (pid and a random part)."""
    return f"{path}.{os.getpid()}.{os.urandom(4).hex()}.tmp"


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


class StudyOutput:
    """The output folder of one study."""

    def __init__(self, root: str, name: str):
        self.name = name
        self.dir = os.path.join(root, name)
        os.makedirs(self.dir, exist_ok=True)
        self.files: list[str] = []
        self.t0 = time.perf_counter()

    def csv(self, fname: str, columns: dict) -> str:
        """Write equal-length columns as a CSV file."""
        path = os.path.join(self.dir, fname)
        keys = list(columns)
        cols = [np.asarray(columns[k]).ravel() for k in keys]
        n = max((c.size for c in cols), default=0)
        tmp = _tmp_name(path)
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            for i in range(n):
                w.writerow([(repr(float(c[i])) if c.dtype.kind == "f" else c[i])
                            if i < c.size else "" for c in cols])
        os.replace(tmp, path)
        self.files.append(fname)
        return fname

    def figure(self, fig, stem: str) -> str:
        """Save a figure as PNG and SVG; returns the PNG name."""
        from ..plotting import plt

        fig.savefig(os.path.join(self.dir, f"{stem}.png"))
        # the layout is settled by the first save; do not solve it again
        fig.set_layout_engine("none")
        fig.savefig(os.path.join(self.dir, f"{stem}.svg"), metadata={"Date": None})
        plt.close(fig)
        self.files += [f"{stem}.png", f"{stem}.svg"]
        return f"{stem}.png"

    def finish(self, params: dict, headline: dict, report: str, runner=None,
               results=()) -> dict:
        """Write summary.json and report.md; returns the summary."""
        stats = [r.stats.as_dict() for r in results]
        for s in stats:
            s.pop("settings", None)
        summary = {
            "study": self.name,
            "parameters": params,
            "versions": versions(),
            "wall_time": time.perf_counter() - self.t0,
            "solver_statistics": {
                "cases": len(stats) if stats or runner is None else runner.computed
                + runner.cached,
                "steps": int(sum(s["steps"] for s in stats)),
                "rhs_evals": int(sum(s["rhs_evals"] for s in stats)),
                "events": int(sum(s["events"] for s in stats)),
                "case_wall_time": float(sum(s["wall_time"] for s in stats)),
                "computed": runner.computed if runner else None,
                "from_cache": runner.cached if runner else None,
                "damaged_recomputed": runner.damaged if runner else None,
            },
            **headline,
            "files": sorted(set(self.files)),
        }
        summary = _clean(summary)
        tmp = _tmp_name(os.path.join(self.dir, "summary.json"))
        with open(tmp, "w") as fh:
            json.dump(summary, fh, indent=2)
        os.replace(tmp,
                   os.path.join(self.dir, "summary.json"))
        with open(os.path.join(self.dir, "report.md"), "w") as fh:
            fh.write(report.rstrip() + "\n\n---\n" + _footer(summary))
        return summary


def _footer(summary: dict) -> str:
    v = summary["versions"]
    s = summary["solver_statistics"]
    cases = (f"{s['cases']} cases ({s['computed']} computed, {s['from_cache']} from the "
             f"cache), " if s["computed"] is not None else "")
    return (f"Made by `python -m chainode.study {summary['study']}` with chainode "
            f"{v['chainode']} (numpy {v['numpy']}, scikit-sundae {v['sksundae']}, numba "
            f"{v['numba']}) on {v['machine']}; {cases}{summary['wall_time']:.1f} s.\n")
