deployment: {name: a}
hosts:
  ? {x: 1}
  : {dds: loopback, services: [plant]}
