"""Recordings: MCAP I/O, recover, play, replay, the Foxglove layout."""
