deployment: {name: a}
hosts:
  here: {dds: loopback, remote_shell: [yes], services: [plant]}
