name: reach_02
seed: 3002
terrain: flat
time_limit_s: 30.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: null
litter:
- {type: bottle_500ml, x: 0.689, y: 0.003, yaw: 0.744}
obstacles: []
area:
- [-0.8, -0.8]
- [0.8, -0.8]
- [0.8, 0.8]
- [-0.8, 0.8]
