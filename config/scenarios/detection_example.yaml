# Detection zones may be crossed at a cost: with eta 0.5 the planner weighs
# path length L_i against exposure L_equ (the length flown inside detection
# zones) and keeps the cheaper safe path. Strike zones are never entered.
# Here, with eta 0.5, going round d1 and d2 (about 40 m longer) is cheaper;
# with eta 0.95 the drones fly straight through both (exposure ~770 m).
# The second strike zone pops up 20 s into the flight (for threat_publisher).
name: detection-example
frame_id: map
bounds: [[0, 0], [2000, 2000]]
horizon_s: 150.0
min_separation_m: 10.0
max_turn_rad: 1.0471975511965976
max_path_length_m: 4500.0
eta: 0.5
drones:
  - {id: uav1, start: [150, 100], goal: [1600, 1850]}
  - {id: uav2, start: [250, 100], goal: [1600, 1750]}
threats:
  - {id: d1, kind: detection, center: [800, 800], radius: 250}
  - {id: d2, kind: detection, center: [1300, 1400], radius: 150}
  - {id: s1, kind: strike, center: [500, 1100], radius: 120}
  - {id: s2, kind: strike, center: [1250, 900], radius: 130, appear_s: 20.0}
