# Everything on this machine, loopback only: `marths run --hosts` with the
# same placement as a plain `marths run`.
deployment:
  name: loopback
hosts:
  here:
    dds: loopback
    services: [numsub, controller, plant, recorder]
