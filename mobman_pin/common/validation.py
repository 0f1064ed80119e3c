"""Checks at the package's boundaries: numbers, vectors, names and choices.

Every check either returns the value in its canonical form or raises
:class:`~mobman_pin.exceptions.ParameterError` (or ConfigurationError for
state vectors) naming the parameter and the value. The records of the
package (gains, references, disturbances, scenarios, ...) validate
themselves once, when they are built, with these functions, so that one rule
has one implementation and one message.
"""

from __future__ import annotations

import math
import re
from difflib import get_close_matches
from typing import Iterable, Sequence

import numpy as np

from ..exceptions import ConfigurationError, ParameterError

#: A name that becomes a file name (NAME.npz, a variant's VARIANT.html, ...):
#: letters, digits, _ . -, starting with a letter or digit, at most 100 characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")

#: An angle written as text: "pi/2", "-pi/4", "2*pi/3", "0.5 pi".
_ANGLE = re.compile(r"^\s*([+-]?)\s*(\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+\.?\d*))?\s*$")


def number(name: str, value: object, *, positive: bool = False, nonnegative: bool = False, unit: str = "") -> float:
    """``value`` as a finite float, or ParameterError.

    Args:
        name: The parameter's name in messages (``controller.kp``).
        value: An int or float, or an angle written as text ("-pi/4"); a
            bool is refused (``true`` is not a gain).
        positive: Require value > 0.
        nonnegative: Require value >= 0.
        unit: Appended to the range in messages (``" s"``).
    """
    if isinstance(value, str) and (match := _ANGLE.match(value)):
        sign, factor, divisor = match.groups()
        try:
            out = (-1 if sign == "-" else 1) * float(factor or 1) * math.pi / float(divisor or 1)
        except (ValueError, ZeroDivisionError):
            raise ParameterError(name, value, "expected a number (angles may be written 'pi/2')") from None
    elif isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(name, value, "expected a number (angles may be written 'pi/2')")
    else:
        try:
            out = float(value)
        except OverflowError:
            raise ParameterError(name, value, "must be finite") from None
    if not math.isfinite(out):
        raise ParameterError(name, value, "must be finite")
    if positive and not out > 0:
        raise ParameterError(name, value, f"must be > 0{unit}")
    if nonnegative and not out >= 0:
        raise ParameterError(name, value, f"must be >= 0{unit}")
    return out


def numbers(
    name: str,
    value: object,
    length: int | None = None,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_scalar: bool = False,
) -> tuple[float, ...]:
    """``value`` (a list or tuple of numbers) as a tuple of finite floats.

    Args:
        length: The required length, or None for any non-empty length.
        allow_scalar: Accept a single number as a one-entry tuple.
    """
    if allow_scalar and not isinstance(value, (list, tuple, np.ndarray)):
        value = (value,)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise ParameterError(name, value, "expected a list of numbers")
    if length is not None and len(value) != length:
        raise ParameterError(name, value, f"expected {length} numbers, got {len(value)}")
    if length is None and not value:
        raise ParameterError(name, value, "expected at least one number")
    return tuple(number(f"{name}[{i}]", v, positive=positive, nonnegative=nonnegative) for i, v in enumerate(value))


def names(name: str, value: object, length: int | None = None) -> tuple[str, ...]:
    """``value`` (a list of non-empty strings) as a tuple."""
    if (
        isinstance(value, str)
        or not isinstance(value, (list, tuple))
        or not all(isinstance(v, str) and v for v in value)
    ):
        raise ParameterError(name, value, "expected a list of names")
    if length is not None and len(value) != length:
        raise ParameterError(name, value, f"expected {length} names, got {len(value)}")
    return tuple(value)


def text(name: str, value: object) -> str:
    """``value`` as a string, or ParameterError."""
    if not isinstance(value, str):
        raise ParameterError(name, value, "expected a string")
    return value


def file_name(name: str, value: object, max_length: int = 100) -> str:
    """``value`` if it may name a file inside an output folder (see
    :data:`NAME_PATTERN`): no separator, no leading dot, no ``..``.

    Every name that is read from a file (a scenario, a sweep, a result, a
    sweep's rows) and then becomes part of a path goes through this check
    when it is read.

    Args:
        name: What the name is, in the message (``name``, ``variants.PD``).
        value: The name.
        max_length: The longest name allowed.
    """
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value) or len(value) > max_length:
        raise ParameterError(
            name,
            value,
            f"must be 1-{max_length} letters, digits, '_', '.' or '-', starting "
            "with a letter or digit (it names output files)",
        )
    return value


def choice(name: str, value: object, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``; otherwise the nearest is suggested."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(name, value, f"allowed: {', '.join(choices)}{suggest(value, choices)}")
    return value


def suggest(word: object, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the nearest choice, or ""."""
    choices = list(choices)
    close = get_close_matches(str(word), choices, n=1, cutoff=0.5) if choices else []
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_positive(name: str, value: object, allowed: str = "must be > 0") -> float:
    """``value`` as a float if it is a finite number > 0, else ParameterError(name, value, allowed)."""
    try:
        return number(name, value, positive=True)
    except ParameterError:
        raise ParameterError(name, value, allowed) from None


def per_joint(name: str, value: object, k: int) -> np.ndarray:
    """A checked number or list of numbers as a (k,) array: one number is
    used for every joint, a list must have k entries.

    Raises:
        ParameterError: A list whose length is neither 1 nor k.
    """
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.size not in (1, k):
        raise ParameterError(name, value, f"expected one number or {k}")
    return np.broadcast_to(array, (k,)).copy()


def check_finite_vector(name: str, value: Iterable[float], size: int | None = None) -> np.ndarray:
    """``value`` as a float numpy vector, or ConfigurationError.

    Args:
        name: What the vector is, used in the message.
        value: Anything numpy turns into a 1-D array.
        size: The required length, or None for any.
    """
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.ndim == 1:
        array = value
    else:
        try:
            array = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if size is not None and array.size != size:
        raise ConfigurationError(f"{name} must have {size} entries, got {array.size}: {array}")
    # one sum on the common path; the element-wise test only when it is not finite
    if not math.isfinite(float(array.sum())) and not np.all(np.isfinite(array)):
        raise ConfigurationError(f"{name} must be finite, got {array}")
    return array
