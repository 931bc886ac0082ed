"""The PET data loader: what it accepts, and the errors for what it does not."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from solver.exposure.io import PetDataError, PetObservations, load_pet_csv

SHIPPED = Path(__file__).resolve().parents[3] / "data" / "naturalistic" / "left_turn_pet.csv"


def load(text: str) -> PetObservations:
    return load_pet_csv(io.StringIO(text))


def test_reads_pet_fields_and_metadata() -> None:
    obs = load("# provenance: observed\n# site: test\nsigned_pet_s,speed_mps\n-2.5,3\n1.25,\n")
    np.testing.assert_array_equal(obs.signed_pet_s, [-2.5, 1.25])
    assert obs.fields["speed_mps"][0] == 3.0 and np.isnan(obs.fields["speed_mps"][1])
    assert obs.provenance == "observed"
    assert obs.metadata["site"] == "test"
    assert len(obs) == 2
    with pytest.raises(ValueError):
        obs.signed_pet_s[0] = 0.0  # read-only


def test_provenance_defaults_to_unspecified() -> None:
    assert load("signed_pet_s\n1\n2\n").provenance == "unspecified"


def test_reads_a_path(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_text("signed_pet_s\n1.5\n")
    obs = load_pet_csv(path)
    assert obs.source == str(path) and obs.signed_pet_s.tolist() == [1.5]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty file"),
        ("# provenance: simulated\n", "empty file"),
        ("signed_pet_s\n", "no data rows"),
        ("pet,speed\n1,2\n", "no column 'signed_pet_s'"),
        ("signed_pet_s\n1.0\nnan\n", "line 3: signed_pet_s = 'nan' is not a finite number"),
        ("signed_pet_s\n1.0\ninf\n", "line 3: signed_pet_s = 'inf' is not a finite number"),
        ("signed_pet_s,v\n1.0,2\n,3\n", "line 3: signed_pet_s is empty"),
        ("signed_pet_s\n1.0\nabc\n", "line 3: signed_pet_s = 'abc' is not a number"),
        ("signed_pet_s,v\n1.0,fast\n", "line 2: v = 'fast' is not a number"),
        ("signed_pet_s,v\n1.0\n", "line 2: 1 cells for 2 columns"),
        ("signed_pet_s,signed_pet_s\n1,2\n", "duplicate column"),
        ("signed_pet_s,\n1,2\n", "empty column name"),
        ("# provenance: measured\nsigned_pet_s\n1\n", "provenance 'measured'"),
    ],
)
def test_errors_name_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(PetDataError, match=message):
        load(text)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(PetDataError, match="no such PET data file"):
        load_pet_csv(tmp_path / "absent.csv")


def test_binary_file_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_bytes(b"\xff\xfe\x00signed")
    with pytest.raises(PetDataError, match="UTF-8"):
        load_pet_csv(path)


def test_in_memory_observations_are_validated() -> None:
    with pytest.raises(PetDataError, match="no PET observations"):
        PetObservations(signed_pet_s=np.array([]))
    with pytest.raises(PetDataError, match="non-finite"):
        PetObservations(signed_pet_s=np.array([1.0, np.nan]))
    with pytest.raises(PetDataError, match="has 1 values for 2 PETs"):
        PetObservations(signed_pet_s=np.array([1.0, 2.0]), fields={"v": np.array([1.0])})


def test_shipped_data_set_loads_as_simulated_and_bimodal() -> None:
    obs = load_pet_csv(SHIPPED)
    assert obs.provenance == "simulated"  # SUMO output is never presented as observed
    assert 2000 <= len(obs) <= 5000
    psi = obs.signed_pet_s
    yield_share, rush_share = np.mean(psi < 0), np.mean(psi > 0)
    assert yield_share > 0.3 and rush_share > 0.1
    assert np.mean(np.abs(psi) < 1.0) < 0.02  # PET near 0 is rare
    assert {"turner_speed_mps", "opposing_speed_mps", "replication"} <= set(obs.fields)
