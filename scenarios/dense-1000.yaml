# A benchmark beyond the paper: a DENSE swarm. 1000 pursuers start uniformly at random inside
# a 380 m x 380 m arena (seeded, no overlaps), so that each senses about six others within
# its 15 m range, among 120 circular obstacles and an evasive goal. The obstacle layout was
# drawn once with numpy's default_rng(1000) (radii 1-3 m, 4 m apart, 12 m clear of the goal's
# start) and is written out here. Every robot chases until all have captured, so a timed
# measurement never ends early. All choices are ours: `pursuit bench loop` runs it.
name: dense-1000
dt: 0.01
capture_radius: 1.0
seed: 1000
end: {on: all_captured, max_time: 100000}
bounds: [[-190, -190], [190, 190]]
goal:
  start: [0, 0]
  motion: {kind: evasive, speed: 1.0, heading: 0.3, flee_range: 10.0}
swarm: {count: 1000, placement: {kind: random}, speed: 1.25, law: dpgl,
        alpha_spread: [-0.5, 0.5], id_prefix: s}
sensing: {range: 15, noise_std: 0.0}
obstacles:
  - {kind: circle, center: [7.31, 35.51], radius: 1.94}
  - {kind: circle, center: [-101.49, 9.84], radius: 1.38}
  - {kind: circle, center: [-74.71, 86.76], radius: 2.1}
  - {kind: circle, center: [124.39, 104.44], radius: 1.5}
  - {kind: circle, center: [-106.07, 165.53], radius: 2.34}
  - {kind: circle, center: [-75.11, -101.26], radius: 2.25}
  - {kind: circle, center: [52.19, 136.39], radius: 2.95}
  - {kind: circle, center: [-118.36, 68.09], radius: 1.89}
  - {kind: circle, center: [-165.01, -71.47], radius: 1.76}
  - {kind: circle, center: [-61.21, 151.35], radius: 2.41}
  - {kind: circle, center: [-124.33, -53.62], radius: 2.62}
  - {kind: circle, center: [-120.22, -150.71], radius: 1.63}
  - {kind: circle, center: [-27.31, 105.34], radius: 1.02}
  - {kind: circle, center: [-15.7, 20.07], radius: 1.01}
  - {kind: circle, center: [-69.17, -152.6], radius: 2.14}
  - {kind: circle, center: [150.67, 76.7], radius: 2.71}
  - {kind: circle, center: [15.16, -41.16], radius: 2.21}
  - {kind: circle, center: [80.23, 167.04], radius: 2.78}
  - {kind: circle, center: [6.72, -99.79], radius: 1.6}
  - {kind: circle, center: [114.75, -107.9], radius: 1.37}
  - {kind: circle, center: [-90.62, 54.1], radius: 2.03}
  - {kind: circle, center: [-36.65, -15.92], radius: 1.55}
  - {kind: circle, center: [-60.61, 43.58], radius: 1.86}
  - {kind: circle, center: [-144.8, -137.27], radius: 1.13}
  - {kind: circle, center: [71.05, 139.7], radius: 1.81}
  - {kind: circle, center: [1.05, -88.28], radius: 2.4}
  - {kind: circle, center: [131.91, 148.91], radius: 1.39}
  - {kind: circle, center: [157.01, 59.85], radius: 2.48}
  - {kind: circle, center: [-22.55, 41.04], radius: 2.06}
  - {kind: circle, center: [54.68, 101.91], radius: 1.26}
  - {kind: circle, center: [125.27, 70.88], radius: 1.7}
  - {kind: circle, center: [-29.09, -76.75], radius: 1.93}
  - {kind: circle, center: [-20.37, -134.08], radius: 2.13}
  - {kind: circle, center: [-96.09, -39.89], radius: 2.6}
  - {kind: circle, center: [139.52, -56.36], radius: 1.31}
  - {kind: circle, center: [53.73, -85.09], radius: 2.77}
  - {kind: circle, center: [-112.03, -30.79], radius: 1.94}
  - {kind: circle, center: [-124.89, 16.25], radius: 1.41}
  - {kind: circle, center: [95.09, 15.89], radius: 2.27}
  - {kind: circle, center: [-147.36, 156.0], radius: 1.4}
  - {kind: circle, center: [-74.04, -46.9], radius: 1.89}
  - {kind: circle, center: [-27.15, -154.19], radius: 1.87}
  - {kind: circle, center: [-112.42, -47.57], radius: 2.36}
  - {kind: circle, center: [62.64, -143.97], radius: 1.17}
  - {kind: circle, center: [20.69, -129.17], radius: 2.54}
  - {kind: circle, center: [56.17, 86.34], radius: 2.17}
  - {kind: circle, center: [-10.41, 41.74], radius: 2.17}
  - {kind: circle, center: [-127.05, 107.0], radius: 2.82}
  - {kind: circle, center: [-39.95, 10.35], radius: 2.34}
  - {kind: circle, center: [-42.32, -43.52], radius: 2.76}
  - {kind: circle, center: [59.35, -120.3], radius: 2.18}
  - {kind: circle, center: [20.3, 19.78], radius: 2.6}
  - {kind: circle, center: [55.99, -42.71], radius: 1.82}
  - {kind: circle, center: [59.79, 126.74], radius: 2.42}
  - {kind: circle, center: [-96.92, -79.23], radius: 1.7}
  - {kind: circle, center: [125.3, 0.22], radius: 2.42}
  - {kind: circle, center: [-65.78, -122.22], radius: 1.58}
  - {kind: circle, center: [-105.85, 138.54], radius: 2.13}
  - {kind: circle, center: [38.2, 15.08], radius: 1.72}
  - {kind: circle, center: [143.87, -30.54], radius: 2.47}
  - {kind: circle, center: [59.56, -137.22], radius: 1.43}
  - {kind: circle, center: [54.87, -14.45], radius: 1.36}
  - {kind: circle, center: [142.12, -118.82], radius: 1.42}
  - {kind: circle, center: [-11.03, 79.69], radius: 1.02}
  - {kind: circle, center: [151.37, 110.6], radius: 1.94}
  - {kind: circle, center: [-76.75, -59.91], radius: 2.24}
  - {kind: circle, center: [3.4, 82.99], radius: 1.81}
  - {kind: circle, center: [-127.3, 164.46], radius: 2.58}
  - {kind: circle, center: [40.14, 60.75], radius: 2.83}
  - {kind: circle, center: [-135.21, -156.31], radius: 2.17}
  - {kind: circle, center: [100.36, -117.44], radius: 2.5}
  - {kind: circle, center: [-166.87, -49.75], radius: 1.4}
  - {kind: circle, center: [129.42, 56.42], radius: 2.58}
  - {kind: circle, center: [64.78, 28.98], radius: 2.13}
  - {kind: circle, center: [6.2, 64.73], radius: 2.93}
  - {kind: circle, center: [17.47, 27.34], radius: 1.08}
  - {kind: circle, center: [-11.86, 168.47], radius: 1.49}
  - {kind: circle, center: [-121.5, -12.35], radius: 1.08}
  - {kind: circle, center: [39.31, -86.36], radius: 2.07}
  - {kind: circle, center: [-126.25, 94.68], radius: 2.24}
  - {kind: circle, center: [-84.06, -130.35], radius: 2.29}
  - {kind: circle, center: [-103.48, -127.5], radius: 2.67}
  - {kind: circle, center: [-159.68, 10.27], radius: 2.52}
  - {kind: circle, center: [48.48, 83.79], radius: 1.12}
  - {kind: circle, center: [45.64, -43.74], radius: 1.18}
  - {kind: circle, center: [-114.49, -78.5], radius: 1.8}
  - {kind: circle, center: [-102.5, -153.04], radius: 2.6}
  - {kind: circle, center: [128.41, -49.92], radius: 2.53}
  - {kind: circle, center: [-146.79, -41.35], radius: 2.61}
  - {kind: circle, center: [-165.09, -157.65], radius: 1.39}
  - {kind: circle, center: [6.54, 133.13], radius: 1.09}
  - {kind: circle, center: [110.5, 98.12], radius: 3.0}
  - {kind: circle, center: [162.42, -127.26], radius: 2.38}
  - {kind: circle, center: [-154.99, -140.8], radius: 1.46}
  - {kind: circle, center: [17.47, -87.79], radius: 2.81}
  - {kind: circle, center: [60.73, 154.49], radius: 1.39}
  - {kind: circle, center: [-75.99, -88.48], radius: 2.54}
  - {kind: circle, center: [-155.37, 97.23], radius: 2.79}
  - {kind: circle, center: [69.55, 64.96], radius: 1.68}
  - {kind: circle, center: [-30.76, -48.93], radius: 2.26}
  - {kind: circle, center: [-17.01, 122.77], radius: 1.27}
  - {kind: circle, center: [-165.56, -113.71], radius: 1.5}
  - {kind: circle, center: [79.3, 56.68], radius: 2.07}
  - {kind: circle, center: [137.36, 46.6], radius: 1.92}
  - {kind: circle, center: [84.31, -129.64], radius: 2.37}
  - {kind: circle, center: [-69.57, 151.83], radius: 1.07}
  - {kind: circle, center: [-127.58, 153.92], radius: 2.12}
  - {kind: circle, center: [-24.97, 3.6], radius: 2.8}
  - {kind: circle, center: [-162.98, 79.68], radius: 1.37}
  - {kind: circle, center: [118.6, 158.33], radius: 2.04}
  - {kind: circle, center: [142.64, 86.77], radius: 2.3}
  - {kind: circle, center: [-55.19, -24.05], radius: 1.76}
  - {kind: circle, center: [119.61, 42.96], radius: 1.88}
  - {kind: circle, center: [-17.01, -151.67], radius: 1.81}
  - {kind: circle, center: [-168.48, -128.99], radius: 2.65}
  - {kind: circle, center: [5.76, -46.71], radius: 2.37}
  - {kind: circle, center: [9.34, 146.96], radius: 1.14}
  - {kind: circle, center: [163.41, 24.09], radius: 1.73}
  - {kind: circle, center: [114.77, 125.69], radius: 1.63}
  - {kind: circle, center: [23.21, -111.38], radius: 2.63}
