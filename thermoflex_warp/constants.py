"""Names and constants shared across the package (one place for each)."""

DEFAULT_CASE = "leo-solar-array"

#: the run kinds: coupled (default), thermal-only (rigid structure), mechanical-only (no thermal loads)
RUN_KINDS = ("coupled", "thermal-only", "mechanical-only")
