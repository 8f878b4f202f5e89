# Three real hosts reached over ssh (keys set up, marths installed under
# /opt/marths/bin on each, the test definition and its files at the same
# paths on each host, e.g. a shared folder or the same checkout).
deployment:
  name: ucsite-lab
  supervisor: ops                  # the machine you run `marths run --hosts` on
  link_latency: 20 ms              # one way, site <-> lab: scales the cross-site deadlines
  security_dir: /etc/marths/security   # --security DIR to every service (scripts/make_security.sh /etc/marths/security)
hosts:
  site:
    address: 192.0.2.10
    exec: ssh -o BatchMode=yes marths@site.example.org
    dds: wan
    bin_dir: /opt/marths/bin
    services: [numsub]
  lab:
    address: 198.51.100.20
    exec: ssh -o BatchMode=yes marths@lab.example.org
    dds: wan
    bin_dir: /opt/marths/bin
    manager: systemd               # `marths deploy up` starts marths@controller, marths@plant
    services: [controller, plant]
  ops:
    address: 198.51.100.30
    dds: wan                       # no exec: this machine
    services: [recorder]
