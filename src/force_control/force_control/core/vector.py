"""The float64 parameter vectors the compiled kernels read, laid out by a dataclass's fields (pure).

A kernel cannot take a dataclass, so a frozen parameter set is handed to it as a vector: one
slot per scalar field, in the field order (a number or a flag as itself, a text field with
``choices`` metadata as its index among them; tuples and free text are not the kernels'). The
kernels name their slots by ``slots(...)['field']``, so a new field is a field and its use.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

CHOICES = 'choices'  # the metadata key of a text field's choices: field(metadata={CHOICES: (...)})


def vector_fields(cls: type) -> tuple[dataclasses.Field[Any], ...]:
    """The fields of ``cls`` that have a slot, in order."""
    hints = typing.get_type_hints(cls)
    return tuple(
        item
        for item in dataclasses.fields(cls)
        if hints[item.name] in (float, int, bool) or (hints[item.name] is str and CHOICES in item.metadata)
    )


def slots(cls: type) -> dict[str, int]:
    """Each slotted field's index in the vector of ``cls``."""
    return {item.name: index for index, item in enumerate(vector_fields(cls))}


def pack(params: object, size: int | None = None) -> FloatArray:
    """The vector of ``params`` (``size`` slots, zeros after its fields; default: just its fields)."""
    fields = vector_fields(type(params))
    vector = np.zeros(len(fields) if size is None else size)
    for index, item in enumerate(fields):
        value = getattr(params, item.name)
        vector[index] = item.metadata[CHOICES].index(value) if CHOICES in item.metadata else value
    return vector
