name: reach_01
seed: 3001
terrain: flat
time_limit_s: 30.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: null
litter:
- {type: bottle_500ml, x: 0.735, y: 0.026, yaw: 1.848}
obstacles: []
area:
- [-0.8, -0.8]
- [0.8, -0.8]
- [0.8, 0.8]
- [-0.8, 0.8]
