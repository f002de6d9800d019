"""Live Rerun viewing: gyro and attitude streamed to a Rerun viewer while the run goes on.

`burnout run --rerun` spawns the native viewer (`rerun` from rerun-sdk) and streams to
it; `--rerun-connect URL` streams to a viewer or server already running (e.g.
`rerun+http://127.0.0.1:9876/proxy`). Batches go out with `rr.send_columns` (one call
per series per batch, never one `rr.log` per sample), on two timelines: `sim_time`
(the simulated time, s) and `wall_time` (the emission time, as the MCAP log times).

Entities: /imu/gyro/{x,y,z} (rad/s), /attitude/{roll,pitch,yaw} (rad), and /rocket, a
Transform3D with the attitude quaternion, child of the frame at / (the flight path; a
whole flight's local NED: telemetry.attitude), with an
arrow along the body x axis, so a 3D view shows the vehicle turning. A dropout (NaN) is
a gap, not a point.
"""

from __future__ import annotations

import numpy as np

from sim.errors import InputError
from telemetry.channels import WallClock

AXES = ("x", "y", "z")
ANGLES = ("roll", "pitch", "yaw")
APPLICATION_ID = "burnout_run"


class RerunLive:
    """A live sink (`telemetry.live.LiveSink`) streaming to Rerun.

    Exactly one of: `spawn` (start a native viewer), `connect` (a gRPC URL), `save` (an
    .rrd file: what the tests and a headless machine use)."""

    def __init__(self, *, spawn: bool = False, connect: str | None = None,
                 save: str | None = None, recording_id: str | None = None) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        field = "rerun_connect" if connect is not None else "rerun"  # RunConfig's field
        try:
            if save is not None:
                self.rec.save(save)
                self.target = save
            elif connect is not None:
                self.rec.connect_grpc(connect)
                self.target = connect
            elif spawn:
                self.rec.spawn()
                self.target = "spawned viewer"
            else:
                raise ValueError("RerunLive: give spawn, connect or save")
        except (OSError, RuntimeError) as exc:  # no viewer binary, no display, bad URL
            raise InputError(f"cannot stream to Rerun: {exc}", origin=field) from None
        self.rows = dict.fromkeys([f"/imu/gyro/{a}" for a in AXES]
                                  + [f"/attitude/{a}" for a in ANGLES] + ["/rocket"], 0)
        for a in AXES:
            rr.log(f"/imu/gyro/{a}", rr.SeriesLines(names=[f"gyro {a} (rad/s)"]), static=True,
                   recording=self.rec)
        for a in ANGLES:
            rr.log(f"/attitude/{a}", rr.SeriesLines(names=[f"{a} (rad)"]), static=True,
                   recording=self.rec)
        rr.log("/rocket/axis", rr.Arrows3D(vectors=[[1.0, 0.0, 0.0]], origins=[[0, 0, 0]]),
               static=True, recording=self.rec)

    def describe(self) -> str:
        return f"Rerun: {self.target}"

    def write(self, items: list[tuple], clock: WallClock) -> None:
        """Send one batch of packed samples (see telemetry.channels.pack_sample)."""
        rr = self.rr
        rows = [it for it in items if it[0] is not None]
        if not rows:
            return
        # item layout: index, values, gyro, accel, yaw trace, euler, q, valid, frames, logs
        t = np.array([it[1][0] for it in rows])  # t_s is the Observation's first field
        wall = np.array([clock.ns(x) for x in t], dtype="datetime64[ns]")
        gyro = np.array([it[2] for it in rows], dtype=float)
        euler = np.array([it[5] for it in rows], dtype=float)
        q = np.array([it[6] for it in rows], dtype=float)  # w, x, y, z

        def series(path: str, y: np.ndarray) -> None:
            ok = np.isfinite(y)
            if ok.any():
                rr.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=t[ok]),
                                               rr.TimeColumn("wall_time", timestamp=wall[ok])],
                                columns=rr.Scalars.columns(scalars=y[ok]), recording=self.rec)
                self.rows[path] += int(ok.sum())

        for i, a in enumerate(AXES):
            series(f"/imu/gyro/{a}", gyro[:, i])
        for i, a in enumerate(ANGLES):
            series(f"/attitude/{a}", euler[:, i])
        ok = np.isfinite(q).all(axis=1)
        if ok.any():
            rr.send_columns("/rocket", indexes=[rr.TimeColumn("sim_time", duration=t[ok]),
                                                rr.TimeColumn("wall_time", timestamp=wall[ok])],
                            columns=rr.Transform3D.columns(quaternion=q[ok][:, [1, 2, 3, 0]]),
                            recording=self.rec)
            self.rows["/rocket"] += int(ok.sum())

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
