"""What the real-time loop computes ahead for each sample of a chunk: the attitude the wire
reports, the recorder's plain values (`channels.sample_head`) and the payload fields of
the MAVLink streams sent every sample (`MavlinkVehicle.fields_ahead`).

After each wake-up the loop's code runs from cold caches on the project's VM: the same
per-sample call costs three to four times what it costs when the loop runs back to back
(docs/benchmarks.md, "The emitter loop, seventh round": the attitude 7-8 against 2.3 us,
the recorder's tuple 10-11 against 3 us). So these are computed for a whole chunk in
the chunk's own phases, in the slack (`sim.instruments.InstrumentedStepper(annotate=)`,
after the readings), where the same code runs for many samples in a row; the sample's
deadline only picks them up. The numbers are the ones the per-sample calls give, bit for
bit: the same scalar functions on the same float64 values (`attitude_from`, `float()`),
only earlier (tests/test_sample_prep.py).
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import NamedTuple

from sim.instruments import Annotate, ImuSample
from sim.model import Observation
from telemetry.attitude import Attitude, attitude_from
from telemetry.channels import sample_head

__all__ = ["PREP_PIECE", "FieldsAhead", "Prepared", "prepare_chunks"]

# Samples prepared per phase: about 3 us each on the project's VM, so a phase stays near
# the chunk's others (0.1-0.2 ms).
PREP_PIECE = 32


# (t_s, readings, attitude) -> payload fields by stream name, or None
# (`MavlinkVehicle.fields_ahead`).
FieldsAhead = Callable[[float, ImuSample, Attitude], "dict[str, bytes] | None"]


class Prepared(NamedTuple):
    """One sample's attitude, its recorder values and its streams' payloads (None: none
    computed ahead), computed ahead."""

    attitude: Attitude
    head: tuple  # channels.sample_head
    fields: dict[str, bytes] | None


def prepare_chunks(fields_ahead: FieldsAhead | None = None) -> Annotate:
    """The `annotate` stage for `InstrumentedStepper`: each sample's `Prepared`, in
    phases of PREP_PIECE samples; `fields_ahead` gives the payloads (None: none)."""
    names = Observation.names()
    roll_i = names.index("roll_angle_rad")
    pitch_i = names.index("pitch_rad")
    yaw_i = names.index("yaw_rad")
    t_i = names.index("t_s")

    def annotate(o: Observation, readings: list[ImuSample]
                 ) -> Generator[None, None, list[Prepared]]:
        # Each field's values as Python floats (`tolist`: float() of each float64), one
        # row per sample: the tuple pack_sample builds from the sample's Observation.
        rows = list(zip(*[getattr(o, n).tolist() for n in names], strict=True))
        out: list[Prepared] = []
        for lo in range(0, len(rows), PREP_PIECE):
            yield
            for row, rd in zip(rows[lo:lo + PREP_PIECE], readings[lo:lo + PREP_PIECE],
                               strict=True):
                att = attitude_from(row[roll_i], row[pitch_i], row[yaw_i])  # attitude_of's
                out.append(Prepared(att, sample_head(row, rd, att), None if fields_ahead
                                    is None else fields_ahead(row[t_i], rd, att)))
        return out

    return annotate
