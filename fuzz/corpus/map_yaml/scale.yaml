image: map.pgm
resolution: 1
origin: [-1.5, 2, 0.3]
negate: 1
occupied_thresh: 1
free_thresh: 0
mode: scale
