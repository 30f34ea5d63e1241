"""`epigraph-vo eval-sequence`: the paper's tables and figures for one sequence, in one folder.

Writes ``OUT/YYYYmmdd-HHMMSS/`` (and points ``OUT/latest`` at it) only when complete:
``report.md``, ``report.json``, the figures, ``config_used.yaml`` (rerun with ``--config``) and
one folder per pipeline run under ``runs/``.
"""
from __future__ import annotations

import argparse

from epigraph_vo.commands import _suite_args
from epigraph_vo.commands._types import bounded

NAME = "eval-sequence"
HELP = "evaluate solvers and network models on a sequence at several spacings (report.md, report.json, plots)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _suite_args.add_source(parser)
    _suite_args.add_config(parser)
    parser.add_argument("--models", metavar="NAMES",
                        help="network models, comma-separated: all (default, every shipped one), "
                             "none, ARCH/HEAD names or .pt paths (suite.models)")
    parser.add_argument("--classical", metavar="NAMES",
                        help="classical baselines, comma-separated, or none (suite.classical)")
    parser.add_argument("--starts", type=bounded(int, 1), metavar="N",
                        help="streams per spacing, from frames spread over its first d; the report "
                             "gives each solver's median over them (suite.starts)")
    _suite_args.add_out(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    return [] if names == ["none"] else names


def run(args: argparse.Namespace) -> int:
    from epigraph_vo import config
    from epigraph_vo.apps.results import check_results_base, final_path_of, results_folder
    from epigraph_vo.apps.suite import EvaluationSuite

    check_results_base(args.out)
    extra = {k: v for k, v in (("models", _names(args.models)), ("classical", _names(args.classical)),
                               ("starts", args.starts)) if v is not None}
    cfg = _suite_args.suite_config(args, extra)
    frames, gt, source = _suite_args.open_source(args, cfg)
    with results_folder(args.out) as out:
        config.save(cfg, out / "config_used.yaml")
        report = EvaluationSuite(frames, gt, cfg, out, source, progress=not args.no_progress).run()
        final = final_path_of(out)
    print(f"{len(report['runs'])} runs; report in {final / 'report.md'}")
    return 0
