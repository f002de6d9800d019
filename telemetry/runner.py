"""The real-time run loop behind `burnout run`: step, pace, send, record.

Per sample k: the Stepper computes the sample (ahead of its deadline, in the slack
of the previous period), the pacer releases it at t0 + k / (rate * speed), then the
MAVLink vehicle sends whatever streams are due, the plain-UDP sender sends one
datagram, the recorder queues it, and the vehicle answers whatever arrived. A
PARAM_SET retunes the Stepper at once, so the change shows from the next sample.

Time in every sink is simulated time since boot (sample k is at k / rate).

Start-up order: the links open and the vehicle sends its first HEARTBEAT (MAV_STATE_BOOT)
before the model is built (which imports scipy and takes most of the start-up), so a
ground station sees the vehicle at once.
"""

from __future__ import annotations

import sys
import threading
import time
from array import array
from collections.abc import Callable
from typing import TYPE_CHECKING, TextIO, cast

from sim.errors import InputError
from telemetry import udp_plain
from telemetry.fault_spec import SCENARIO_FIELD
from telemetry.faults import (
    FaultEvent,
    FaultParams,
    FaultSpecError,
    FaultyLink,
    assign,
    frame_holders,
    holding,
    lazy_fault_rngs,
)
from telemetry.links import open_link, parse_endpoint, wake_fds
from telemetry.pacing import PacedCollector, Pacer
from telemetry.run_config import (
    RunConfig,
    RunConfigError,
    RunSummary,
    check_realtime,
    recording_metadata,
)
from telemetry.run_status import (
    end_notes,
    flight_event_text,
    link_state,
    udp_dropout_flags,
    watch_hint,
)

if TYPE_CHECKING:
    from sim.instruments import ImuSample
    from sim.integrate import Stepper
    from telemetry.attitude import Attitude
    from telemetry.flight_feed import FlightFeed
    from telemetry.mavlink_vehicle import MavlinkVehicle
    from telemetry.sample_prep import Prepared

SWITCH_INTERVAL_S = 5e-5
# Above this many samples per wall second a period leaves no slack that fits a chunk's
# phases (up to 0.2 ms each at 128 samples; the loop's own work is 0.1-0.2 ms a sample):
# the next chunk is then started a whole chunk ahead, one phase run each time the loop
# is on time (sim.lookahead `pace_phases`). Measured on the 2-core VM (docs/benchmarks.md):
# at 4 kHz p99 lateness 3-4 ms with a worker thread (the GIL), 0.7-1.3 ms spread; at
# 2 kHz 1.6 ms with the 1 kHz policy, 1.1-1.2 ms spread; 64-sample chunks no better and
# 10 % more CPU.
SLACK_PHASES_MAX_HZ = 1500.0
# Of a sample period's slack, what the next sample's own work before its deadline (taking
# the sample, its attitude) and a wake-up need: the chunk's phases keep out of it.
NEXT_SAMPLE_GUARD_S = 1e-4
# Samples computed at once, by the model and the instruments (in phases, in the slack
# after a sample is sent: sim.lookahead): a chunk's fixed costs (coefficient tables, the
# step maps' set-up, numpy call overheads) over more samples (33 us a sample at 128
# against 42 at 64), each phase within a 1 kHz period's slack (up to 0.2 ms at 128:
# sim.lookahead).
LOOKAHEAD_SAMPLES = 128


