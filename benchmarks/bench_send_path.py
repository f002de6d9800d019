"""Send-path benchmark: the CPU a sample's MAVLink streams cost in `burnout run`'s loop.

    python benchmarks/bench_send_path.py                       # 1 kHz, ATTITUDE + HIGHRES_IMU
    python benchmarks/bench_send_path.py --rate 4000 --imu-only
    python benchmarks/bench_send_path.py --baseline main       # against main's code, same run
    python benchmarks/bench_send_path.py --paced --duration 3  # real time: cold caches

`telemetry.runner.Runner` as `burnout run` builds it: the elastic `normal` scenario,
MAVLink 2 to a loopback `udpout:` socket, no recording, unpaced (`speed=None`; `--paced`:
real time, where the send path runs after every wake-up from cold caches). Two
cases: `on`, ATTITUDE and HIGHRES_IMU at the sample rate (one of each per sample;
`--imu-only`: HIGHRES_IMU only), and `off`, the same streams at rate 0. The figure is
process CPU time (`time.process_time`: every thread, the prefetch worker's included) of
`Runner.run()` per sample, and the loop thread's CPU time (`time.thread_time`) inside
`MavlinkVehicle.on_sample` per sample (the send path alone: the model's and the
instruments' noise left out; the two clock reads inside it included, in every case);
`on - off` is what the every-sample frames cost. Beside it,
`ref-mavlink` (as benchmarks/bench_pacing.py's): pymavlink message objects, `msg.pack`
and a send of the same frames from precomputed values, nothing else.

Every case runs in a fresh interpreter (`--tree DIR` picks the code it imports), in
turns, `--repeats` times; the table gives medians and [ranges]. `--baseline REV` also
runs the cases on `git archive REV` of this repository, so the ratio new / baseline
comes from the same minutes of the same host. The load average is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _streams(rate_hz: float, imu_only: bool, hz: float) -> tuple[tuple[str, float], ...]:
    return ((("HIGHRES_IMU", hz),) if imu_only else (("ATTITUDE", hz), ("HIGHRES_IMU", hz)))


def one_case(case: str, duration_s: float, rate_hz: float, imu_only: bool,
             paced: bool = False) -> dict:
    """Run one case in this interpreter: CPU us per sample of Runner.run()."""
    import socket

    if case == "ref-mavlink":
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from bench_pacing import _values, ref_mavlink

        return ref_mavlink(_values(duration_s, rate_hz), rate_hz, imu_only)

    from sim.scenario import load_scenario
    from telemetry.runner import RunConfig, Runner

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    sink.bind(("127.0.0.1", 0))
    sc = load_scenario("normal").with_overrides({"duration_s": duration_s, "rate_hz": rate_hz})
    hz = rate_hz if case == "on" else 0.0
    cfg = RunConfig(sc, speed=1.0 if paced else None,
                    mavlink=(f"udpout:127.0.0.1:{sink.getsockname()[1]}",),
                    stream_rates=_streams(rate_hz, imu_only, hz), status="off")
    runner = Runner(cfg)
    vehicle = runner.vehicle
    on_sample = vehicle.on_sample
    spent = [0.0]
    clock = time.thread_time

    def timed_on_sample(*args) -> None:  # the send path alone, on the loop's thread
        c = clock()
        on_sample(*args)
        spent[0] += clock() - c

    vehicle.on_sample = timed_on_sample  # type: ignore[method-assign,assignment]
    c0 = time.process_time()
    summary = runner.run()
    cpu = time.process_time() - c0
    sink.close()
    return {"cpu_us_per_sample": 1e6 * cpu / summary.samples, "samples": summary.samples,
            "on_sample_us": 1e6 * spent[0] / summary.samples, "frames": summary.frames}


def _run_child(tree: Path, case: str, a) -> dict:
    cmd = [sys.executable, __file__, "--child", case, "--tree", str(tree),
           "--duration", str(a.duration), "--rate", str(a.rate)]
    if a.imu_only:
        cmd.append("--imu-only")
    if a.paced:
        cmd.append("--paced")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=tree)
    return json.loads(out.stdout.splitlines()[-1])


def _export(rev: str, into: Path) -> Path:
    """`git archive rev` of this repository, unpacked into `into`."""
    tar = into / "tree.tar"
    with open(tar, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, stdout=f)
    with tarfile.open(tar) as t:
        t.extractall(into / "tree", filter="data")
    return into / "tree"


def _cell(vals: list[float]) -> str:
    med = statistics.median(vals)
    return f"{med:.1f} [{min(vals):.1f}-{max(vals):.1f}]" if len(vals) > 1 else f"{med:.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds (5)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (1000)")
    ap.add_argument("--imu-only", action="store_true", help="HIGHRES_IMU only, every sample")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each case (medians)")
    ap.add_argument("--baseline", metavar="REV", help="also run git archive REV's code")
    ap.add_argument("--paced", action="store_true",
                    help="real time (speed 1) instead of unpaced: keep --duration short")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--tree", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        if a.tree:
            sys.path.insert(0, a.tree)
        print(json.dumps(one_case(a.child, a.duration, a.rate, a.imu_only, a.paced)))
        return 0
    load0 = os.getloadavg()
    print(f"# {os.cpu_count()} cores; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if a.baseline:
            trees = {f"baseline {a.baseline}": _export(a.baseline, Path(tmp)), **trees}
        res: dict[tuple[str, str, str], list[float]] = {}
        cases = ("on", "off")
        for _ in range(a.repeats):  # in turns: a change of load spreads over every case
            for label, tree in trees.items():
                for case in cases:
                    r = _run_child(tree, case, a)
                    for key in ("cpu_us_per_sample", "on_sample_us"):
                        res.setdefault((label, case, key), []).append(r[key])
            r = _run_child(ROOT, "ref-mavlink", a)
            res.setdefault(("ref", "", ""), []).append(r["cpu_us_per_sample"])
    what = "HIGHRES_IMU" if a.imu_only else "ATTITUDE + HIGHRES_IMU"
    how = "paced (real time)" if a.paced else "unpaced"
    print(f"\n{how} Runner, {a.duration:g} s at {a.rate:g} Hz, elastic normal, {what} every "
          f"sample, udpout loopback, no MCAP; CPU us per sample, median [range] of "
          f"{a.repeats}\n")
    for key, title in (("cpu_us_per_sample", "process CPU (every thread)"),
                       ("on_sample_us", "MavlinkVehicle.on_sample, the loop thread's CPU")):
        print(f"{title}:\n\n| code | streams on | streams off | on - off |\n|---|---|---|---|")
        for label in trees:
            on, off = res[(label, "on", key)], res[(label, "off", key)]
            diff = [x - y for x, y in zip(on, off, strict=True)]
            print(f"| {label} | {_cell(on)} | {_cell(off)} | {_cell(diff)} |")
        print(f"| ref-mavlink (pymavlink pack + send only) | {_cell(res[('ref', '', '')])}"
              " | | |\n")
    load1 = os.getloadavg()
    print(f"\nload average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
