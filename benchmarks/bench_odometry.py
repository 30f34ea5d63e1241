"""Odometry benchmarks (docs/BENCHMARKS.md, "Odometry pipeline and node").

  python benchmarks/bench_odometry.py accuracy [--frames 300]   # replay: ATE, KITTI t_rel/r_rel per solver
  python benchmarks/bench_odometry.py latency  [--frames 200]   # per-stage latency, sift at 640x192
  python benchmarks/bench_odometry.py rss      [--frames 1000] [--size 1241 376]  # vo_node peak RSS over N frames
  python benchmarks/bench_odometry.py ba       [--frames 300]   # replay ATE without and with local BA
  python benchmarks/bench_odometry.py rate     [--frames 200] [--sequence PATH] [--size W H]  # vo_node's rate,
                                                                 # per solver, without and with odometry.overlap
  python benchmarks/bench_odometry.py live     [--frames 150] [--sequence PATH] [--camera-hz 10,30]  # vo_node
                                                                 # under `latest`: processed, CPU, overlap off/on
  ... [--set solver.model=gcn3gat/nullspace]                     # config overrides for every replay

Every solver runs on the same frames in the same process, so the network is compared with
RANSAC and MAGSAC++ under identical load. Prints markdown tables.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = ROOT / "bags" / "sample_street"


def solvers() -> list[str]:
    """Classical solvers always; the network where its shipped weights load."""
    from epigraph_vo import config
    from epigraph_vo.solvers import make_solver

    names = ["ransac", "magsac"]
    try:
        make_solver(config.from_dict({"solver": {"method": "network"}}))
        names.append("network")
    except Exception as exc:  # noqa: BLE001 - report, and benchmark what exists
        print(f"(network solver unavailable: {exc})", file=sys.stderr)
    return names


def render(frames: int, seed: int, out: Path) -> Path:
    from epigraph_vo import cli

    if cli.main(["render", "--out", str(out), "--frames", str(frames), "--seed", str(seed)]) != 0:
        raise SystemExit("render failed")
    return out / "sequences" / "00"


OVERRIDES: dict = {}  # --set KEY=VALUE, applied to every replay


def replay(source: Path, method: str, out: Path, extra: dict | None = None):
    from epigraph_vo import config
    from epigraph_vo.commands.replay import load_sequence
    from epigraph_vo.apps.pipeline import OdometryPipeline

    cfg = config.from_dict(dict({"solver.method": method}, **OVERRIDES, **(extra or {})))
    frames, gt = load_sequence(str(source), cfg)
    return OdometryPipeline(frames, cfg, out, gt=gt, progress=False).run()


def sequences(args, tmp: Path) -> dict[str, Path]:
    """The two sequences of the accuracy tables: the sample bag and a fresh render."""
    return {"sample bag (bags/sample_street)": SAMPLE_BAG,
            f"rendered, {args.frames} frames, seed {args.seed}": render(args.frames, args.seed, tmp / "seq")}


def accuracy(args) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sources = sequences(args, tmp)
        print("| sequence | solver | Sim(3) ATE [m] | KITTI t_rel [%] | KITTI r_rel [deg/100 m] | lost | length [m] |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for name, source in sources.items():
            for method in solvers():
                result = replay(source, method, tmp / f"{method}-{len(name)}")
                m = result.metrics
                print(f"| {name} | {method} | {_fmt(m['ate_rmse'], 3)} | {_fmt(m['kitti_t_rel'], 2)} | "
                      f"{_fmt(m['kitti_r_rel'], 2)} | {result.n_lost} | {m['length_m']:.0f} |")


def ba(args) -> None:
    """Sim(3) ATE without and with local BA, same frames, same solver (the BA issue's target)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sources = sequences(args, tmp)
        print("| sequence | solver | ATE without BA [m] | ATE with BA [m] | ratio | BA window median / p90 [ms] |")
        print("| --- | --- | --- | --- | --- | --- |")
        for name, source in sources.items():
            for method in solvers():
                off = replay(source, method, tmp / f"off-{method}-{len(name)}")
                on = replay(source, method, tmp / f"on-{method}-{len(name)}", {"ba.enabled": True})
                a, b = off.metrics["ate_rmse"], on.metrics["ate_rmse"]
                w = on.timing["ba"]["summary_ms"]["window_ms"]
                print(f"| {name} | {method} | {a:.3f} | {b:.3f} | {b / a:.2f} | {w['median']:.1f} / {w['p90']:.1f} |")


def _fmt(value, digits: int) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def latency(args) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        seq = render(args.frames, args.seed, Path(tmp) / "seq")
        rows = {}
        for method in solvers():
            rows[method] = replay(seq, method, Path(tmp) / method).timing["summary_ms"]
        stages = sorted({s for r in rows.values() for s in r if s != "total"}) + ["total"]
        print("| solver | " + " | ".join(f"{s} median [ms]" for s in stages) + " | total p90 [ms] | rate [Hz] |")
        print("| --- " * (len(stages) + 3) + "|")
        for method, summary in rows.items():
            cells = [f"{summary[s]['median']:.1f}" if summary.get(s, {}).get("n") else "-" for s in stages]
            hz = 1e3 / summary["total"]["median"]
            print(f"| {method} | " + " | ".join(cells) + f" | {summary['total']['p90']:.1f} | {hz:.1f} |")


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def resized(frame, size):
    """The frame resized to ``size`` (W, H) px, its K scaled with it (OpenCV pixel centres kept)."""
    import cv2

    h, w = frame.image.shape
    if size is None or tuple(size) == (w, h):
        return frame
    sx, sy = size[0] / w, size[1] / h
    K = frame.K.copy()
    K[0] *= sx
    K[1] *= sy
    K[0, 2] += 0.5 * (sx - 1.0)  # u' = sx (u + 0.5) - 0.5
    K[1, 2] += 0.5 * (sy - 1.0)
    return frame._replace(image=cv2.resize(frame.image, tuple(size), interpolation=cv2.INTER_CUBIC), K=K)


@contextlib.contextmanager
def node(params: list[str], image_qos=None):
    """One vo_node started afresh with ``params`` (and ``--set``'s), and the tests' rclpy peer on
    its DDS domain (``test/ros_harness.node_session``), once the two have found each other."""
    sys.path.insert(0, str(ROOT / "test"))
    from ros_harness import node_session

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "node.log"
        with node_session(log, params + [f"{k}:={v}" for k, v in OVERRIDES.items()], image_qos=image_qos) as (proc, peer, _):
            if not peer.wait_for_node(90.0):
                raise SystemExit(f"vo_node did not start:\n{log.read_text()}")
            yield proc, peer


def publish_looped(peer, frames: list, i: int) -> None:
    """Image ``i`` of ``frames`` played in a loop, its stamp moved on by one loop each time round."""
    f = frames[i % len(frames)]
    period = frames[-1].stamp - frames[0].stamp + 0.1
    peer.publish_frame(f.image, f.K, f.stamp + period * (i // len(frames)) + 1.0)


def sequence_frames(args) -> list | None:
    """``--sequence``'s frames (default: the sample bag) resized to ``--size``; None, with one line
    on stderr, where it cannot be read."""
    from epigraph_vo import config
    from epigraph_vo.commands.replay import load_sequence
    from epigraph_vo.errors import EpigraphError

    try:
        return [resized(f, args.size) for f in load_sequence(str(args.sequence or SAMPLE_BAG), config.from_dict({}))[0]]
    except EpigraphError as exc:
        print(f"bench_odometry: {exc}", file=sys.stderr)
        return None


def rss(args) -> None:
    """Feed vo_node ``--frames`` images (the sample bag, looped with increasing stamps; resized to
    ``--size`` where given, e.g. KITTI's 1241x376)."""
    from epigraph_vo.data.bag import BagSequence

    frames = [resized(f, args.size) for f in BagSequence(SAMPLE_BAG)]
    samples = []
    with node(["ros.processing_policy:=every_frame"]) as (proc, peer):
        for i in range(args.frames):
            publish_looped(peer, frames, i)
            # keep at most a few frames in flight so RSS measures the node, not its queue
            peer.wait_for(lambda: len(peer.odom) >= i - 2, timeout=10.0)
            if i % 20 == 0:
                samples.append((i, rss_kb(proc.pid)))
        peer.wait_for(lambda: len(peer.odom) >= args.frames, timeout=30.0)
        samples.append((args.frames, rss_kb(proc.pid)))
        received = len(peer.odom)
    warm = [kb for i, kb in samples if i >= args.warmup]
    h, w = frames[0].image.shape
    print(f"| frames | size | received | RSS after {args.warmup} frames [MB] | peak RSS [MB] | growth after warm-up [MB] |")
    print("| --- | --- | --- | --- | --- | --- |")
    print(f"| {args.frames} | {w}x{h} | {received} | {warm[0] / 1024:.1f} | {max(kb for _, kb in samples) / 1024:.1f} "
          f"| {(max(warm) - warm[0]) / 1024:.1f} |")


RATE_IN_FLIGHT = 3  # images sent ahead of the node's odometry: a next image always waits, the queue stays short
RATE_WARMUP = 5  # odometry messages before the clock starts (the first keyframes, the allocator)


def rate(args) -> int | None:
    """vo_node's processing rate over DDS (``every_frame``, reliable images): ``--frames``
    images of ``--sequence`` (a bag or a dataset folder; default the sample bag), resized to
    ``--size`` where given and looped with increasing stamps, per solver and without and with
    ``odometry.overlap``, every node started afresh in the same run."""
    from tqdm import tqdm

    frames = sequence_frames(args)
    if frames is None:
        return 2
    variants = [(method, overlap) for method in ("magsac", "poselib", None) for overlap in (False, True)]
    rows = [(method, overlap, node_rate(frames, args.frames, method, overlap))
            for method, overlap in tqdm(variants, desc="vo_node runs", unit="run")]
    h, w = frames[0].image.shape
    base = rows[0][2]
    print(f"| solver | odometry.overlap | frames | {w}x{h}: processed [Hz] | ms per frame | rate / MAGSAC++ without |")
    print("| --- | --- | --- | --- | --- | --- |")
    for method, overlap, hz in rows:
        print(f"| {method or 'default'} | {str(overlap).lower()} | {args.frames} | {hz:.1f} | {1e3 / hz:.1f} | {hz / base:.2f} |")
    return None


def live(args) -> int | None:
    """vo_node with its defaults (``latest``) fed like a camera at each rate of ``--camera-hz``,
    without and with ``odometry.overlap``: images processed out of ``--frames`` and the node's CPU
    (user + system over the run, in % of one core), every node started afresh."""
    from tqdm import tqdm

    try:
        rates = [float(r) for r in args.camera_hz.split(",")]
    except ValueError as exc:
        print(f"bench_odometry: --camera-hz: {exc}", file=sys.stderr)
        return 2
    frames = sequence_frames(args)
    if frames is None:
        return 2
    runs = [(hz, overlap) for hz in rates for overlap in (False, True)]
    rows = [(hz, overlap, *node_live(frames, args.frames, hz, overlap)) for hz, overlap in tqdm(runs, desc="vo_node runs", unit="run")]
    h, w = frames[0].image.shape
    print(f"| camera [Hz] | odometry.overlap | {w}x{h}: images processed | node CPU [% of a core] |")
    print("| --- | --- | --- | --- |")
    for hz, overlap, processed, cpu in rows:
        print(f"| {hz:g} | {str(overlap).lower()} | {processed} of {args.frames} | {cpu:.0f} |")
    return None


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def node_live(frames: list, n: int, camera_hz: float, overlap: bool) -> tuple[int, float]:
    """``(images processed, CPU % of a core)`` of one default vo_node fed ``n`` images at ``camera_hz``."""
    with node([f"odometry.overlap:={str(overlap).lower()}"]) as (proc, peer):
        c0, t0 = cpu_s(proc.pid), time.perf_counter()
        for i in range(n):
            publish_looped(peer, frames, i)
            peer.spin_for(max(0.0, t0 + (i + 1) / camera_hz - time.perf_counter()))
        peer.spin_for(1.0)  # the image in hand
        cpu = 100.0 * (cpu_s(proc.pid) - c0) / (time.perf_counter() - t0)
        return len(peer.odom), cpu


def node_rate(frames: list, n: int, method: str | None, overlap: bool) -> float:
    """Odometry messages per second of one vo_node over ``n`` images, after the warm-up."""
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    params = ["ros.processing_policy:=every_frame", "ros.image_qos_reliability:=reliable",
              "ros.image_qos_depth:=100", f"odometry.overlap:={str(overlap).lower()}"]
    params += [f"solver.method:={method}"] if method else []
    camera = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    arrivals: list[float] = []
    with node(params, image_qos=camera) as (_, peer):
        peer.node.create_subscription(Odometry, "odom", lambda _: arrivals.append(time.perf_counter()), 100)
        for i in range(n):
            publish_looped(peer, frames, i)
            peer.wait_for(lambda: len(arrivals) > i - RATE_IN_FLIGHT, timeout=30.0)
        peer.wait_for(lambda: len(arrivals) >= n, timeout=60.0)
    if len(arrivals) < n:
        raise SystemExit(f"vo_node published {len(arrivals)} of {n} odometry messages")
    return (n - 1 - RATE_WARMUP) / (arrivals[-1] - arrivals[RATE_WARMUP])


def main() -> int | None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("accuracy", "latency", "rss", "ba", "rate", "live"))
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--seed", type=int, default=42)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--size", type=int, nargs=2, default=None, metavar=("W", "H"),
                        help="rss, rate, live: resize the frames to W x H px (e.g. 1241 376, KITTI's size)")
    parser.add_argument("--sequence", type=Path, default=None,
                        help="rate, live: a bag or dataset folder (default: the sample bag)")
    parser.add_argument("--camera-hz", default="10,30", help="live: comma-separated camera rates")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for every replay, e.g. solver.model=gcn3gat/nullspace")
    args = parser.parse_args()
    from epigraph_vo import config
    from epigraph_vo.errors import EpigraphError
    try:
        OVERRIDES.update(config.parse_overrides(args.overrides))
    except EpigraphError as exc:
        print(f"bench_odometry: {exc}", file=sys.stderr)
        return 2
    args.frames = args.frames or {"accuracy": 300, "latency": 200, "rss": 1000, "ba": 300, "rate": 200, "live": 150}[args.what]
    import logging
    logging.basicConfig(level=logging.WARNING)
    t0 = time.time()
    status = {"accuracy": accuracy, "latency": latency, "rss": rss, "ba": ba, "rate": rate,
              "live": live}[args.what](args)
    if status:
        return status
    print(f"\n({args.what}: {time.time() - t0:.0f} s; {os.cpu_count()} cores)", file=sys.stderr)


if __name__ == "__main__":
    from interruptible import run

    run(main)
