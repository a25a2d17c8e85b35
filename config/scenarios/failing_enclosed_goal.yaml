# A valid scenario that cannot be planned: uav1's goal (1000, 1000) lies in a
# pocket enclosed by a ring of eight overlapping strike zones (centres 250 m
# from the goal, neighbours 191 m apart, radius 150 m). The input is fine, so
# `formation-planner plan` writes a failed plan with the reason and exits 1.
name: failing-enclosed-goal
frame_id: map
bounds: [[0, 0], [2000, 2000]]
horizon_s: 150.0
min_separation_m: 10.0
max_turn_rad: 1.0471975511965976
max_path_length_m: 4500.0
drones:
  - {id: uav1, start: [150, 100], goal: [1000, 1000]}
  - {id: uav2, start: [250, 100], goal: [1600, 1750]}
threats:
  - {id: r0, kind: strike, center: [1250.0, 1000.0], radius: 150}
  - {id: r1, kind: strike, center: [1176.78, 1176.78], radius: 150}
  - {id: r2, kind: strike, center: [1000.0, 1250.0], radius: 150}
  - {id: r3, kind: strike, center: [823.22, 1176.78], radius: 150}
  - {id: r4, kind: strike, center: [750.0, 1000.0], radius: 150}
  - {id: r5, kind: strike, center: [823.22, 823.22], radius: 150}
  - {id: r6, kind: strike, center: [1000.0, 750.0], radius: 150}
  - {id: r7, kind: strike, center: [1176.78, 823.22], radius: 150}
