name: reach_04
seed: 3004
terrain: flat
time_limit_s: 30.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: null
litter:
- {type: bottle_500ml, x: 0.731, y: 0.039, yaw: -0.211}
obstacles: []
area:
- [-0.8, -0.8]
- [0.8, -0.8]
- [0.8, 0.8]
- [-0.8, 0.8]
