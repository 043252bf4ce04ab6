"""Stage `bodies`: sample Anny bodies (identity, shape) and write their canonical data."""
