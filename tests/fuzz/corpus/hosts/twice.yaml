deployment: {name: two}
hosts:
  a: {dds: loopback, services: [plant]}
  b: {dds: loopback, services: [plant]}
