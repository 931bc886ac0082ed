"""The 3-D dashboards the bridge feeds: a Rerun recording and a viser scene of the field."""
