# Demo of `make demo`: the seed paper's scenario 1 with its eight strike zones
# (Table 1) popping up one after the other while the formation flies.
# `appear_s` is the pop-up time [s] counted from the mission start (simulated
# time 0 of mock_formation); the threat publisher may also read an optional
# `disappear_s`. Lengths [m], angles [rad], times [s]; frame ENU (REP 103).
name: demo-popup
frame_id: map
bounds: [[0, 0], [2000, 2000]]
horizon_s: 150.0                    # T
min_separation_m: 10.0              # d_min
max_turn_rad: 1.0471975511965976    # theta_r = pi/3, heading change per node
max_path_length_m: 4500.0           # L_max
eta: 1.0
drones:
  - {id: uav1, start: [150, 100], goal: [1600, 1850]}
  - {id: uav2, start: [250, 100], goal: [1600, 1750]}
  - {id: uav3, start: [100, 150], goal: [1550, 1900]}
  - {id: uav4, start: [100, 250], goal: [1450, 1900]}
threats:
  # known before take-off, off the direct route
  - {id: t1, kind: strike, center: [429.32, 1316.68], radius: 122.62, appear_s: 0.0}
  - {id: t5, kind: strike, center: [1548.32, 527.10], radius: 137.13, appear_s: 0.0}
  # pop-up threats ahead of the formation, each some 500 m ahead when it appears
  - {id: t8, kind: strike, center: [688.57, 654.59], radius: 106.24, appear_s: 10.0}
  - {id: t2, kind: strike, center: [948.22, 781.19], radius: 121.13, appear_s: 25.0}
  - {id: t7, kind: strike, center: [949.46, 955.91], radius: 121.47, appear_s: 25.0}
  - {id: t3, kind: strike, center: [781.02, 1288.78], radius: 117.98, appear_s: 40.0}
  - {id: t4, kind: strike, center: [1184.42, 1292.42], radius: 127.91, appear_s: 55.0}
  - {id: t6, kind: strike, center: [1522.88, 1217.87], radius: 121.22, appear_s: 70.0}
