test: {name: sb, site: 1}
ground_motion: {file: record.AT2}
structure:
  type: shear_building
  stories: 3
  masses: 1000 kg
  story_stiffness: [1e6, 1e6, 2 kN/mm]
  elements: [{type: bilinear, dofs: [0, 1], k0: 1e6, fy: 1 kN}]
  integrator: {method: newmark}
  interfaces: [{site: 1, dofs: [0], transformation: [[1], [0], [0], [0], [0], [0]]}]
controller: {compensation: feedforward, model: model.json, calibration: calibration.yaml}
plant: {model: axis}
