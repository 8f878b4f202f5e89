test: {name: a}
ground_motion: {file: record.AT2}
plant: {lbcb: {pins: pins.txt}}
realtime: {lock_memory: [1]}
