name: reach_08
seed: 3008
terrain: flat
time_limit_s: 30.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: null
litter:
- {type: bottle_500ml_crushed, x: 0.73, y: 0.036, yaw: -1.01}
obstacles: []
area:
- [-0.8, -0.8]
- [0.8, -0.8]
- [0.8, 0.8]
- [-0.8, 0.8]
