"""Loading naturalistic PET observations: the one place in ``solver.exposure`` that reads a file.

The format is CSV with a header row.  One column, ``signed_pet_s``, is required: the signed PET ψ
of one interaction in seconds (> 0 when the vehicle in the VUT's role, the left turner, passed
the conflict area first; < 0 when it yielded; METHOD.md "Risk").  Every other column is an
optional scenario field (speeds, lane, flow, ...) and must be numeric; an empty cell of an
optional field reads as NaN, an empty or non-finite ψ is an error.

Lines before the header that start with ``#`` are metadata, ``# key: value``.  The key
``provenance`` says where the numbers come from and is one of ``observed`` (measured on real
roads), ``simulated`` (a traffic microsimulation such as SUMO) or ``synthetic`` (drawn from a
made-up distribution); a file that does not say is ``unspecified``.  Reports print it, so that
simulated or synthetic data are never shown as observed.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Literal, TextIO, cast

import numpy as np

from solver.risk import FloatArray

Provenance = Literal["observed", "simulated", "synthetic", "unspecified"]
PROVENANCES: tuple[Provenance, ...] = ("observed", "simulated", "synthetic", "unspecified")
PET_COLUMN = "signed_pet_s"


class PetDataError(ValueError):
    """A PET data file that cannot be used; the message names the file, line and column."""


@dataclass(frozen=True)
class PetObservations:
    """Naturalistic signed PET observations and their optional scenario fields.

    ``signed_pet_s`` and every array in ``fields`` are read-only and of equal length.
    """

    signed_pet_s: FloatArray
    """ψ of each interaction (s; > 0: the VUT's role passed first)."""
    fields: Mapping[str, FloatArray] = field(default_factory=dict)
    """Optional numeric columns by header name (NaN where a cell was empty)."""
    provenance: Provenance = "unspecified"
    metadata: Mapping[str, str] = field(default_factory=dict)
    """The ``# key: value`` lines before the header."""
    source: str = "<memory>"
    """Where the observations were read from (for messages and reports)."""

    def __post_init__(self) -> None:
        pet = np.array(self.signed_pet_s, dtype=float)
        if pet.ndim != 1 or pet.size == 0:
            raise PetDataError(f"{self.source}: no PET observations")
        if not np.all(np.isfinite(pet)):
            raise PetDataError(f"{self.source}: non-finite signed PET values")
        if self.provenance not in PROVENANCES:
            raise PetDataError(
                f"{self.source}: provenance {self.provenance!r} is not one of "
                f"{', '.join(PROVENANCES)}"
            )
        pet.setflags(write=False)
        fields: dict[str, FloatArray] = {}
        for name, values in self.fields.items():
            arr = np.array(values, dtype=float)
            if arr.shape != pet.shape:
                raise PetDataError(
                    f"{self.source}: field {name!r} has {arr.size} values for {pet.size} PETs"
                )
            arr.setflags(write=False)
            fields[name] = arr
        object.__setattr__(self, "signed_pet_s", pet)
        object.__setattr__(self, "fields", MappingProxyType(fields))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __len__(self) -> int:
        return int(self.signed_pet_s.size)


def load_pet_csv(
    source: str | os.PathLike[str] | TextIO, *, pet_column: str = PET_COLUMN
) -> PetObservations:
    """Read and validate a PET CSV from a path or an open text file.

    Raises ``PetDataError`` (a ``ValueError``) naming the file, the line and the column for: a
    missing, empty or unreadable file; no header; a missing ψ column; duplicate or empty column
    names; a row with the wrong number of cells; a cell that is not a number; an empty, NaN or
    infinite ψ; no data rows; an unknown provenance.
    """
    if isinstance(source, str | os.PathLike):
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise PetDataError(f"{path}: no such PET data file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise PetDataError(f"{path}: cannot be read as UTF-8 text ({exc})") from None
        return _parse(io.StringIO(text), name=str(path), pet_column=pet_column)
    return _parse(source, name=getattr(source, "name", "<file>"), pet_column=pet_column)


def _parse(stream: TextIO, *, name: str, pet_column: str) -> PetObservations:
    metadata: dict[str, str] = {}
    lines = stream.read().splitlines()
    header_at = 0
    while header_at < len(lines) and (
        lines[header_at].startswith("#") or not lines[header_at].strip()
    ):
        key, sep, value = lines[header_at].lstrip("#").partition(":")
        if sep and key.strip():
            metadata[key.strip()] = value.strip()
        header_at += 1
    if header_at == len(lines):
        raise PetDataError(f"{name}: empty file (no header row with a {pet_column!r} column)")
    rows = csv.reader(lines[header_at:])
    header = [h.strip() for h in next(rows)]
    if any(not h for h in header):
        raise PetDataError(f"{name} line {header_at + 1}: empty column name in the header")
    duplicates = sorted({h for h in header if header.count(h) > 1})
    if duplicates:
        raise PetDataError(f"{name} line {header_at + 1}: duplicate column(s) {duplicates}")
    if pet_column not in header:
        raise PetDataError(
            f"{name}: no column {pet_column!r} (the signed PET in s); columns are "
            f"{', '.join(header)}"
        )
    columns: dict[str, list[float]] = {h: [] for h in header}
    for offset, row in enumerate(rows):
        line = header_at + 2 + offset
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise PetDataError(f"{name} line {line}: {len(row)} cells for {len(header)} columns")
        for column, cell in zip(header, row, strict=True):
            required = column == pet_column
            columns[column].append(
                _number(cell, name=name, line=line, column=column, required=required)
            )
    if not columns[pet_column]:
        raise PetDataError(f"{name}: no data rows after the header")
    provenance = metadata.get("provenance", "unspecified")
    if provenance not in PROVENANCES:
        raise PetDataError(
            f"{name}: provenance {provenance!r} is not one of {', '.join(PROVENANCES)}"
        )
    return PetObservations(
        signed_pet_s=np.array(columns.pop(pet_column)),
        fields={k: np.array(v) for k, v in columns.items()},
        provenance=cast(Provenance, provenance),
        metadata=metadata,
        source=name,
    )


def _number(cell: str, *, name: str, line: int, column: str, required: bool) -> float:
    text = cell.strip()
    if not text:
        if required:
            raise PetDataError(f"{name} line {line}: {column} is empty")
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise PetDataError(f"{name} line {line}: {column} = {text!r} is not a number") from None
    if required and not math.isfinite(value):
        raise PetDataError(f"{name} line {line}: {column} = {text!r} is not a finite number")
    return value
