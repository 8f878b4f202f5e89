test: {name: a}
ground_motion: {file: /dev/zero}
plant: {lbcb: {pins: pins.txt}}
