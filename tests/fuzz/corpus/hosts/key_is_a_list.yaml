deployment: {name: a, ? [x]: 1}
hosts:
  here: {dds: loopback, services: [plant]}
