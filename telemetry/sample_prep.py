"""What the real-time loop computes ahead for each sample of a chunk: the attitude the wire
reports and the recorder's plain values (`channels.sample_head`).

After each wake-up the loop's code runs from cold caches on the project's VM: the same
per-sample call costs three to four times what it costs when the loop runs back to back
(docs/benchmarks.md, "The emitter loop, seventh round": the attitude 7-8 against 2.3 us,
the recorder's tuple 10-11 against 3 us). So these two are computed for a whole chunk in
the chunk's own phases, in the slack (`sim.instruments.InstrumentedStepper(annotate=)`,
after the readings), where the same code runs for many samples in a row; the sample's
deadline only picks them up. The numbers are the ones the per-sample calls give, bit for
bit: the same scalar functions on the same float64 values (`attitude_of`, `float()`),
only earlier (tests/test_sample_prep.py).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple

from sim.instruments import Annotate, ImuSample
from sim.model import Observation
from telemetry.attitude import Attitude, euler_to_quaternion, wrap_pi
from telemetry.channels import sample_head

__all__ = ["PREP_PIECE", "Prepared", "prepare_chunks"]

# Samples prepared per phase: about 3 us each on the project's VM, so a phase stays near
# the chunk's others (0.1-0.2 ms).
PREP_PIECE = 32


class Prepared(NamedTuple):
    """One sample's attitude and its recorder values, computed ahead."""

    attitude: Attitude
    head: tuple  # channels.sample_head


def prepare_chunks() -> Annotate:
    """The `annotate` stage for `InstrumentedStepper`: each sample's `Prepared`, in
    phases of PREP_PIECE samples."""
    names = Observation.names()
    roll_i = names.index("roll_angle_rad")
    pitch_i = names.index("pitch_rad")
    yaw_i = names.index("yaw_rad")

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
                # attitude_of's arithmetic, on the same values.
                roll = wrap_pi(row[roll_i])
                pitch, yaw = row[pitch_i], row[yaw_i]
                att = Attitude(roll, pitch, yaw, euler_to_quaternion(roll, pitch, yaw))
                out.append(Prepared(att, sample_head(row, rd, att)))
        return out

    return annotate
