test: {name: t1}
ground_motion: {file: record.AT2}
plant: {lbcb: {pins: pins.txt}}
structure: {frequency: -1 Hz}
