# Scenario 2 of the seed paper: the four drones start dispersed and fly to
# the goals of scenario 1 through the same eight strike zones of
# Table 1. Lengths [m], angles [rad], times [s]; frame ENU (REP 103).
name: paper-scenario-2
frame_id: map
bounds: [[0, 0], [2000, 2000]]
horizon_s: 150.0                    # T
min_separation_m: 10.0              # d_min
max_turn_rad: 1.0471975511965976    # theta_r = pi/3, heading change per node
max_path_length_m: 4500.0           # L_max
eta: 1.0                            # weight of length against exposure
drones:
  - {id: uav1, start: [600, 500], goal: [1600, 1850]}
  - {id: uav2, start: [750, 800], goal: [1600, 1750]}
  - {id: uav3, start: [300, 1250], goal: [1550, 1900]}
  - {id: uav4, start: [1150, 250], goal: [1450, 1900]}
threats:                            # Table 1
  - {id: t1, kind: strike, center: [429.32, 1316.68], radius: 122.62}
  - {id: t2, kind: strike, center: [948.22, 781.19], radius: 121.13}
  - {id: t3, kind: strike, center: [781.02, 1288.78], radius: 117.98}
  - {id: t4, kind: strike, center: [1184.42, 1292.42], radius: 127.91}
  - {id: t5, kind: strike, center: [1548.32, 527.10], radius: 137.13}
  - {id: t6, kind: strike, center: [1522.88, 1217.87], radius: 121.22}
  - {id: t7, kind: strike, center: [949.46, 955.91], radius: 121.47}
  - {id: t8, kind: strike, center: [688.57, 654.59], radius: 106.24}
