deployment: {name: a}
hosts:
  here: {dds: /dev/zero, services: [plant]}
