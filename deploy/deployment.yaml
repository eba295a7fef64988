# A two-machine deployment (README "Several machines", runtime/deployment.py): the robot's computer
# runs the router, the simulator (or the real drivers), viman and head_ctrl; the workstation runs
# the motion-capture client and GEO. On each machine:
#   shared-attention launch SCENARIO --deployment deploy/deployment.yaml --host robot        (first)
#   shared-attention launch SCENARIO --deployment deploy/deployment.yaml --host workstation
# Each host's `zenoh` file is its TLS client file (deploy/zenoh/client-tls.json5 with that
# machine's certificate and key from deploy/make_certs.sh); the router's is router-tls.json5.
router:
  host: robot
  endpoint: tls/192.168.1.10:7447
  zenoh: zenoh/router-tls.json5
lease_ms: 2000
clock:
  bound_ms: 2
hosts:
  robot:
    components: [sim, viman, head_ctrl]
    zenoh: zenoh/client-tls.json5
  workstation:
    components: [mocap_client, geo]
    zenoh: zenoh/client-tls.json5
