"""Attitude dynamics of a sounding rocket after motor burnout (the paper's integrated method).

`sim` is the numeric core: vehicle and scenario data, the equations of motion, the
integrators, and (in their own modules) the structural and sensor models. It knows
nothing of the wire or of log files.
"""
