"""Window sources: where fNIRS windows come from (a recording, a live LSL stream)."""
