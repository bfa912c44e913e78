# The robot starts in the unloading pose beside the station (station on its right, 0.5 m):
# tests the unloading chain without walking (the test drops items into the cabinet first).
name: beside_station
seed: 8
terrain: flat
time_limit_s: 40.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 0.0, y: -0.5, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 2.5, y: 1.5, yaw: 0.0}
obstacles: []
area: [[-1.0, -1.4], [3.2, -1.4], [3.2, 2.2], [-1.0, 2.2]]