class Runner:
    """A configured run: links are open after construction (so their ports are known)."""

    def __init__(self, config: RunConfig, *, status_stream: TextIO | None = None) -> None:
        from telemetry.mavlink_vehicle import VehicleConfig

        self.config = config
        self.status_stream = status_stream if status_stream is not None else sys.stderr
        sc = config.scenario
        if config.mavlink_version not in (1, 2):
            raise RunConfigError("mavlink_version",
                                 f"expected 1 or 2, got {config.mavlink_version}")
        if config.signing_key is not None and config.mavlink_version != 2:
            raise RunConfigError("signing_key", "signing needs MAVLink 2, not MAVLink 1")
        if not 1 <= config.sysid <= 255:
            raise RunConfigError("sysid", f"expected 1..255, got {config.sysid}")
        check_realtime(config)
        endpoints = []
        for url in config.mavlink:
            try:
                endpoints.append(parse_endpoint(url))
            except ValueError as exc:
                raise RunConfigError("mavlink", str(exc)) from None
        fault_specs = self._fault_specs([ep.url for ep in endpoints])
        self.links: list[FaultyLink] = []
        self._t_link_s = 0.0
        self.fault_events = 0
        self._early_faults: list[dict] | None = []
        try:
            rngs = lazy_fault_rngs(sc.seed, len(endpoints))
            for ep, spec, rng in zip(endpoints, fault_specs, rngs, strict=True):
                try:
                    inner = open_link(ep)
                except ValueError as exc:
                    raise RunConfigError("mavlink", str(exc)) from None
                # Every link is wrapped (a pass-through without faults) so that the FLT_*
                # parameters can switch faults on at run time.
                self.links.append(FaultyLink(inner, spec, rng, self._link_clock, self._on_fault))
            self.udp = udp_plain.UdpSender(config.udp, config.udp_format) if config.udp else None
            self.recorder = None
            self.live = None
            self._outputs: list = []
            self._log_lines: list[str] = []
            scenario_values = {
                "restoring_scale": sc.restoring_scale, "damping_scale": sc.damping_scale,
                "roll_rate_scale": sc.roll_rate_scale, "bent_payload": sc.bent_payload,
                "arbitrary_moment": sc.arbitrary_moment, "vibratory_scale": sc.vibratory_scale,
            }
            try:
                self.vehicle = _make_vehicle(
                    self.links,
                    VehicleConfig(sysid=config.sysid, mavlink_version=config.mavlink_version,
                                  hil=config.hil, rates_hz=config.stream_rates,
                                  signing_key=config.signing_key, flight=sc.flight),
                    scenario_values,
                    on_param=self._retune,
                    log=self.log,
                    link_params=FaultParams(self.links),
                )
            except ValueError as exc:
                raise RunConfigError("stream_rates", str(exc)) from None
            # The vehicle is there (booting) before the model is: one heartbeat now.
            self.vehicle.heartbeat()
            self._build_model()
            self.vehicle.sensor_faults = self.sensor_faults
            # Last, once every input is known good: no stray file for a bad flag.
            if config.mcap:
                from telemetry.mcap_recorder import McapRecorder

                try:
                    # Paced, the loop hands the samples to the writer itself, in its slack
                    # (McapRecorder.pump): no sender thread to wait for the GIL from.
                    self.recorder = McapRecorder(config.mcap, self._metadata(),
                                                 on_error=self._recording_failed,
                                                 pumped=config.speed is not None)
                except OSError as exc:
                    raise RunConfigError("mcap", f"cannot write {config.mcap}: {exc}") from None
                for line in self._log_lines:  # e.g. bandwidth notes from the vehicle
                    self.recorder.log(0.0, line)
            self.live = self._live_feed()
            self._connect_outputs()
            for event in self._early_faults or ():  # the boot heartbeat's, before any output
                for o in self._outputs:
                    o.fault(event)
            self._early_faults = None
            for sink in self.live.sinks if self.live is not None else ():
                self.log(f"live: {sink.describe()}")
        except BaseException:
            self._close_links()
            self.close_outputs()  # a live port taken after the recording began, say
            udp = getattr(self, "udp", None)
            if udp is not None:
                udp.close()
            if getattr(self, "stepper", None) is not None:
                self.stepper.close()
            raise
        self._tty = config.status == "auto" and self.status_stream.isatty()
        self.pacer = Pacer(sc.rate_hz, config.speed,
                           realtime_priority=config.realtime_priority)

    def _build_model(self) -> None:
        """The vehicle model, the integrator and the instruments (imports scipy)."""
        from sim.instruments import InstrumentedStepper, build_instruments
        from sim.integrate import Stepper
        from sim.model import build_model
        from sim.vehicle import load_vehicle
        from telemetry.sample_prep import prepare_chunks

        config, sc = self.config, self.config.scenario
        self.stepper: Stepper
        self.vehicle_model = load_vehicle(config.vehicle_file or sc.vehicle)
        self.sensor_faults = self._sensor_faults()
        self.flight: FlightFeed | None = None
        high_rate = sc.rate_hz * (config.speed or 0.0) > SLACK_PHASES_MAX_HZ
        if sc.flight:
            # The whole flight (issue 14): trajectory, attitude and flight instruments
            # computed now, before the pacer starts; the loop looks sample k up.
            from telemetry.flight_feed import FlightStepper, build_flight

            run, self.flight = build_flight(sc, self.vehicle_model, sc.seed)
            self.model = None
            self.stepper = FlightStepper(run.observation)  # type: ignore[assignment]
            self.vehicle.set_flight_home(run.trajectory.conditions.site)
        elif sc.two_body:  # the payload on its joint (sim.twobody): the gyros' body
            from sim.twobody_stepper import TwoBodyStepper

            self.model = None
            self.stepper = TwoBodyStepper(self.vehicle_model, sc, 1.0 / sc.rate_hz,  # type: ignore[assignment]
                                          prefetch=config.prefetch)
        else:
            self.model = build_model(self.vehicle_model, sc)
            # Prefetch: the next chunk of samples is computed in phases in the slack after
            # each sample (spread out at high rates: SLACK_PHASES_MAX_HZ), so no sample's
            # deadline pays a whole chunk (2-4 ms elastic).
            self.stepper = Stepper(self.model, 1.0 / sc.rate_hz, prefetch=config.prefetch,
                                   lookahead=LOOKAHEAD_SAMPLES)
        if high_rate and hasattr(self.stepper, "pace_phases"):
            self.stepper.pace_phases(LOOKAHEAD_SAMPLES, LOOKAHEAD_SAMPLES)
        every_hz = sc.rate_hz / 2  # the streams sent at every sample, or nearly

        def fields_ahead(t_s: float, rd: ImuSample, att: Attitude) -> dict[str, bytes] | None:
            return self.vehicle.fields_ahead(t_s, rd, att, every_hz)

        # The one instrument pipeline (sim.instruments): the scenario's sensor faults,
        # then the flag's, so that its `stuck` wins over the scenario's. With it, for the
        # paper's window (a whole flight looks its attitudes up), each sample's attitude,
        # recorder values and stream payloads, computed in the chunk's phases rather than
        # at the sample's deadline (telemetry.sample_prep).
        self.instruments = InstrumentedStepper(self.stepper, build_instruments(
            self.vehicle_model, sc, config.sensors, extra_faults=self._extra_sensor_faults),
            lookahead=LOOKAHEAD_SAMPLES,
            annotate=None if self.flight is not None else prepare_chunks(fields_ahead))

    def _fault_specs(self, urls: list[str]):
        c = self.config
        try:
            return assign(c.faults or c.scenario_link_faults, urls)
        except FaultSpecError as exc:
            if c.faults:
                raise RunConfigError("faults", str(exc)) from None
            raise InputError(str(exc), origin=c.scenario_origin or c.scenario.name,
                             field=SCENARIO_FIELD) from None

    def _sensor_faults(self):
        """The run's sensor faults, the scenario's then the flag's (the order in which the
        instruments apply them): the vehicle reports their windows (SYS_STATUS, STATUSTEXT)."""
        from sim.sensor_faults import parse_sensor_faults

        c = self.config
        self._extra_sensor_faults = parse_sensor_faults(c.sensor_faults, "sensor_faults")
        return (parse_sensor_faults(c.scenario.sensor_faults,
                                    c.scenario_origin or c.scenario.name, "sensor_faults")
                + self._extra_sensor_faults)

    # ----- outputs: the recording and the live viewers (telemetry.live) ------------

    def _live_feed(self):
        """The live sinks the config asks for, behind one feed; None when there are none."""
        c = self.config
        if c.foxglove is None and not c.rerun and c.rerun_connect is None:
            return None
        from sim.model import Observation
        from telemetry.channels import WallClock
        from telemetry.live import LiveFeed

        sinks: list = []
        try:
            if c.foxglove is not None:
                from telemetry.foxglove_live import FoxgloveLive, parse_hostport

                host, port = parse_hostport(c.foxglove)
                sinks.append(FoxgloveLive(Observation.names(), host, port))
            if c.rerun or c.rerun_connect is not None:
                from telemetry.rerun_live import RerunLive

                sinks.append(RerunLive(spawn=c.rerun_connect is None,
                                       connect=c.rerun_connect))
        except BaseException:
            for sink in sinks:
                sink.close()
            raise
        return LiveFeed(sinks, Observation.names(), WallClock(time.time_ns(), c.speed))

    def _connect_outputs(self) -> None:
        """Hand the vehicle's frames (those sent before included) to the recording and the
        live viewers."""
        outs = [o for o in (self.recorder, self.live) if o is not None]
        self._outputs = outs
        if not outs:
            self.vehicle.set_recorder(None)
        elif len(outs) == 1:
            self.vehicle.set_recorder(outs[0].frame)
        else:
            def on_frame(t_s: float, frame: bytes, name: str) -> None:
                for o in outs:
                    o.frame(t_s, frame, name)

            self.vehicle.set_recorder(on_frame)

    def _start_clock(self) -> None:
        """Sample 0 is due now: its wall-clock time dates every recorded and live message."""
        now_ns = time.time_ns()
        for o in self._outputs:
            o.set_time_origin(now_ns, self.config.speed)

    def close_outputs(self) -> None:
        """Finalise the recording and close the live viewers; idempotent, and safe to call
        from a signal handler (the MCAP writer finishes the file whatever happens here)."""
        recorder = getattr(self, "recorder", None)
        if recorder is not None:
            recorder.close()
        live = getattr(self, "live", None)
        if live is not None:
            live.close()

    def _link_clock(self) -> float:
        return self._t_link_s

    def _on_fault(self, event: FaultEvent) -> None:
        self.fault_events += 1
        if self._outputs:
            for o in self._outputs:
                o.fault(event.as_dict())
        elif self._early_faults is not None:  # the boot heartbeat's, before any output opens
            self._early_faults.append(event.as_dict())

    def _recording_failed(self, error: str) -> None:
        # Called from the recorder's sender thread: the emission goes on.
        self.log(f"MCAP recording stopped: {error}; the run goes on without it "
                 f"(what was written is recoverable: docs/mcap-recovery.md)")

    def _metadata(self) -> dict[str, dict[str, str]]:
        return recording_metadata(self.config, self.vehicle_model, self.links)

    # ----- callbacks --------------------------------------------------------------

    def _retune(self, name: str, value: float | bool) -> bool:
        if not hasattr(self, "stepper") or getattr(self, "flight", None) is not None:
            return False  # the model is not built yet, or a precomputed whole flight
        try:
            model = self.stepper.model.retuned(**{name: value})
        except (InputError, ValueError):
            return False
        self.instruments.retune(model)
        return True

    def log(self, text: str) -> None:
        """An event: to stderr (one line) and to the recording."""
        # Before the model is built (a note from the vehicle's constructor): t = 0.
        t = self.stepper.t_s if hasattr(self, "stepper") else 0.0
        self._log_lines.append(text)
        for o in getattr(self, "_outputs", ()):  # also called while the vehicle is built
            o.log(t, text)
        if self.config.status != "off":
            prefix = "\r\x1b[K" if self._tty_active() else ""
            print(f"{prefix}burnout: t={t:.3f} s: {text}", file=self.status_stream, flush=True)

    def _event(self, text: str) -> None:
        """A milestone of the run: STATUSTEXT to the ground stations and a /log entry in
        the recording (the start line and the summary say it on stderr already)."""
        self.vehicle.statustext(text, log=False)
        for o in self._outputs:
            o.log(self.vehicle.t_s, text)

    def _tty_active(self) -> bool:
        return getattr(self, "_tty", False)

    # ----- status -----------------------------------------------------------------

    def _status(self, k: int, final: bool = False) -> None:
        if self.config.status == "off":
            return
        st = self.pacer.stats()
        line = (f"t={self.stepper.t_s:7.3f} s  samples={st.samples}  "
                f"late={st.late} (>{self.pacer.late_threshold_s * 1e3:.2f} ms after due)  "
                f"max late={st.max_lateness_s * 1e3:.2f} ms  "
                f"links: {link_state(self.links, self.vehicle.gcs_seen_on)}")
        if self._tty:
            end = "\n" if final else ""
            print(f"\r\x1b[K{line}", end=end, file=self.status_stream, flush=True)
        else:
            print(f"burnout: {line}", file=self.status_stream, flush=True)

    def start_line(self) -> str:
        """One line for the start of a run: what runs, where it goes, how to watch it."""
        c, sc = self.config, self.config.scenario
        speed = "as fast as possible" if c.speed is None else (
            "real time" if c.speed == 1 else f"{c.speed:g}x real time")
        if c.realtime_priority is not None:
            speed += f" (SCHED_FIFO {c.realtime_priority})"
        where = ", ".join(c.mavlink) or "no MAVLink"
        if c.udp:
            where += f", plain UDP {c.udp} ({c.udp_format})"
        rec = f"MCAP {c.mcap}" if c.mcap else "no recording"
        hints = [w for w in (watch_hint(lk.endpoint.url) for lk in self.links) if w]
        live = [sink.describe() for sink in (self.live.sinks if self.live is not None else ())]
        # The live viewers: where they are when on, how to have them when off.
        hints += live or ["live: add `foxglove` (ws://127.0.0.1:8765) or `rerun`"]
        watch = "; ".join(hints)
        span = (f"{sc.duration_s:g} s" if self.flight is None else
                f"whole flight {min(sc.duration_s, float(self.flight.t_s[-1])):.2f} s")
        return (f"run {sc.name}: {span} at {sc.rate_hz:g} Hz, {speed}; MAVLink "
                f"{where}; {rec}" + (f"; watch: {watch}" if watch else ""))

    # ----- the loop ---------------------------------------------------------------

    def run(self, stop: threading.Event | None = None) -> RunSummary:
        """Run to the end of the scenario (or until `stop` is set / Ctrl-C); finalise."""
        import numpy as np

        from telemetry.attitude import attitude_of
        from telemetry.channels import pack_flight
        from telemetry.mavlink_vehicle import mav

        stop = stop or threading.Event()
        sc = self.config.scenario
        flight = self.flight
        # A whole flight: its samples up to duration_s (sim.flight always computes the
        # boost whole; the run stops where the scenario says).
        n = (round(sc.duration_s * sc.rate_hz) if flight is None
             else int(np.searchsorted(flight.t_s, sc.duration_s + 1e-9, side="right")) - 1)
        lateness = array("d") if self.config.record_lateness else None
        interrupted = False
        status_every = 0.2 if self._tty else 5.0
        next_status = time.monotonic() + status_every
        k = 0
        v = self.vehicle
        paced = self.config.speed is not None
        collector = PacedCollector(paced)
        collector.start()
        switch = sys.getswitchinterval()
        if self.config.speed is not None:
            # A paced run has no thread of its own beside the loop (the chunks and the
            # recording's hand-over run in its slack), but a live viewer's may hold the
            # GIL for a whole switch interval (5 ms by default) when the loop wakes up: a
            # short interval bounds that wait (forced only while another thread waits).
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        # A signal during start-up (before the loop): no flight, straight to finalising.
        interrupted = stop.is_set()
        try:
            v.heartbeat()  # MAV_STATE_BOOT: the vehicle is there, the flight not yet
            v.service()
            if not interrupted:
                self._event(f"burnout {sc.name}: {sc.duration_s:g} s at {sc.rate_hz:g} Hz")
                v.set_state(mav.MAV_STATE_ACTIVE)
                obs, rd = self.instruments.first()  # before t0: sample 0 is not late
                self.instruments.prime()  # and sample 1 does not pay the first chunk
                self.pacer.start()
                self._start_clock()
            live = self.live
            recorder = self.recorder
            pacer = self.pacer
            fds = wake_fds(self.links)
            holders = frame_holders(self.links)
            # The next chunk of samples is computed in phases in the slack after each
            # sample (sim.lookahead: no worker thread to wait for the GIL from).
            ahead = self.instruments if self.config.speed is not None else None
            clock = time.monotonic
            for k in range(0 if interrupted else n + 1):
                if k:
                    obs, rd = self.instruments.advance()
                prep = cast("Prepared | None", self.instruments.annotation if k else None)
                att = (prep.attitude if prep is not None else attitude_of(obs)
                       if flight is None else flight.attitudes.at(k))
                self._t_link_s = float(obs.t_s)
                late = pacer.wait(k, fds)
                if lateness is not None:
                    lateness.append(late)
                t = float(obs.t_s)
                fs = None
                if flight is not None:
                    fs = flight.at(k)
                    v.set_flight(fs)
                    for e in fs.events:
                        self._event(flight_event_text(e, fs))
                elif k == 0:
                    self._event("motor burnout: t = 0 s, free flight begins")
                v.on_sample(t, obs, rd, att, None if prep is None else prep.fields)
                if self.udp is not None:
                    flags = udp_plain.FLAG_IDEAL if self.config.sensors is None else 0
                    if not rd.all_valid:
                        flags |= udp_dropout_flags(rd)
                    self.udp.send(udp_plain.UdpSample(
                        self.udp.seq, t, rd.gyro_rad_s, rd.yaw_gyro_rad, rd.accel_m_s2,
                        (att.roll_rad, att.pitch_rad, att.yaw_rad), flags,
                        flight=None if fs is None else udp_plain.UdpFlight.of(fs),
                    ))
                packed = (None if fs is None or flight is None
                          else pack_flight(fs, flight.site.altitude_m))
                head = None if prep is None else prep.head
                if self.recorder is not None:
                    self.recorder.sample(k, obs, rd, att, packed, head)
                if live is not None:
                    live.sample(k, obs, rd, att, packed, head)
                # The links are read only when something arrived (the pacer watched their
                # sockets while it slept), frames are held, or parameters wait to go out.
                if (fds is None or pacer.input_ready or v.table.pending
                        or (holders and holding(holders))):
                    pacer.input_ready = False
                    v.service()  # (where a FLT_* parameter may turn a link's faults on)
                    fds = wake_fds(self.links)
                    holders = frame_holders(self.links)
                if stop.is_set():
                    interrupted = True
                    break
                now = clock()
                if now >= next_status:
                    next_status = now + status_every
                    self._status(k)
                if now >= collector.next_s:
                    collector.collect(now)
                if paced:
                    slack_end = pacer.deadline(k + 1) - pacer.margin_s - NEXT_SAMPLE_GUARD_S
                    time_left = lambda end=slack_end: end - clock()  # noqa: E731
                    if recorder is not None:
                        recorder.pump(time_left)
                    if ahead is not None:
                        ahead.work(time_left)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            sys.setswitchinterval(switch)
            collector.stop()
            self.pacer.stop()
        samples = self.pacer.samples
        try:
            self._event(f"end of run{' (interrupted)' if interrupted else ''}: {samples} "
                        f"samples, t = {v.t_s:.3f} s")
            v.set_state(mav.MAV_STATE_STANDBY)
            self._linger(stop)
        except KeyboardInterrupt:
            interrupted = True
        self._status(k, final=True)
        return self._finish(samples, interrupted, lateness)

    def _linger(self, stop: threading.Event) -> None:
        """Keep answering in STANDBY for linger_s (wall time), heartbeats at 1 Hz."""
        if self.config.linger_s <= 0:
            return
        start = time.monotonic()
        end = start + self.config.linger_s
        next_hb = time.monotonic() + 1.0
        t_end = self._t_link_s
        while not stop.is_set() and time.monotonic() < end:
            # Link time runs on in STANDBY, so delayed frames still come out.
            self._t_link_s = t_end + (time.monotonic() - start) * (self.config.speed or 1.0)
            self.vehicle.service()
            if time.monotonic() >= next_hb:
                next_hb += 1.0
                self.vehicle.heartbeat()
            time.sleep(0.002)

    def _close_links(self) -> None:
        for lk in self.links:
            lk.close()

    def _finish(self, samples: int, interrupted: bool, lateness: array | None) -> RunSummary:
        self.stepper.close()
        for lk in self.links:
            if isinstance(lk, FaultyLink):
                lk.flush()  # frames still delayed or queued in the radio go out now
        mcap_stats = self.recorder.close() if self.recorder is not None else None
        if self.live is not None:
            self.live.close()
        if self.udp is not None:
            self.udp.close()
        self._close_links()
        notes, faults = end_notes(self.vehicle, self.links, mcap_stats, self.live)
        return RunSummary(
            samples=samples,
            pacer=self.pacer.stats(),
            interrupted=interrupted,
            sim_time_s=self.stepper.t_s,
            frames=dict(self.vehicle.counts),
            parse_errors=self.vehicle.parse_errors,
            refused=self.vehicle.refused,
            udp_sent=self.udp.sent if self.udp else 0,
            mcap=mcap_stats,
            notes=notes,
            lateness_s=lateness,
            faults=faults,
        )


def _make_vehicle(*args, **kwargs) -> MavlinkVehicle:
    from telemetry.mavlink_vehicle import MavlinkVehicle

    return MavlinkVehicle(*args, **kwargs)


def run(config: RunConfig, stop: threading.Event | None = None,
        status_stream: TextIO | None = None,
        on_ready: Callable[[Runner], None] | None = None) -> RunSummary:
    """Build a Runner and run it."""
    runner = Runner(config, status_stream=status_stream)
    if on_ready is not None:
        on_ready(runner)
    return runner.run(stop)
