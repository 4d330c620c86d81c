"""
Checks of numbers at the package's public boundaries: one place, one wording.

Every check raises a ValueError that names the argument and shows the value it got, and
returns the value in the type the caller computes with.
"""

import math
import numbers

import numpy as np


def is_finite_number(value):
    """Return True for a finite real number (int, float, numpy scalar), never for a bool."""
    return (isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            and math.isfinite(value))


def require(condition, message):
    """Raise ValueError(message) unless condition holds."""
    if not condition:
        raise ValueError(message)


def finite(name, value):
    """Return value as a float; raise ValueError unless it is a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite number, got {value!r}') from None
    if isinstance(value, (bool, np.bool_)) or not math.isfinite(number):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return number


def positive(name, value):
    """Return value as a float; raise ValueError unless it is finite and > 0."""
    number = finite(name, value)
    if number <= 0.0:
        raise ValueError(f'{name} must be a positive finite number, got {value!r}')
    return number


def finite_array(name, value):
    """Return value as a float array; raise ValueError unless every element is finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be finite numbers, got {value!r}') from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return array


def limits(name, value, lower=-math.inf, upper=math.inf, strict=False):
    """
    Return (low, high) as floats: two finite numbers, low <= high (low < high when strict).

    Both must lie within [lower, upper].
    """
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be (lower, upper), got {value!r}') from None
    low, high = finite(name, low), finite(name, high)
    if low > high or (strict and low == high):
        relation = '<' if strict else '<='
        raise ValueError(f'{name} must be (lower, upper) with lower {relation} upper, '
                         f'got {value!r}')
    if low < lower or high > upper:
        raise ValueError(f'{name} must lie within [{lower}, {upper}], got {value!r}')
    return low, high
