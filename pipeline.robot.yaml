# loadcomp pipeline for the real cell: IRC5 + ATI Net F/T on the cell network.
# Nothing secret lives here: the RWS password comes from $LOADCOMP_RWS_PASSWORD or the file named
# below (no password: `loadcomp run` refuses; ABB's factory default is for the simulated cell only).
# Before the first run, set the two values marked SET ME (this PC's addresses on the cell network:
# `ip -4 addr`); `loadcomp check` refuses the placeholders. The device addresses are the factory
# defaults; change them if yours differ.
#   loadcomp check pipeline.robot.yaml && loadcomp run --config pipeline.robot.yaml
cell: cell1

zenoh:
  mode: peer                        # services link to each other directly (router: discovery)
  listen: [tcp/127.0.0.1:0]         # each service's own listener, any free loopback port
  router_listen: [tcp/127.0.0.1:7447]
  connect: [tcp/127.0.0.1:7447]

services:                           # no simulators on the real cell
  robot_sim: {enabled: false}
  netft_sim: {enabled: false}

robot:
  host: 192.168.125.1               # the IRC5's WAN port
  rws_port: 80
  rws_user: Default User
  rws_password_env: LOADCOMP_RWS_PASSWORD
  # rws_password_file: /etc/loadcomp/rws_password

netft:
  host: 192.168.1.1                 # the Net F/T box
  rdt_port: 49152
  http_port: 80

egm_ingest:
  bind_host: 192.168.125.x          # SET ME: this PC's address on the robot's network (the one
                                    # the controller's EGM UdpUc device sends to); never 0.0.0.0
  port: 6510
  robot_address: 192.168.125.1      # accept EGM only from the controller
  stale_ms: 50

netft_ingest:
  bind_host: 192.168.1.x            # SET ME: this PC's address on the Net F/T's network
  force_axis: fz
  force_sign: -1

rws_supervisor:
  poll_hz: 20

estimator:
  estimators:
    - name: diff

compensator:
  # The static calibration of this cell (gain and arm compliance) from the lab's static test:
  #   loadcomp spring-rate static.csv   (see `loadcomp spring-rate --help`)
  # Until it is given, `loadcomp run` refuses to start (an uncalibrated run misreads the peak by
  # about the whole ±0.4 kgf tolerance); to record the static test itself, run with
  # `--uncalibrated` (warned in the log, the live view and the recording).
  # calibration_csv: /etc/loadcomp/spring-rate.csv
  allow_uncalibrated: false

recorder:
  directory: recordings
