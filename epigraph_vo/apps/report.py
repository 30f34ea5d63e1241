"""``report.md`` of an eval-sequence run: the paper's tables, from ``report.json``'s dict.

Undefined figures (JSON null: a KITTI metric on a drive shorter than 100 m, a stage a solver does
not have) print as ``n/a``.
"""
from __future__ import annotations

import statistics

ACCURACY = (  # (column, metrics key, format)
    ("ATE [m]", "ate_rmse", ".3f"), ("APE t [m]", "ape_t_mean", ".3f"),
    ("APE r [deg]", "ape_r_mean", ".2f"), ("DTE [deg]", "dte_mean", ".2f"),
    ("DRE [deg]", "dre_mean", ".3f"), ("t_rel [%]", "kitti_t_rel", ".2f"),
    ("r_rel [deg/100 m]", "kitti_r_rel", ".3f"), ("scale, raw/true", "scale_ratio", ".3f"),
)
RUNTIME = (  # (column, runtime_ms key)
    ("preprocessing (matching + graph, or flow)", "preprocessing"), ("matching", "matching"),
    ("graph", "graph"), ("flow", "flow"), ("network output", "network"), ("classical solver", "solver"),
    ("total", "total"),
)
BA_STAGES = (("window", "window_ms"), ("residuals", "residual_ms"), ("Jacobians", "jacobian_ms"))


def _fmt(value, fmt: str = ".2f") -> str:
    return "n/a" if value is None else format(value, fmt)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _accuracy_rows(runs: list[dict], first: str = "label") -> list[list[str]]:
    """One row per run; a run that could not be aligned says so after its name."""
    return [[str(r[first]) + ("" if r.get("aligned", True) else " (not aligned)")]
            + [_fmt(r["metrics"][k], f) for _, k, f in ACCURACY] + [str(r["n_lost"])]
            for r in runs]


def accuracy_section(report: dict) -> str:
    out = ["## Accuracy per solver and spacing", "",
           f"Estimates Sim(3)-aligned to the ground truth; DTE/DRE over consecutive used frames; "
           f"KITTI t_rel/r_rel over 100-800 m segments (n/a on shorter drives).", ""]
    header = ["solver"] + [c for c, _, _ in ACCURACY] + ["lost"]
    for sp in report["spacings"]:
        runs = [r for r in report["runs"] if r["spacing_s"] == sp["spacing_s"]]
        out += [f"### {sp['spacing_s']:g} s ({sp['offset']} frame{'s' if sp['offset'] > 1 else ''} apart)",
                "", _table(header, _accuracy_rows([r for r in runs if r.get("start", 0) == 0]))]
        if len(sp.get("starts", [0])) > 1:
            out += [starts_table(runs, sp["starts"])]
    return "\n".join(out)


def tracking_section(report: dict) -> str:
    """Per spacing, how each solver's frames were tracked (:func:`tracked_by_table`)."""
    out = ["## Tracking chain per solver and spacing", ""]
    for sp in report["spacings"]:
        table = tracked_by_table([r for r in report["runs"] if r["spacing_s"] == sp["spacing_s"]])
        if table:
            out += [f"### {sp['spacing_s']:g} s", "", table]
    return "\n".join(out) if len(out) > 2 else ""


def tracked_by_table(runs: list[dict]) -> str:
    """Per solver, the frames each step of the tracking chain gave, over its streams (every first
    frame) at one spacing; the steps no stream used are left out ("" where no run counted them)."""
    totals: dict[str, dict[str, int]] = {}
    for r in runs:
        mine = totals.setdefault(r["label"], {})
        for step, n in r.get("tracked_by", {}).items():
            mine[step] = mine.get(step, 0) + n
    steps = [s for s in dict.fromkeys(k for t in totals.values() for k in t) if any(t.get(s) for t in totals.values())]
    if not steps:
        return ""
    lines = ["Frames per step of the tracking chain (the solver's pose against the keyframe, the "
             "previous frame, on matches guided by the predicted motion, a runner-up of the "
             "solver's, the predicted motion refined; every stream of the spacing):", ""]
    rows = [[label] + [str(t.get(s, 0)) for s in steps] for label, t in totals.items()]
    return "\n".join(lines) + "\n" + _table(["solver"] + steps, rows)


def starts_table(runs: list[dict], starts: list[int]) -> str:
    """ATE of each solver from each first frame, and the median over the aligned ones."""
    lines = [f"ATE [m] of the streams from frames {', '.join(map(str, starts))} (lost frames; "
             f"the table above is the one from frame 0); median over the aligned streams:", ""]
    rows = []
    for label in dict.fromkeys(r["label"] for r in runs):
        mine = {r.get("start", 0): r for r in runs if r["label"] == label}
        cells, ates = [], []
        for k in starts:
            r = mine.get(k)
            if r is None or not r.get("aligned", True) or r["metrics"]["ate_rmse"] is None:
                cells.append("not aligned" if r is not None else "-")
                continue
            ates.append(r["metrics"]["ate_rmse"])
            cells.append(_fmt(ates[-1], ".3f") + (f" ({r['n_lost']})" if r["n_lost"] else ""))
        median = _fmt(statistics.median(ates) if ates else None, ".3f")
        rows.append([label] + cells + [f"{median} ({len(ates)} of {len(starts)})"])
    return "\n".join(lines) + "\n" + _table(["solver"] + [f"from {k}" for k in starts] + ["median"], rows)


