# loadcomp calibration: written by `loadcomp calibrate` from the cell's own measurements.
# compensator.calibration in pipeline.yaml points here.
cell: cell1
egm_period_s: 0.004031850474
loadcell:
  gain: 1.0056007901972823
  offset_n: 0.0
  filter_hz: 8.0
  filter_stages: 2
  regularise_hz: 100.0
compliance_table:
- - 77.9895
  - 0.05799999999999894
- - 150.97590000000002
  - 0.11733333333333285
- - 224.02770000000004
  - 0.17933333333333223
- - 296.9814
  - 0.24033333333333218
- - 369.96780000000007
  - 0.29833333333333556
- - 442.95419999999996
  - 0.35966666666666924
- - 516.0060000000001
  - 0.43166666666666487
- - 588.9597
  - 0.6413333333333426
- - 661.9788000000001
  - 0.7803333333333384
- - 734.9652000000001
  - 0.8543333333333294
- - 807.9516
  - 0.9156666666666595
- - 881.0034
  - 0.9786666666666619
- - 953.9898000000001
  - 1.0303333333333313
- - 1026.9435
  - 1.0926666666666591
- - 1099.9953
  - 1.1450000000000102
- - 1173.0471
  - 1.2053333333333285
- - 1245.8700000000001
  - 1.2609999999999957
tool_mass_kg: 6.30087
arm:
  f_hz: 8.41512
  zeta: 0.05954
delays_samples:
  diff: -0.2072
  ldd: 1.2699
  fcfe: -1.1681
  kf: 10.1892
  kf_ss: 10.1892
  savgol: 8.7527
  harmonic: -0.9221
  harmonic_kf: 0.5421
  arm: -0.8026
  rts: -1.2475
  accel_kf: 1.1855
provenance:
  static: analysis.lab.static_calibration (simulated static tests, seed 7)
  free_air: simulated calibration, seed 1001
  delay_run: simulated free-80mm-120cpm-20x, seed 1000
  static_test:
    gain: 1.0056007901972823
    u_gain: 0.00017611215394495853
    loads: 17
  identification:
    egm_period_s: 0.004031850474278434
    u_egm_period_s: 2.0324045846640386e-10
    ft_tick_hz: 6986.1538176711
    u_ft_tick_hz: 5.311509513377581e-05
    stationary_s: 20.066798477000003
    filter:
      stages: 2
      cutoff_hz: 8.0
      u_cutoff_hz: 2.5022573895042366
      residual_db: 0.8019809501701808
      other_stages_residual_db: 0.8262066135838292
      reported_hz: 8.0
      samples: 20027
    tool_mass_kg: 6.300869820051918
    arm:
      f_hz: 8.415116108217633
      zeta: 0.059541369511625974
      delay_s: -0.0022461157684622534
      rms_n: 3.079292045129183
      rms_rigid_n: 15.37869169922649
      samples: 11974
  delays: fit_delays on the delay run (zero delays, tared)
