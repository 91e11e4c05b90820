"""The processing: estimators, common timeline, load-cell calibration, compensation, peaks, the
node."""
