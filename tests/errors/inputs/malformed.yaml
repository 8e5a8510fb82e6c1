geom_dx: [0.3
meso: {
