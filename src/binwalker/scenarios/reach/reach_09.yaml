name: reach_09
seed: 3009
terrain: flat
time_limit_s: 30.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: null
litter:
- {type: can_330ml, x: 0.73, y: -0.018, yaw: 1.628}
obstacles: []
area:
- [-0.8, -0.8]
- [0.8, -0.8]
- [0.8, 0.8]
- [-0.8, 0.8]
