test: {name: t1}
ground_motion: {file: record.csv}
plant: {lbcb: {pins: pins.txt}}
