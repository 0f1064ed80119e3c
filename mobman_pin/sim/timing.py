"""The timing rules of a run: plant steps per control period, kept samples.

A scenario checks its timing with these rules when it is read and the
simulator applies them when it runs, so both refuse the same periods with
the same words.
"""

from __future__ import annotations

from ..common.validation import check_positive
from ..exceptions import ParameterError

#: Relative tolerance on dt_control / dt_plant being a whole number.
PERIOD_RATIO_TOLERANCE: float = 1e-9

#: Most plant steps per control period: a finer plant step is a mistake (and
#: a run the clock could not interrupt between periods).
MAX_SUBSTEPS: int = 10**5


def control_substeps(dt_control: float, dt_plant: float) -> int:
    """Number of plant steps per control period (periods in [s]); they must
    divide evenly, at most :data:`MAX_SUBSTEPS` of them.

    Raises:
        ParameterError: A period that is not positive, a control period
            that is not a whole multiple of the plant step, or more than
            :data:`MAX_SUBSTEPS` plant steps in one.
    """
    for name, value in (("dt_control", dt_control), ("dt_plant", dt_plant)):
        check_positive(name, value, "must be a positive number of seconds")
    ratio = dt_control / dt_plant
    n = round(ratio)
    if n < 1 or abs(ratio - n) > PERIOD_RATIO_TOLERANCE * max(1.0, ratio):
        raise ParameterError("dt_control", dt_control, f"must be a whole multiple of dt_plant = {dt_plant}")
    if n > MAX_SUBSTEPS:
        raise ParameterError(
            "dt_plant",
            dt_plant,
            f"gives {n} plant steps per control period of "
            f"dt_control = {dt_control:g} s; at most {MAX_SUBSTEPS} are allowed (dt_plant >= "
            f"{dt_control / MAX_SUBSTEPS:g} s)",
        )
    return n


def check_record_every(record_every: object) -> int:
    """record_every: a whole number >= 1 (keep every Nth sample).

    Raises:
        ParameterError: Anything else.
    """
    if not (isinstance(record_every, int) and not isinstance(record_every, bool) and record_every >= 1):
        raise ParameterError("record_every", record_every, "expected a whole number >= 1 (1: every sample)")
    return record_every
