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
    fraction: 0.0032543
    time_s: 1.48636
  creep:
    fraction: 0.0005084
    time_s: 117.919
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
  f_hz: 8.42101
  zeta: 0.0598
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
  harmonic: -0.923
  harmonic_kf: 0.5402
  arm: -0.8034
  rts: -1.2486
  accel_kf: 1.1848
  accel_kfl: 5.6565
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
    tool_mass_kg: 6.300868806551125
    arm:
      f_hz: 8.421009870061148
      zeta: 0.05980300412310714
      delay_s: -0.0022556883822031403
      rms_n: 3.0364637738524847
      rms_rigid_n: 15.2828501228059
      samples: 11974
    settling:
      fraction: 0.0032542607832029232
      u_fraction: 0.00011938307182519295
      time_s: 1.4863628040822032
      u_time_s: 0.038065148392141306
      creep_fraction: 0.0005083629437960521
      u_creep_fraction: 3.772944682822866e-05
      creep_time_s: 117.91923932958946
      u_creep_time_s: 9.061750640370493
      step_n: 726.7845950849152
      depth_mm: 69.99979331029556
      hold:
        fraction: 0.0032542607832029232
        u_fraction: 5.333732131119841e-05
        time_s: 1.4863628040822032
        u_time_s: 0.020883242803294264
        creep_fraction: 0.0005083629437960521
        u_creep_fraction: 3.6888962423834085e-05
        creep_time_s: 117.91923932958946
        u_creep_time_s: 8.770508931089886
        drift_n_s: 2.3526447970921593e-05
        rms_n: 0.02077221047612712
        rms_none_n: 0.07548509458165306
        blocks: 2985
        start_s: 0.9
        end_s: 299.41600000000005
      later_starts:
      - fraction: 0.003147455127951129
        u_fraction: 6.72088949662509e-05
        time_s: 1.5181880407998523
        u_time_s: 0.024898924029065853
        creep_fraction: 0.0005162822625329821
        u_creep_fraction: 3.815852350853226e-05
        creep_time_s: 120.19816402293226
        u_creep_time_s: 8.99194865370376
        drift_n_s: 3.96346467492294e-05
        rms_n: 0.020346943835903592
        rms_none_n: 0.06696558563343752
        blocks: 2982
        start_s: 1.15
        end_s: 299.41600000000005
      - fraction: 0.0032032092931558965
        u_fraction: 9.199554698474246e-05
        time_s: 1.503331727650812
        u_time_s: 0.029491326072688905
        creep_fraction: 0.0005127018506012537
        u_creep_fraction: 3.80823626835169e-05
        creep_time_s: 119.20415515185239
        u_creep_time_s: 9.030469860927544
        drift_n_s: 3.2376699875680335e-05
        rms_n: 0.02072061798862396
        rms_none_n: 0.060743544422994906
        blocks: 2980
        start_s: 1.4
        end_s: 299.41600000000005
      release_check:
        fraction: 0.0031651961133588136
        u_fraction: 5.369229375480761e-05
        time_s: 1.605998158826347
        u_time_s: 0.08620731343745311
        creep_fraction: null
        u_creep_fraction: null
        creep_time_s: null
        u_creep_time_s: null
        drift_n_s: -0.008965347670183527
        rms_n: 0.019881251510930228
        rms_none_n: 0.14803170760336726
        blocks: 71
        start_s: 0.9
        end_s: 8.050999999999988
      method: 'calibration.settling.identify_settling: the Settling inverse made constant over the hold
        (0.1 s blocks, c + d·t), arm settling excluded; creep fitted when the hold is ≥ 120 s after the
        arm'
    accelerometer:
      axis:
      - 0.017389484677263554
      - 0.00014666662011980576
      - 0.9998487807221458
      tilt_deg: 0.9964297441951764
      u_tilt_deg: 0.00971481813264088
      bias_mm_s2: -0.6490829101694544
      u_bias_mm_s2: 1.2043023820200713
      delay_ms: 0.8120509278085789
      u_delay_ms: 0.03933790695584377
      residual_mm_s2: 181.0840592911346
      provenance:
        recording: simulated calibration, seed 1001
        rest_readings: 283
        moving_s: 62.166193736
        fit: cross-correlation with -F_cal, 1 ms grid
        delay_halves_ms:
        - 0.7279786272408915
        - 0.806654441152579
        mass_kg: 6.313793754849705
  delays: fit_delays on the delay run (zero delays, tared)
  estimators:
    recording: simulated calibration, seed 1001
    fit: 'replay with the fitted delays; per procedure step (0: its first row), mean compensated force
      at the bottom (free air: zero expected), kgf; score: the worst step''s |mean|'
    deploy:
      egm+ft: arm
      egm+ft+accel: accel_kfl
    worst_step_kgf:
      accel_kfl: 0.0543
      accel_kf: 0.156
      arm: 0.4253
      harmonic: 1.5215
      ldd: 2.3774
      fcfe: 2.432
      diff: 2.4358
      rts: 2.4424
      savgol: 2.4507
      kf: 2.8201
      kf_ss: 2.8201
      harmonic_kf: 2.9027
    steps_kgf:
      accel_kfl:
        '0': 0.0137
        '1': 0.0509
        '2': 0.0068
        '3': 0.0119
        '4': 0.0543
        '5': 0.0176
      accel_kf:
        '0': 0.0126
        '1': 0.153
        '2': 0.0071
        '3': 0.0405
        '4': 0.156
        '5': 0.1009
      arm:
        '0': 0.0685
        '1': 0.1755
        '2': 0.4253
        '3': 0.0623
        '4': 0.1542
        '5': -0.0923
      harmonic:
        '0': 0.1919
        '1': 1.5215
        '2': 0.2466
        '3': 0.401
        '4': 1.1486
        '5': 0.3063
      ldd:
        '0': 0.2823
        '1': 2.3774
        '2': 0.2892
        '3': 0.6021
        '4': 2.1833
        '5': 1.1232
      fcfe:
        '0': 0.2819
        '1': 2.432
        '2': 0.2536
        '3': 0.6073
        '4': 2.2473
        '5': 1.1774
      diff:
        '0': 0.2854
        '1': 2.4358
        '2': 0.2534
        '3': 0.6018
        '4': 2.2581
        '5': 1.185
      rts:
        '0': 0.2856
        '1': 2.4424
        '2': 0.253
        '3': 0.6037
        '4': 2.2632
        '5': 1.1876
      savgol:
        '0': 0.2866
        '1': 2.4507
        '2': 0.2519
        '3': 0.6056
        '4': 2.2736
        '5': 1.1963
      kf:
        '0': 0.331
        '1': 2.8201
        '2': 0.2584
        '3': 0.6944
        '4': 2.6581
        '5': 1.4567
      kf_ss:
        '0': 0.331
        '1': 2.8201
        '2': 0.2584
        '3': 0.6944
        '4': 2.6581
        '5': 1.4567
      harmonic_kf:
        '0': 0.4649
        '1': 0.7939
        '2': 0.8607
        '3': 0.679
        '4': 1.5922
        '5': 2.9027
