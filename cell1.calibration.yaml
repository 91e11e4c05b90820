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
  settling:
    fraction: 0.0032911
    time_s: 1.4458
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
  f_hz: 8.42034
  zeta: 0.05976
accelerometer:
  axis:
  - 0.0173895
  - 0.0001467
  - 0.9998488
delays_samples:
  diff: -0.2084
  ldd: 1.2689
  fcfe: -1.1697
  kf: 10.1881
  kf_ss: 10.1881
  savgol: 8.7516
  harmonic: -0.9231
  harmonic_kf: 0.5402
  arm: -0.8035
  rts: -1.2486
  accel_kf: 1.1848
provenance:
  static: analysis.lab.static_calibration (simulated static tests, seed 7)
  free_air: simulated calibration, seed 1001
  delay_run: simulated free-80mm-120cpm-20x, seed 1000
  step: simulated calibration-step, seed 1002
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
    tool_mass_kg: 6.300869092965038
    arm:
      f_hz: 8.420341641777807
      zeta: 0.059758995135572465
      delay_s: -0.002255891554271053
      rms_n: 3.041613302682902
      rms_rigid_n: 15.294738869020673
      samples: 11974
    settling:
      fraction: 0.003291070825258845
      u_fraction: 0.0001274566816946016
      time_s: 1.4458044127343843
      u_time_s: 0.04964204783590418
      step_n: 727.0365050249751
      depth_mm: 69.99977981633788
      hold:
        fraction: 0.003291070825258845
        u_fraction: 6.299446597319722e-05
        time_s: 1.4458044127343843
        u_time_s: 0.030283385577841933
        drift_n_s: -0.004307525125656785
        rms_n: 0.021422819705851383
        rms_none_n: 0.17339882507079007
        blocks: 170
        start_s: 0.9
        end_s: 17.982
      later_starts:
      - fraction: 0.0031802696385984544
        u_fraction: 7.812467959974478e-05
        time_s: 1.485139504844178
        u_time_s: 0.03546110759118492
        drift_n_s: -0.003979415514144932
        rms_n: 0.020122595664623433
        rms_none_n: 0.14501138419726933
        blocks: 168
        start_s: 1.15
        end_s: 17.982
      - fraction: 0.003263470801130632
        u_fraction: 0.00011294201112109267
        time_s: 1.4597834637336808
        u_time_s: 0.04222758409231416
        drift_n_s: -0.004153879824451841
        rms_n: 0.020583309776775593
        rms_none_n: 0.12412146648920148
        blocks: 165
        start_s: 1.4
        end_s: 17.982
      release_check:
        fraction: 0.0033738391902579396
        u_fraction: 7.476688183783967e-05
        time_s: 1.3068736053196466
        u_time_s: 0.0566221775191844
        drift_n_s: 0.010952472810690518
        rms_n: 0.018659078452656325
        rms_none_n: 0.15125170034046706
        blocks: 71
        start_s: 0.9
        end_s: 8.030000000000001
      method: 'calibration.settling.identify_settling: the Settle inverse made constant over the hold
        (0.1 s blocks, c + d·t), arm settling excluded'
    accelerometer:
      axis:
      - 0.017389484677263554
      - 0.00014666662011980576
      - 0.9998487807221458
      tilt_deg: 0.9964297441951764
      u_tilt_deg: 0.00971481813264088
      bias_mm_s2: -0.6490829101694544
      u_bias_mm_s2: 1.2043023820200713
      delay_ms: 0.8119667045226142
      u_delay_ms: 0.039325257290661886
      residual_mm_s2: 181.62616081882882
      provenance:
        recording: simulated calibration, seed 1001
        rest_readings: 283
        moving_s: 62.166193736
        fit: cross-correlation with -F_cal, 1 ms grid
        delay_halves_ms:
        - 0.7279179268846476
        - 0.8065684414659714
        mass_kg: 6.314248327703727
  delays: fit_delays on the delay run (zero delays, tared)
  estimators:
    recording: simulated calibration, seed 1001
    fit: 'replay with the fitted delays; per procedure step (0: its first row), mean compensated force
      at the bottom (free air: zero expected), kgf; score: the worst step''s |mean|'
    deploy:
      egm+ft: arm
      egm+ft+accel: accel_kf
    worst_step_kgf:
      accel_kf: 0.155
      arm: 0.4238
      harmonic: 1.5211
      ldd: 2.377
      fcfe: 2.4317
      diff: 2.4354
      rts: 2.4421
      savgol: 2.4503
      kf: 2.8197
      kf_ss: 2.8197
      harmonic_kf: 2.9013
    steps_kgf:
      accel_kf:
        '0': 0.0123
        '1': 0.1527
        '2': 0.0057
        '3': 0.0393
        '4': 0.155
        '5': 0.0994
      arm:
        '0': 0.0682
        '1': 0.1736
        '2': 0.4238
        '3': 0.061
        '4': 0.152
        '5': -0.0942
      harmonic:
        '0': 0.1916
        '1': 1.5211
        '2': 0.2451
        '3': 0.3998
        '4': 1.1476
        '5': 0.3048
      ldd:
        '0': 0.2819
        '1': 2.377
        '2': 0.2878
        '3': 0.6009
        '4': 2.1823
        '5': 1.1218
      fcfe:
        '0': 0.2815
        '1': 2.4317
        '2': 0.2522
        '3': 0.6061
        '4': 2.2463
        '5': 1.1759
      diff:
        '0': 0.2851
        '1': 2.4354
        '2': 0.2519
        '3': 0.6006
        '4': 2.2571
        '5': 1.1835
      rts:
        '0': 0.2853
        '1': 2.4421
        '2': 0.2516
        '3': 0.6025
        '4': 2.2622
        '5': 1.1862
      savgol:
        '0': 0.2862
        '1': 2.4503
        '2': 0.2505
        '3': 0.6044
        '4': 2.2726
        '5': 1.1948
      kf:
        '0': 0.3306
        '1': 2.8197
        '2': 0.257
        '3': 0.6932
        '4': 2.6571
        '5': 1.4552
      kf_ss:
        '0': 0.3306
        '1': 2.8197
        '2': 0.257
        '3': 0.6932
        '4': 2.6571
        '5': 1.4552
      harmonic_kf:
        '0': 0.4645
        '1': 0.7935
        '2': 0.8593
        '3': 0.6778
        '4': 1.5912
        '5': 2.9013
