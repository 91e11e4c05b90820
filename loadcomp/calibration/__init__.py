"""Measuring the cell: what a lab engineer identifies from calibration runs and static tests."""
