# loadcomp pipeline: the simulated cell on this machine (the default).
# Every address is loopback; every field is validated at start (`loadcomp check pipeline.yaml`).
cell: cell1

zenoh:
  mode: peer                        # services link to each other directly (router: discovery)
  listen: [tcp/127.0.0.1:0]         # each service's own listener, any free loopback port
  router_listen: [tcp/127.0.0.1:7447]
  connect: [tcp/127.0.0.1:7447]

robot:                              # the IRC5 (here: services.robot_sim)
  host: 127.0.0.1
  rws_port: 8080
  rws_user: Default User
  rws_password_env: LOADCOMP_RWS_PASSWORD   # unset: ABB's default (simulated cell only)

netft:                              # the Net F/T box (here: services.netft_sim)
  host: 127.0.0.1
  rdt_port: 49152
  http_port: 8081

egm_ingest:
  bind_host: 127.0.0.1
  port: 6510
  robot_address: 127.0.0.1
  stale_ms: 50

netft_ingest:
  force_axis: fz
  force_sign: -1                    # compression = -Fz of this sensor mounting

rws_supervisor:
  poll_hz: 20
  rapid: {task: T_ROB1, module: CPRTest, running: bTestRunning, depth: nDepth, rate: nRate,
          count: nCount, step: nStep}

accel_ingest:                       # the tool accelerometer (services/accel_ingest.py)
  source: sim                       # sim: the simulated cell's; phidget: a MOT1100 on a VINT hub
  device_class: mot1100             # sim only: mot1100 (100 Hz) or lab1k (1 kHz ADXL355 class)

services:
  accel_ingest: {enabled: true}     # optional service; the simulated one costs ≈ 3 % of a core

estimator:
  ts_s: 0.004
  estimators:
    - name: diff                    # the study's baseline
    - name: arm                     # the one the calibration names to deploy (EGM + load cell;
                                    # provenance.estimators.deploy): its mode from the file

compensator:
  tare_window_s: 1.0
  bound_ms: 1000                    # longest wait for the matching estimate (only a stall reaches it)
  # This (simulated) cell's calibration, measured as a lab does it (`loadcomp calibrate`: the
  # static spring test, the calibration procedure's free-air run, a delay run) and named relative
  # to this file: load-cell gain and filter, deflection table, EGM period, tool mass, arm mode,
  # estimator delays. tests/calibration/test_calibration_file.py regenerates and compares it. A
  # real cell takes its own (`loadcomp calibrate ... --out cellN.calibration.yaml`).
  calibration: cell1.calibration.yaml

recorder:
  directory: recordings
  compression: zstd

sim:
  test_object: TA22
  seed: 1
  procedure:
    - {depth_mm: 50, rate_cpm: 100, count: 60}
