"""The campaign file (engine/campaign_file.py): an older file loads, and what it said it says."""

from __future__ import annotations

from typing import Any

import pytest

from engine.campaign_file import CampaignFileError, load_campaign_file


def _kept(written: Any, read: Any) -> bool:
    """Whether every key of ``written`` is in ``read`` with the same value."""
    if isinstance(written, dict):
        return all(k in read and _kept(v, read[k]) for k, v in written.items())
    if isinstance(written, list | tuple):
        return len(written) == len(read) and all(map(_kept, written, read))
    return bool(written == read)


def test_a_file_loads_and_keeps_its_keys(campaign: dict[str, Any]) -> None:
    file = load_campaign_file(campaign)
    assert _kept(campaign, file.to_json())
    assert load_campaign_file(file.to_json()) == file
    assert [r.run_id for r in file.runs] == [r["run_id"] for r in campaign["runs"]]


def test_a_run_s_curves_are_on_one_clock(campaign: dict[str, Any]) -> None:
    bad = {**campaign, "runs": [{**campaign["runs"][0], "t_s": campaign["runs"][0]["t_s"][:-1]}]}
    with pytest.raises(CampaignFileError, match=r"runs\[0\]\.vut\.speed_mps: \d+ samples"):
        load_campaign_file(bad)
