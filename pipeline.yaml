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
    - name: diff

compensator:
  tare_window_s: 1.0
  bound_ms: 1000                    # longest wait for the matching estimate (only a stall reaches it)
  # Static calibration of this (simulated) cell: the lab's static test (`loadcomp spring-rate`),
  # here run on the simulator as `loadcomp campaign` does (analysis.lab.static_calibration;
  # tests/sim/test_blindness.py regenerates and compares it). A real cell takes its own figures.
  gain: 1.00560                     # load-cell reading / reference scale
  compliance_table: [[78, 0.0580], [151, 0.1173], [224, 0.1793], [297, 0.2403], [370, 0.2983],
                     [443, 0.3597], [516, 0.4317], [589, 0.6413], [662, 0.7803], [735, 0.8543],
                     [808, 0.9157], [881, 0.9787], [954, 1.0303], [1027, 1.0927],
                     [1100, 1.1450], [1173, 1.2053], [1246, 1.2610]]   # (force N, arm deflection mm)

recorder:
  directory: recordings
  compression: zstd

sim:
  test_object: TA22
  seed: 1
  procedure:
    - {depth_mm: 50, rate_cpm: 100, count: 60}
