deployment: {name: one, link_latency: 5 ms}
hosts:
  here: {dds: site.xml, services: [numsub, controller, plant, recorder, monitor]}
