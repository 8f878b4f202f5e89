test: {name: t1}
ground_motion: {file: missing.AT2}
plant: {lbcb: {pins: pins.txt}}
