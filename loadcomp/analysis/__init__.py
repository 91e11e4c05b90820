"""Analysis: offline simulation, study, campaign, report, sim-check, benchmarks."""
