"""Summary of benchmark rows: per-family and overall statistics, and urrrt against the baseline.

Statistics per (planner, family):

* ``runs``, ``success`` (the planner returned a path), ``valid`` (a returned path
  passed the independent dense check), ``invalid`` (returned but not valid);
* ``median_ms`` / ``p90_ms``: median and 90th percentile (linear interpolation)
  of ``plan_time_s`` over *all* runs, in ms; a failed run counts with the time it
  took (about the time limit on a timeout), so failures make the figures worse,
  never better;
* ``median_search_ms`` / ``median_shortcut_ms``: medians of the two parts of the
  plan time (planner search, and shortcut or OMPL simplifier), ms, showing where
  the time goes;
* ``median_length_rad``: median path length of the successful runs, rad;
* with retiming: ``retime_ok`` / ``retime_failed`` counts, ``median_retime_ms`` /
  ``p90_retime_ms`` (curve, certified curve check, TOPP-RA, sampling; all retimed runs),
  ``median_verify_ms`` / ``p90_verify_ms`` (the trajectory's verification: limits and
  the collision proof; the successful runs) and the median trajectory duration
  ``median_duration_s`` of the retimed paths.

The ratio is urrrt / baseline for the times (below 1 means urrrt is faster;
``speedup`` is its inverse) and the success and valid counts side by side.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _stats(rows: Sequence[dict]) -> dict:
    times = np.array([r["plan_time_s"] for r in rows], dtype=float)
    post = np.array([r["shortcut_time_s"] for r in rows], dtype=float)
    lengths = np.array([r["path_length_rad"] for r in rows if r["success"]], dtype=float)
    success = sum(bool(r["success"]) for r in rows)
    valid = sum(bool(r["success"]) and bool(r["valid"]) for r in rows)
    stats = {
        "runs": len(rows),
        "success": success,
        "valid": valid,
        "invalid": success - valid,
        "median_ms": float(np.median(times) * 1e3) if len(times) else float("nan"),
        "p90_ms": float(np.percentile(times, 90) * 1e3) if len(times) else float("nan"),
        "median_search_ms": float(np.median(times - post) * 1e3) if len(times) else float("nan"),
        "median_shortcut_ms": float(np.median(post) * 1e3) if len(times) else float("nan"),
        "median_length_rad": float(np.median(lengths)) if len(lengths) else float("nan"),
    }
    retimed = [r for r in rows if "retime_ok" in r]
    if retimed:
        durations = [r["trajectory_duration_s"] for r in retimed if r["retime_ok"]]
        stats["retime_ok"] = len(durations)
        stats["retime_failed"] = len(retimed) - len(durations)
        retime_ms = np.array([r["retime_time_s"] for r in retimed], dtype=float) * 1e3
        verify_ms = np.array([r["verify_time_s"] for r in retimed if r["retime_ok"]],
                             dtype=float) * 1e3
        stats["median_retime_ms"] = float(np.median(retime_ms))
        stats["p90_retime_ms"] = float(np.percentile(retime_ms, 90))
        stats["median_verify_ms"] = float(np.median(verify_ms)) if len(verify_ms) else float("nan")
        stats["p90_verify_ms"] = (float(np.percentile(verify_ms, 90)) if len(verify_ms)
                                  else float("nan"))
        stats["median_duration_s"] = float(np.median(durations)) if durations else float("nan")
    return stats


def _ratio(ours: dict, base: dict) -> dict:
    def div(a: float, b: float) -> float:
        return a / b if b > 0 and np.isfinite(a) and np.isfinite(b) else float("nan")

    median = div(ours["median_ms"], base["median_ms"])
    p90 = div(ours["p90_ms"], base["p90_ms"])
    return {
        "median_time_ratio": median,
        "p90_time_ratio": p90,
        "median_speedup": div(1.0, median),
        "p90_speedup": div(1.0, p90),
        "success": f"{ours['success']}/{ours['runs']} vs {base['success']}/{base['runs']}",
        "valid": f"{ours['valid']}/{ours['runs']} vs {base['valid']}/{base['runs']}",
    }


def _scene_line(times_s: Sequence[float]) -> str:
    """The scene builds of a run (s, one per problem, in order): the first one (it loads
    the collision kernels) and the median of all."""
    if not len(times_s):
        return "scene build: -"
    return (f"scene build (Scene + motion checker): first {times_s[0]:.3f} s, median "
            f"{float(np.median(times_s)):.3f} s of {len(times_s)}")


def summarise(rows: Sequence[dict], meta: dict) -> dict:
    """Summary of benchmark rows (see the module docstring).

    Args:
        rows: rows as written to results.csv (dicts with problem, family, planner,
            success, valid, plan_time_s in s, path_length_rad).
        meta: run settings; ``meta["planner"]`` names urrrt's rows and
            ``meta["baseline"]`` the baseline's (or None).

    Returns:
        {"meta", "planners": {name: {"families": {family: stats}, "overall": stats}},
        "ratio": {"families": {...}, "overall": {...}} or None,
        "invalid_paths": ["<problem>-<seed>: reason", ...] of urrrt's rows}.
    """
    families = sorted({r["family"] for r in rows})
    planners: dict[str, dict] = {}
    for name in dict.fromkeys(r["planner"] for r in rows):
        mine = [r for r in rows if r["planner"] == name]
        planners[name] = {
            "families": {
                f: _stats([r for r in mine if r["family"] == f])
                for f in families
                if any(r["family"] == f for r in mine)
            },
            "overall": _stats(mine),
        }
    ours, base = meta.get("planner"), meta.get("baseline")
    ratio = None
    if ours in planners and base in planners:
        a, b = planners[ours], planners[base]
        ratio = {
            "families": {
                f: _ratio(a["families"][f], b["families"][f])
                for f in a["families"]
                if f in b["families"]
            },
            "overall": _ratio(a["overall"], b["overall"]),
        }
    invalid = [
        f"{r['problem']}-{r['seed']}: {r['invalid_reason']}"
        for r in rows
        if r["planner"] == ours and r["success"] and not r["valid"]
    ]
    return {"meta": dict(meta), "planners": planners, "ratio": ratio, "invalid_paths": invalid}


def _fmt(value: float, digits: int = 1) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


def format_summary(summary: dict) -> str:
    """The summary as Markdown tables (readable as plain text on a terminal too)."""
    meta = summary["meta"]
    lines = [
        f"# urrrt bench: {meta.get('n_problems', '?')} problems, "
        f"time limit {meta.get('time_limit_s')} s, padding {meta.get('padding_m')} m"
        + (f" ({meta['padding_note']})" if meta.get("padding_note") else "") + ", "
        f"validity re-checked at {meta.get('validation_step_rad')} rad unpadded",
        "",
        "| planner | family | success | valid | median ms | p90 ms | median search ms "
        "| median shortcut ms | median length rad |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, data in summary["planners"].items():
        items = list(data["families"].items()) + [("**all**", data["overall"])]
        for family, s in items:
            lines.append(
                f"| {name} | {family} | {s['success']}/{s['runs']} | {s['valid']}/{s['runs']} | "
                f"{_fmt(s['median_ms'], 2)} | {_fmt(s['p90_ms'], 2)} | "
                f"{_fmt(s['median_search_ms'], 2)} | {_fmt(s['median_shortcut_ms'], 2)} | "
                f"{_fmt(s['median_length_rad'], 2)} |"
            )
    for name, data in summary["planners"].items():
        if "retime_ok" not in data["overall"]:
            continue
        lines += ["", f"Post-processing ({name}): plan and shortcut, then retime (curve, "
                  "certified curve check, TOPP-RA, sampling) and verify (limits, collision "
                  "proof of the trajectory), ms per path:", "",
                  "| family | retimed | median plan | median shortcut | median retime "
                  "| p90 retime | median verify | p90 verify | median retime+verify "
                  "| median duration s |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        items = list(data["families"].items()) + [("**all**", data["overall"])]
        for family, s in items:
            both = s["median_retime_ms"] + s["median_verify_ms"]
            lines.append(
                f"| {family} | {s['retime_ok']}/{s['retime_ok'] + s['retime_failed']} | "
                f"{_fmt(s['median_search_ms'], 2)} | {_fmt(s['median_shortcut_ms'], 2)} | "
                f"{_fmt(s['median_retime_ms'], 2)} | {_fmt(s['p90_retime_ms'], 2)} | "
                f"{_fmt(s['median_verify_ms'], 2)} | {_fmt(s['p90_verify_ms'], 2)} | "
                f"{_fmt(both, 2)} | {_fmt(s['median_duration_s'], 3)} |")
    ratio = summary.get("ratio")
    if ratio:
        lines += [
            "",
            f"## {meta['planner']} / {meta['baseline']} (time ratio < 1: urrrt is faster)",
            "",
            "| family | median time ratio | p90 time ratio | median speed-up | success | valid |",
            "|---|---|---|---|---|---|",
        ]
        items = list(ratio["families"].items()) + [("**all**", ratio["overall"])]
        for family, r in items:
            lines.append(
                f"| {family} | {_fmt(r['median_time_ratio'], 4)} | "
                f"{_fmt(r['p90_time_ratio'], 4)} | {_fmt(r['median_speedup'], 1)}x | "
                f"{r['success']} | {r['valid']} |"
            )
    load = ", ".join(f"{k} {v:.3f} s" for k, v in meta.get("load_time_s", {}).items())
    warmup = _fmt(meta.get("warmup_s") or float("nan"), 3)
    lines += ["", f"Robot load: {load or '-'}; {_scene_line(meta.get('scene_time_s', []))}; "
              f"warm-up run (untimed): {warmup} s."]
    if summary["invalid_paths"]:
        lines += ["", f"**{len(summary['invalid_paths'])} returned urrrt path(s) are INVALID:**"]
        lines += [f"- {item}" for item in summary["invalid_paths"]]
    return "\n".join(lines) + "\n"
