deployment: {name: wan}
hosts:
  a: {address: 10.0.0.1, dds: wan, services: [plant]}
