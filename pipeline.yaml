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

estimator:
  ts_s: 0.004
  estimators:
    - name: diff

compensator:
  tare_window_s: 1.0
  bound_ms: 1000                    # longest wait for the matching estimate (only a stall reaches it)
  # Static calibration of this (simulated) cell: the lab's static test (`loadcomp spring-rate`),
  # here run on the simulator as `loadcomp campaign` does. A real cell takes its own figures.
  gain: 1.0056                      # load-cell reading / reference scale
  compliance_table: [[78, 0.045], [151, 0.097], [224, 0.149], [297, 0.204], [370, 0.265],
                     [443, 0.340], [516, 0.455], [589, 0.601], [662, 0.754], [735, 0.881],
                     [808, 0.966], [881, 1.039], [954, 1.084], [1027, 1.139], [1100, 1.182],
                     [1173, 1.232], [1246, 1.278]]   # (force N, arm deflection mm)

recorder:
  directory: recordings
  compression: zstd

sim:
  test_object: TA22
  tool_mass_kg: 4.5
  seed: 1
  procedure:
    - {depth_mm: 50, rate_cpm: 100, count: 60}
