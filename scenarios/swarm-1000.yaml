# A benchmark beyond the paper: 1000 pursuers, 50 obstacles (40 circles, 10 convex polygons)
# and an evasive goal in a bounded 300 m x 300 m arena. The pursuers start uniformly at
# random inside the bounds (seeded, no overlaps), with DPGL deviations spread over
# [-0.6, 0.6] rad. The obstacle layout was drawn once with numpy's default_rng(2005) and is
# written out here. All choices are ours; it measures throughput more than it shows pursuit.
name: swarm-1000
dt: 0.01
capture_radius: 1.0
seed: 1000
end: {on: first_capture, max_time: 300}
bounds: [[-150, -150], [150, 150]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.3, flee_range: 10.0}
swarm: {count: 1000, placement: {kind: random}, speed: 1.25, law: dpgl,
        alpha_spread: [-0.6, 0.6], id_prefix: s}
sensing: {range: 15, noise_std: 0.0}
obstacles:
  - {kind: circle, center: [56.61, -4.19], radius: 3.42}
  - {kind: circle, center: [103.29, -125.63], radius: 2.78}
  - {kind: circle, center: [1.85, 47.57], radius: 1.01}
  - {kind: circle, center: [-37.73, 57.99], radius: 2.40}
  - {kind: polygon, points: [[26.31, 46.26], [21.38, 42.12], [27.43, 39.92]]}
  - {kind: circle, center: [116.74, 79.05], radius: 1.46}
  - {kind: circle, center: [-30.51, 17.25], radius: 2.06}
  - {kind: circle, center: [47.03, 55.14], radius: 1.58}
  - {kind: circle, center: [75.57, 114.45], radius: 1.94}
  - {kind: polygon, points: [[32.45, 103.15], [29.16, 103.98], [27.35, 101.11], [29.52, 98.5], [32.67, 99.76]]}
  - {kind: circle, center: [-102.63, 35.51], radius: 3.78}
  - {kind: circle, center: [97.89, -67.14], radius: 1.50}
  - {kind: circle, center: [-21.08, -54.08], radius: 3.88}
  - {kind: circle, center: [-103.33, -48.56], radius: 2.83}
  - {kind: polygon, points: [[1.88, -29.52], [2.57, -26.19], [0.03, -23.93], [-3.2, -25.0], [-3.89, -28.33], [-1.35, -30.59]]}
  - {kind: circle, center: [-34.27, 45.53], radius: 3.86}
  - {kind: circle, center: [37.36, 48.12], radius: 2.74}
  - {kind: circle, center: [96.48, 39.61], radius: 1.57}
  - {kind: circle, center: [9.74, 105.45], radius: 2.20}
  - {kind: polygon, points: [[-77.01, -48.23], [-74.29, -49.48], [-74.57, -46.5]]}
  - {kind: circle, center: [-7.08, -48.18], radius: 1.44}
  - {kind: circle, center: [109.21, -95.19], radius: 2.95}
  - {kind: circle, center: [-35.83, -33.96], radius: 1.21}
  - {kind: circle, center: [68.88, 34.76], radius: 2.76}
  - {kind: polygon, points: [[88.41, 31.69], [82.02, 29.37], [87.23, 25.0]]}
  - {kind: circle, center: [120.56, -49.21], radius: 3.88}
  - {kind: circle, center: [-29.59, -109.44], radius: 1.04}
  - {kind: circle, center: [-52.62, 58.64], radius: 1.02}
  - {kind: circle, center: [-37.43, 122.64], radius: 1.23}
  - {kind: polygon, points: [[-94.7, 92.23], [-91.27, 90.74], [-91.69, 94.45]]}
  - {kind: circle, center: [40.56, -129.08], radius: 3.72}
  - {kind: circle, center: [-102.10, 19.92], radius: 1.25}
  - {kind: circle, center: [-26.50, 2.20], radius: 1.52}
  - {kind: circle, center: [-109.06, 84.91], radius: 1.25}
  - {kind: polygon, points: [[90.77, 60.66], [91.53, 64.85], [87.52, 63.42]]}
  - {kind: circle, center: [-58.59, -70.58], radius: 1.07}
  - {kind: circle, center: [107.24, 94.65], radius: 2.74}
  - {kind: circle, center: [28.19, 63.70], radius: 1.20}
  - {kind: circle, center: [67.66, -39.35], radius: 2.56}
  - {kind: polygon, points: [[-45.79, -112.7], [-42.7, -114.24], [-39.82, -112.34], [-40.03, -108.89], [-43.12, -107.35], [-46.0, -109.25]]}
  - {kind: circle, center: [107.25, -35.69], radius: 1.91}
  - {kind: circle, center: [110.32, 112.22], radius: 2.25}
  - {kind: circle, center: [48.84, -12.29], radius: 2.79}
  - {kind: circle, center: [-84.63, 50.01], radius: 3.98}
  - {kind: polygon, points: [[64.1, 108.33], [64.18, 106.04], [66.12, 107.26]]}
  - {kind: circle, center: [-51.46, -99.41], radius: 2.84}
  - {kind: circle, center: [-81.02, -74.75], radius: 1.74}
  - {kind: circle, center: [-45.48, -36.89], radius: 2.42}
  - {kind: circle, center: [46.76, -73.22], radius: 2.35}
  - {kind: polygon, points: [[-72.69, 74.81], [-71.47, 78.26], [-74.37, 80.48], [-77.38, 78.41], [-76.34, 74.91]]}
