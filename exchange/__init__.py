"""Files for other tools: the intersection as ASAM OpenDRIVE, executed runs as ASAM
OpenSCENARIO 1.2 (docs/exports.md).  Pure writers over the solver's map and a run's recorded
tracks; reading the database or running a campaign is the caller's business."""
