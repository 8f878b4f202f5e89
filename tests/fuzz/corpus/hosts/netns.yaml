# Three hosts on one machine as network namespaces (tests/system/netns.sh up):
# the numerical substructure at a remote site, the controller and the plant
# at the lab, the supervisor, recorder and monitor at a third host.
deployment:
  name: netns-three-sites
  supervisor: ops                  # `marths run --hosts` runs here (ip netns exec mh-ops marths run ...)
  link_latency: 0 ms               # expected one-way latency site <-> lab
  # Across hosts DDS Security is on unless said otherwise; for this bench
  # on one machine, make certificates (scripts/make_security.sh DIR) and set
  # security_dir: DIR instead to run it secured.
  security: off
hosts:
  site:
    address: 10.211.0.1
    exec: ip netns exec mh-site
    dds: wan
    services: [numsub]
  lab:
    address: 10.211.0.2
    exec: ip netns exec mh-lab
    dds: wan
    services: [controller, plant]  # colocated: they talk every control tick
  ops:
    address: 10.211.0.3
    exec: ip netns exec mh-ops
    dds: wan
    services: [recorder, monitor]
