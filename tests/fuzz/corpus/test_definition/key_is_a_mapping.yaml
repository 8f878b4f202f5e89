test: {name: a, ? [x]: 1}
ground_motion: {file: record.AT2}
plant: {lbcb: {pins: pins.txt}}
