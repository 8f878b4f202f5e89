test: {name: f3}
ground_motion: {x: {file: record.AT2}, y: {file: record.csv, scale: 50 %}}
structure:
  type: frame3d
  bays: 1
  stories: 2
  damping: {type: rayleigh, ratio: 2 %, frequencies: [1 Hz, 10 Hz]}
  elements: [{type: bouc_wen, dofs: [0], k0: 1e6, alpha: 0.1, beta: 0.5, gamma: 0.5}]
  integrator: {method: sdirk2, linear_solver: klu}
  interfaces: [{site: 0, dofs: [0, 1], cartesian: [x, y]}]
plant: {lbcb: {pins: pins.txt}}