def _pose_ms(runtime: dict):
    """The pose stage: the network output (graph excluded), or the classical solver."""
    return runtime["network"] if runtime["network"] is not None else runtime["solver"]


def _ratio(a, b):
    return a / b if a and b else None


def runtime_section(report: dict) -> str:
    header = ["solver", "spacing [s]"] + [c for c, _ in RUNTIME] + ["pose stage / baseline",
                                                                    "total / baseline"]
    rows = []
    runs = [r for r in report["runs"] if r.get("start", 0) == 0]  # the streams from frame 0
    for r in runs:
        base = next((b for b in runs if b["spacing_s"] == r["spacing_s"]), r)
        mine, theirs = r["runtime_ms"], base["runtime_ms"]
        rows.append([r["label"], f"{r['spacing_s']:g}"] + [_fmt(mine[k]) for _, k in RUNTIME]
                    + [_fmt(_ratio(_pose_ms(mine), _pose_ms(theirs))),
                       _fmt(_ratio(mine["total"], theirs["total"]))])
    baseline = runs[0]["label"] if runs else "-"
    return "\n".join(["## Runtime per frame [ms, mean over tracked frames]", "",
                      f"Preprocessing is matching plus graph construction; the network output is the "
                      f"forward pass plus the pose from its head; baseline: `{baseline}` at the same "
                      f"spacing. The pose stage (network output or classical solver) is the fair "
                      f"comparison: matching is the same work for every solver.", "", _table(header, rows)])


def ablation_section(ablation: dict) -> str:
    out = ["## k-NN variant ablation (network)", ""]
    if "skipped" in ablation:
        return "\n".join(out + [f"Skipped: {ablation['skipped']}.", ""])
    out += [f"Model `{ablation['model']}` at {ablation['spacing_s']:g} s; the variant changes how the "
            f"graph's edges are built at inference only.", ""]
    header = ["variant"] + [c for c, _, _ in ACCURACY] + ["lost", "graph [ms]", "network [ms]"]
    rows = [row + [_fmt(r["runtime_ms"]["graph"]), _fmt(r["runtime_ms"]["network"])]
            for row, r in zip(_accuracy_rows(ablation["rows"], "variant"), ablation["rows"])]
    return "\n".join(out + [_table(header, rows)])


def ba_section(ba: dict) -> str:
    out = ["## Local bundle adjustment profile", ""]
    if "skipped" in ba:
        return "\n".join(out + [f"Skipped: {ba['skipped']}.", ""])
    header = ["stage", "windows", "mean [ms]", "median [ms]", "p90 [ms]", "max [ms]"]
    rows = [[name] + [str(ba["profile_ms"][k].get("n", 0))]
            + [_fmt(ba["profile_ms"][k].get(s)) for s in ("mean", "median", "p90", "max")]
            for name, k in BA_STAGES]
    acc_header = ["run"] + [c for c, _, _ in ACCURACY] + ["lost"]
    runs = [dict(ba["without_ba"], label="without BA"), dict(ba["with_ba"], label="with BA")]
    marks = ba["profile_ms"].get("landmarks", {})
    note = (f"`{ba['label']}` at {ba['spacing_s']:g} s: {ba['profile_ms']['window_ms'].get('n', 0)} windows "
            f"solved, {ba['profile_ms'].get('n_skipped', 0)} skipped; median "
            f"{_fmt(marks.get('median'), '.0f')} landmarks per window.")
    return "\n".join(out + [note, "", _table(header, rows),
                            _table(acc_header, _accuracy_rows(runs))])


def match_stats_section(stats: dict) -> str:
    from epigraph_vo.apps.match_stats import MatchStats, markdown_table

    rows = [MatchStats(**r) for r in stats["rows"]]
    return "\n".join(["## Matcher statistics", "", markdown_table(rows, stats["matcher"], stats["tau"])])


def render_markdown(report: dict) -> str:
    """The whole report: header, accuracy, runtime, tracking chain, ablation, BA, matcher
    statistics, figures."""
    head = [f"# Evaluation of {report['source']}", "",
            f"{report['n_frames']} frames at {report['rate_hz']:.2f} Hz, matcher `{report['matcher']}`, "
            f"created {report['created']}. Each run's files are under `runs/`.", "", ""]
    figures = ["## Figures", ""] + [f"![{p}]({p})" for p in report.get("plots", [])] + [""]
    sections = [accuracy_section(report), runtime_section(report), tracking_section(report),
                ablation_section(report["ablation"]),
                ba_section(report["ba"]), match_stats_section(report["match_stats"]), "\n".join(figures)]
    return "\n".join(head) + "\n".join(sections)
